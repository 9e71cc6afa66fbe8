"""Options of the overhead camera renderer (:mod:`glory_sim.render`), validated at
construction: :class:`RenderOptions` (noise, blur, gain, light, shadow, floor, occluders) and
:class:`Occluder`, something between the camera and the floor. No ROS imports."""

from __future__ import annotations

from dataclasses import dataclass, field
import math
import numbers
from typing import Any

import numpy as np

__all__ = ['Occluder', 'RenderOptions']


@dataclass(frozen=True)
class Occluder:
    """Something between the camera and the floor (a hand, a cable), in image pixels.

    ``shape`` 'rect' or 'ellipse'; ``center`` (u, v) px; ``size`` full (width, height) px of
    the rectangle or full axes of the ellipse; ``angle_deg`` rotation in the image;
    ``bgr`` its colour.
    """

    shape: str = 'rect'
    center: tuple[float, float] = (400.0, 300.0)
    size: tuple[float, float] = (60.0, 200.0)
    angle_deg: float = 0.0
    bgr: tuple[int, int, int] = (45, 50, 55)

    def __post_init__(self) -> None:
        if self.shape not in ('rect', 'ellipse'):
            raise ValueError(f"Occluder.shape: 'rect' or 'ellipse', got {self.shape!r}")
        if len(self.size) != 2 or min(self.size) <= 0:
            raise ValueError(f'Occluder.size: two positive px, got {self.size!r}')
        if len(self.center) != 2 or not all(math.isfinite(float(c)) for c in self.center):
            raise ValueError(f'Occluder.center: (u, v) px, got {self.center!r}')


@dataclass(frozen=True)
class RenderOptions:
    """Options of :class:`OverheadRenderer`. Grey levels are on the 0..255 scale.

    Attributes:
        noise_std: std of additive Gaussian sensor noise per channel (grey levels); 0 = none.
        blur_ksize: Gaussian blur kernel size (odd px); 0 or 1 = no blur.
        blur_sigma: Gaussian blur sigma (px); 0 = OpenCV's default for the kernel size.
        gain: multiplies the image (exposure / lighting level change).
        brightness: added to the image after the gain (grey levels).
        light_dir: direction TOWARDS the light in map (normalised); (0, 0, 1) = from above.
        ambient: fraction of light that reaches every surface (also in shadow).
        diffuse: Lambert fraction; a surface facing the light gets ambient + diffuse.
        specular: strength of a white Blinn-Phong highlight on the (glossy) shell, 0 = matte.
        shininess: Blinn-Phong exponent of the highlight (larger = smaller highlight).
        vignette: darkening towards the image corners (lens falloff / uneven lighting):
            brightness factor 1 - vignette * (r / r_corner)^2, r from the image centre.
        shadow: strength 0..1 of the ball's shadow on the floor (0 = no shadow).
        shadow_softness: width of the shadow's penumbra on the floor, m.
        floor_grey: mean floor albedo (grey levels under full light).
        floor_contrast: tile-to-tile grey variation (std, grey levels); 0 = uniform floor
            (also removes grout lines and texture).
        floor_tile: tile side, m.
        floor_markers: map points (x, y) on the floor marked with a quadrant target (a disc
            of radius ``marker_radius`` m split in black and white quarters; its centre is an
            X-corner that cv2.cornerSubPix finds), for calibrating the camera pose (issue 8).
        marker_radius: radius of the floor markers, m.
        occluder: optional :class:`Occluder`, drawn over everything.
        antialias: anti-aliased silhouette and stripe edges (coverage blending).
        seed: seed of the noise (frame k of a renderer uses seed and k).
        floor_seed: seed of the floor's tile pattern and texture.
    """

    noise_std: float = 0.0
    blur_ksize: int = 0
    blur_sigma: float = 0.0
    gain: float = 1.0
    brightness: float = 0.0
    light_dir: tuple[float, float, float] = (0.0, 0.0, 1.0)
    ambient: float = 0.35
    diffuse: float = 0.65
    specular: float = 0.0
    shininess: float = 40.0
    vignette: float = 0.0
    shadow: float = 0.5
    shadow_softness: float = 0.05
    floor_grey: float = 150.0
    floor_contrast: float = 8.0
    floor_tile: float = 0.5
    floor_markers: tuple[tuple[float, float], ...] = ()
    marker_radius: float = 0.05
    occluder: Occluder | None = None
    antialias: bool = True
    seed: int = 0
    floor_seed: int = 0
    _light: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        def bad(name: str, value: Any, want: str) -> ValueError:
            return ValueError(f'RenderOptions.{name}: {want}, got {value!r}')

        for name in (
            'shadow',
            'floor_grey',
            'floor_tile',
            'marker_radius',
            'vignette',
            'seed',
            'floor_seed',
        ):
            if not _real(getattr(self, name)):
                raise bad(name, getattr(self, name), 'a number')
        if int(self.seed) != self.seed:
            raise bad('seed', self.seed, 'an integer')
        if int(self.floor_seed) != self.floor_seed or self.floor_seed < 0:
            raise bad('floor_seed', self.floor_seed, 'an integer >= 0')
        for name in (
            'noise_std',
            'blur_sigma',
            'ambient',
            'diffuse',
            'specular',
            'shininess',
            'shadow_softness',
            'floor_contrast',
        ):
            v = getattr(self, name)
            if not (_real(v) and math.isfinite(v) and v >= 0):
                raise bad(name, v, 'a finite number >= 0')
        if not (_real(self.gain) and math.isfinite(self.gain)):
            raise bad('gain', self.gain, 'a finite number')
        if self.gain < 0:
            raise bad('gain', self.gain, '>= 0')
        if not (_real(self.brightness) and math.isfinite(self.brightness)):
            raise bad('brightness', self.brightness, 'a finite number')
        if not (0 <= self.vignette < 1):
            raise bad('vignette', self.vignette, 'in [0, 1)')
        if not (0 <= self.shadow <= 1):
            raise bad('shadow', self.shadow, 'in 0..1')
        if not (0 <= self.floor_grey <= 255):
            raise bad('floor_grey', self.floor_grey, 'in 0..255')
        if not self.floor_tile > 0:
            raise bad('floor_tile', self.floor_tile, '> 0 m')
        if not self.marker_radius > 0:
            raise bad('marker_radius', self.marker_radius, '> 0 m')
        try:
            markers = tuple((float(m[0]), float(m[1])) for m in self.floor_markers)
            ok = all(len(m) == 2 for m in self.floor_markers)
        except (TypeError, ValueError, IndexError):
            ok = False
        if not ok or not all(math.isfinite(v) for m in markers for v in m):
            raise bad('floor_markers', self.floor_markers, 'a sequence of (x, y) map points, m')
        object.__setattr__(self, 'floor_markers', markers)
        k = int(self.blur_ksize) if _real(self.blur_ksize) else -1
        if k != self.blur_ksize or k < 0 or (k > 1 and k % 2 == 0):
            raise bad('blur_ksize', self.blur_ksize, 'an odd integer (or 0/1 for none)')
        light = np.asarray(self.light_dir, dtype=float).reshape(-1)
        if light.size != 3 or not np.all(np.isfinite(light)) or np.linalg.norm(light) == 0:
            raise bad('light_dir', self.light_dir, 'a non-zero 3-vector (towards the light)')
        light = light / np.linalg.norm(light)
        light.setflags(write=False)
        object.__setattr__(self, '_light', light)

    @property
    def light(self) -> np.ndarray:
        """Unit vector towards the light, map frame."""
        return self._light


def _real(v: Any) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool)
