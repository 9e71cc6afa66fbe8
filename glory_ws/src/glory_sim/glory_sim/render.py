"""Overhead camera renderer: what the 2.6 m camera of paper Sec. 3.2 sees.

A shaded blue sphere with the two red stripes of :mod:`glory_vision.ball` (or several balls,
each with its own appearance, issue 26: :meth:`OverheadRenderer.render_balls`), drawn with
each ball's true orientation and perspective through the calibrated camera of
:mod:`glory_vision.camera` (lens distortion included), on a tiled grey floor.

How a frame is made (docs/camera.md has the details):

* Once per camera model (:func:`camera_geometry`, shared by its renderers): the unit ray of
  every pixel in ``map`` (through ``cv2.undistortPoints``, so any distortion model is handled
  exactly) and a coarse grid of those rays (8x8-pixel cells) to find the ball's pixels
  quickly; once per renderer: the lit floor image.
* Per frame: copy the floor; the soft shadows of every ball (their union); then each ball,
  farthest from the camera first (:mod:`glory_sim.render_ball`): find the cells whose rays
  can hit the (slightly grown) sphere; in their bounding box intersect each pixel's ray with
  the sphere, take the surface point, rotate it into the body frame, test the stripes
  (|n . p| < sin(w / 2R)), shade (Lambert with a directional light from above plus ambient)
  and blend with what is drawn by the pixel's coverage. Coverage is anti-aliased
  analytically: the signed distance, in pixels, of the pixel centre from the silhouette
  (angle to the sphere centre against the silhouette's angular radius, divided by that
  angle's gradient per pixel) and likewise for the stripe edges. The 50 % coverage line is
  the exact silhouette.
* Then optional occluder, gain/brightness, Gaussian blur and Gaussian noise (one draw per
  frame, whatever the number of balls).

No ROS imports. Options come from the frozen :class:`RenderOptions` (with :class:`Occluder`,
validated at construction, in :mod:`glory_sim.render_options`).
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any
import weakref

import cv2
from glory_vision.ball import BallAppearance
from glory_vision.camera import CameraModel
import numpy as np

from .render_ball import (
    CELL,
    Box,
    RenderView,
    ball_box,
    draw_ball,
    paint_shadows,
    shadow_cover,
)
from .render_options import Occluder, RenderOptions

__all__ = [
    'CameraGeometry',
    'FloorLook',
    'Occluder',
    'OverheadRenderer',
    'RenderOptions',
    'SceneBall',
    'camera_geometry',
    'floor_images',
]


@dataclass(frozen=True)
class CameraGeometry:
    """What a renderer precomputes of its camera (read-only arrays; the same for every
    renderer of one camera, so it is computed once per camera model):

    rays (H, W, 3) float32: unit ray of every pixel centre, map frame (distortion removed
    exactly); cell_rays (h, w, 3): the unit centre ray of each 8x8-pixel cell; cell_radius:
    the angle (rad) within which a cell's pixels lie around it, with two pixels' margin;
    pixel_angle: the largest angle between neighbouring pixels' rays (rad); cell_floor (h,
    w, 2): floor point (m) of each cell's centre ray (NaN above the horizon);
    cell_floor_radius: the largest floor distance (m) between that point and its pixels'.
    """

    rays: np.ndarray
    pixel_angle: float
    cell_rays: np.ndarray
    cell_radius: float
    cell_floor: np.ndarray
    cell_floor_radius: float


_GEOMETRY: weakref.WeakKeyDictionary[CameraModel, CameraGeometry] = weakref.WeakKeyDictionary()


def camera_geometry(camera: CameraModel) -> CameraGeometry:
    """The `CameraGeometry` of ``camera``, computed on first use (~1 s for 800x600)."""
    geo = _GEOMETRY.get(camera)
    if geo is None:
        geo = _compute_geometry(camera)
        _GEOMETRY[camera] = geo
    return geo


def _compute_geometry(camera: CameraModel) -> CameraGeometry:
    H, W = camera.height, camera.width
    uu, vv = np.meshgrid(np.arange(W, dtype=np.float64), np.arange(H, dtype=np.float64))
    px = np.stack([uu.ravel(), vv.ravel()], axis=1)
    _, d = camera.pixel_rays(px)
    rays = np.ascontiguousarray(d.reshape(H, W, 3).astype(np.float32))
    S = CELL
    hc, wc = -(-H // S), -(-W // S)
    pad = np.pad(rays.astype(np.float64), ((0, hc * S - H), (0, wc * S - W), (0, 0)), 'edge')
    blocks = pad.reshape(hc, S, wc, S, 3)
    centre = blocks.mean(axis=(1, 3))
    centre /= np.linalg.norm(centre, axis=2, keepdims=True)
    cosang = np.einsum('iajbk,ijk->iajb', blocks, centre)
    cell_radius = float(np.arccos(np.clip(cosang.min(), -1.0, 1.0)))
    # Angular size of one pixel (largest over the image), for pixel extents and AA.
    du = np.einsum('ijk,ijk->ij', rays[:, 1:], rays[:, :-1]) if W > 1 else None
    dv = np.einsum('ijk,ijk->ij', rays[1:], rays[:-1]) if H > 1 else None
    cmin = min(float(x.min()) for x in (du, dv) if x is not None) if W * H > 1 else 1.0
    pixel_angle = float(np.arccos(np.clip(cmin, -1.0, 1.0))) or 1e-3
    # Floor point of each cell centre ray (for the shadow's bounding box).
    o = camera.position.astype(np.float64)
    with np.errstate(divide='ignore', invalid='ignore'):
        t = -o[2] / centre[..., 2]
    t = np.where(centre[..., 2] < -1e-9, t, np.nan)
    cell_floor = o[:2] + t[..., None] * centre[..., :2]
    # Largest floor distance between a cell centre's floor point and its pixels'.
    with np.errstate(divide='ignore', invalid='ignore'):
        tp = -o[2] / blocks[..., 2]
    fp = o[:2] + tp[..., None] * blocks[..., :2]
    dist = np.linalg.norm(fp - cell_floor[:, None, :, None, :], axis=-1)
    dist = dist[np.isfinite(dist)]
    for a in (rays, centre, cell_floor):
        a.setflags(write=False)
    return CameraGeometry(
        rays=rays,
        pixel_angle=pixel_angle,
        cell_rays=centre,
        cell_radius=cell_radius + 2.0 * pixel_angle,
        cell_floor=cell_floor,
        cell_floor_radius=float(dist.max()) if dist.size else 0.0,
    )


@dataclass(frozen=True)
class FloorLook:
    """What the floor image depends on (of `RenderOptions`; the key of its cache): grey,
    tile contrast, seed and size (m), the markers and their radius (m), the vignette, and the
    floor's light factor (ambient + diffuse from the light's height)."""

    floor_grey: float
    floor_contrast: float
    floor_seed: int
    floor_tile: float
    floor_markers: tuple
    marker_radius: float
    vignette: float
    light: float

    @classmethod
    def of(cls, opt: RenderOptions) -> FloorLook:
        return cls(
            floor_grey=opt.floor_grey,
            floor_contrast=opt.floor_contrast,
            floor_seed=opt.floor_seed,
            floor_tile=opt.floor_tile,
            floor_markers=tuple(tuple(m) for m in opt.floor_markers),
            marker_radius=opt.marker_radius,
            vignette=opt.vignette,
            light=opt.ambient + opt.diffuse * max(float(opt.light[2]), 0.0),
        )


FLOORS_PER_CAMERA = 8  # the floors kept per camera model (~5 MB each at 800x600)
_FLOORS: weakref.WeakKeyDictionary[CameraModel, OrderedDict] = weakref.WeakKeyDictionary()


def floor_images(
    camera: CameraModel, look: FloorLook
) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
    """(albedo (H, W) float32, vignette (H, W) float32 or None, lit floor (H, W, 3) BGR uint8)
    of ``camera`` with ``look``, read-only, computed once and kept for the last
    FLOORS_PER_CAMERA looks of that camera."""
    floors = _FLOORS.setdefault(camera, OrderedDict())
    images = floors.get(look)
    if images is None:
        images = _compute_floor(camera, camera_geometry(camera), look)
        floors[look] = images
        while len(floors) > FLOORS_PER_CAMERA:
            floors.popitem(last=False)
    else:
        floors.move_to_end(look)
    return images


def _compute_floor(
    camera: CameraModel, geo: CameraGeometry, opt: FloorLook
) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
    """Albedo of the floor (grey tiles with grout and a faint texture), the vignette, and the
    floor lit once (see `floor_images`)."""
    H, W = camera.height, camera.width
    o = camera.position.astype(np.float64)
    d = geo.rays.astype(np.float64)
    hit = d[..., 2] < -1e-9
    with np.errstate(divide='ignore', invalid='ignore'):
        t = np.where(hit, -o[2] / d[..., 2], 0.0)
    x = o[0] + t * d[..., 0]
    y = o[1] + t * d[..., 1]
    albedo = np.full((H, W), float(opt.floor_grey), dtype=np.float64)
    if opt.floor_contrast > 0:
        rng = np.random.default_rng(opt.floor_seed)
        table = rng.normal(0.0, opt.floor_contrast, (64, 64))
        T = opt.floor_tile
        ix = np.floor(x / T).astype(np.int64) % 64
        iy = np.floor(y / T).astype(np.int64) % 64
        albedo += table[ix, iy]
        # Grout lines, 6 mm wide, darker, anti-aliased with the pixel's floor footprint.
        foot = np.maximum(t * geo.pixel_angle / np.maximum(-d[..., 2], 1e-3), 1e-4)
        gx = np.abs((x / T - np.round(x / T)) * T)
        gy = np.abs((y / T - np.round(y / T)) * T)
        gd = np.minimum(gx, gy)
        grout = np.clip((0.003 - gd) / foot + 0.5, 0.0, 1.0)
        albedo -= 2.5 * opt.floor_contrast * grout
        # Faint fine texture, fixed to the pixels (does not change from frame to frame).
        albedo += rng.normal(0.0, 0.25 * opt.floor_contrast, (H, W))
    if opt.floor_markers:
        foot = np.maximum(t * geo.pixel_angle / np.maximum(-d[..., 2], 1e-3), 1e-4)
        rm = opt.marker_radius
        for mx, my in opt.floor_markers:
            dx, dy = x - mx, y - my
            rr = np.hypot(dx, dy)
            near = hit & (rr < rm + 2.0 * foot)
            if not np.any(near):
                continue
            f = foot[near]
            sx = np.clip(0.5 + dx[near] / f, 0.0, 1.0)
            sy = np.clip(0.5 + dy[near] / f, 0.0, 1.0)
            black = sx * sy + (1.0 - sx) * (1.0 - sy)  # quarters with dx dy > 0 are black
            inside = np.clip(0.5 + (rm - rr[near]) / f, 0.0, 1.0)
            val = 25.0 * black + 235.0 * (1.0 - black)
            albedo[near] += inside * (val - albedo[near])
    albedo = np.where(hit, albedo, 0.4 * opt.floor_grey)  # above the horizon: a wall
    vignette = None
    if opt.vignette > 0:
        cu, cv_ = (W - 1) / 2.0, (H - 1) / 2.0
        uu, vv = np.meshgrid(np.arange(W) - cu, np.arange(H) - cv_)
        r2 = (uu * uu + vv * vv) / (cu * cu + cv_ * cv_)
        vignette = (1.0 - opt.vignette * r2).astype(np.float32)
        albedo = albedo * vignette  # the floor is drawn through the same lens
    albedo = albedo.astype(np.float32)
    lit = np.clip(np.rint(albedo * opt.light), 0, 255).astype(np.uint8)
    floor = np.ascontiguousarray(np.repeat(lit[:, :, None], 3, axis=2))
    for a in (albedo, floor) if vignette is None else (albedo, floor, vignette):
        a.setflags(write=False)
    return albedo, vignette, floor


@dataclass(frozen=True)
class SceneBall:
    """One ball of a frame of several (:meth:`OverheadRenderer.render_balls`).

    Attributes:
        center_map: (3,) ball centre in map, m (on the floor: z = its radius).
        rotation: 3x3 rotation body (base_link) -> map.
        ball: its appearance (``glory_vision.arena_balls.load_arena_balls()``).
    """

    center_map: Any
    rotation: Any
    ball: BallAppearance


def _checked_pose(center_map: Any, rotation: Any, where: str) -> tuple[np.ndarray, np.ndarray]:
    """(centre (3,), rotation 3x3) as float64, the rotation re-orthonormalised; a ValueError
    naming ``where`` for a non-finite pose or a matrix that is not a rotation."""
    c = np.asarray(center_map, dtype=np.float64).reshape(3)
    rot = np.asarray(rotation, dtype=np.float64).reshape(3, 3)
    if not (np.all(np.isfinite(c)) and np.all(np.isfinite(rot))):
        raise ValueError(f'{where}: non-finite pose: centre {c.tolist()}')
    err = float(np.max(np.abs(rot.T @ rot - np.eye(3))))
    if err > 1e-3 or np.linalg.det(rot) < 0:
        raise ValueError(
            f'{where}: rotation (body -> map) is not a rotation matrix (max |R^T R - I| = '
            f'{err:.2g}, det {np.linalg.det(rot):.4f}): {rot.tolist()}'
        )
    if err > 1e-12:  # re-orthonormalise small drift (nearest rotation, polar decomposition)
        u, _, vt = np.linalg.svd(rot)
        rot = u @ vt
    return c, rot


class OverheadRenderer:
    """Renders BGR frames of the ball (or of several balls) seen by the overhead camera.

    Args:
        camera: the calibrated camera (``glory_vision.camera.load_camera()``).
        ball: the ball appearance of :meth:`render` (``glory_vision.ball.load_ball()``).
        options: :class:`RenderOptions` (default: clean image, light from above).
    """

    def __init__(
        self,
        camera: CameraModel,
        ball: BallAppearance | None = None,
        options: RenderOptions | None = None,
    ) -> None:
        self.camera = camera
        self.ball = ball if ball is not None else BallAppearance()
        self.options = options if options is not None else RenderOptions()
        self.frame_index = 0
        geo = camera_geometry(camera)
        self._rays = geo.rays
        look = FloorLook.of(self.options)
        albedo, vignette, self._floor = floor_images(camera, look)
        self._view = RenderView(
            origin=camera.position.astype(np.float64),
            width=camera.width,
            height=camera.height,
            geometry=geo,
            options=self.options,
            floor_albedo=albedo,
            vignette=vignette,
            floor_light=look.light,
        )

    @property
    def floor(self) -> np.ndarray:
        """The cached lit floor image (read-only, HxWx3 BGR uint8)."""
        return self._floor

    # ------------------------------------------------------------------------- per frame

    def ball_bbox(self, center_map: Any, radius: float | None = None) -> Box | None:
        """Pixel box (u0, v0, u1, v1), end-exclusive, that holds every pixel the ball
        (radius m; default this renderer's ball's) can touch; None if the ball is out of view
        (or the camera is inside it)."""
        c = np.asarray(center_map, dtype=np.float64).reshape(3)
        return ball_box(self._view, c, self.ball.radius if radius is None else float(radius))

    def _draw_occluder(self, img: np.ndarray) -> None:
        occ = self.options.occluder
        if occ is None:
            return
        colour = tuple(int(v) for v in occ.bgr)
        if occ.shape == 'rect':
            pts = cv2.boxPoints(((occ.center[0], occ.center[1]), occ.size, occ.angle_deg))
            cv2.fillConvexPoly(img, np.round(pts * 16).astype(np.int32), colour, cv2.LINE_AA, 4)
        else:
            cv2.ellipse(
                img,
                (int(round(occ.center[0] * 16)), int(round(occ.center[1] * 16))),
                (int(round(occ.size[0] * 8)), int(round(occ.size[1] * 8))),
                occ.angle_deg,
                0,
                360,
                colour,
                -1,
                cv2.LINE_AA,
                4,
            )

    def render(self, center_map: Any, rotation: Any) -> np.ndarray:
        """Render one frame of this renderer's ball.

        Args:
            center_map: (3,) ball centre in map, m (on the floor: z = R).
            rotation: 3x3 rotation body (base_link) -> map.
        Returns:
            HxWx3 uint8 BGR image (a new array). Each call advances the noise sequence.
        """
        c, rot = _checked_pose(center_map, rotation, 'render')
        return self._frame([(c, rot, self.ball)])

    def render_balls(self, balls: Sequence[SceneBall]) -> np.ndarray:
        """Render one frame with every ball of ``balls`` in it (none: the floor alone).

        Every ball's shadow is drawn first (overlapping shadows make one), then the balls
        from the farthest to the nearest centre from the camera, each blended over what is
        drawn, so a nearer ball covers a farther one where their images overlap (exact for
        balls of one radius apart; closer than 2R, in contact, the nearer centre wins). One ball
        gives the image of :meth:`render`, bit for bit. A ball out of view is skipped.

        Returns:
            HxWx3 uint8 BGR image (a new array). Each call advances the noise sequence once.
        Raises:
            ValueError: a non-finite pose or not a rotation (naming the ball's index), a
                ball that is not a `SceneBall`; nothing is drawn and the noise sequence
                does not advance.
        """
        poses = []
        for i, b in enumerate(balls):
            if not isinstance(b, SceneBall) or not isinstance(b.ball, BallAppearance):
                raise ValueError(
                    f'render_balls: ball {i}: expected a SceneBall(center_map, rotation, '
                    f'ball: BallAppearance), got a {type(b).__name__}'
                )
            c, rot = _checked_pose(b.center_map, b.rotation, f'render_balls: ball {i}')
            poses.append((c, rot, b.ball))
        return self._frame(poses)

    def _frame(self, poses: list[tuple[np.ndarray, np.ndarray, BallAppearance]]) -> np.ndarray:
        """Floor, shadows, balls far to near, occluder, then the camera's effects and noise."""
        opt = self.options
        view = self._view
        img = self._floor.copy()
        covers = [shadow_cover(view, c, ball.radius) for c, _, ball in poses]
        paint_shadows(view, img, [cv for cv in covers if cv is not None])
        far_first = sorted(poses, key=lambda p: -float(np.linalg.norm(p[0] - view.origin)))
        for c, rot, ball in far_first:
            draw_ball(view, img, c, rot, ball)
        self._draw_occluder(img)
        if opt.gain != 1.0 or opt.brightness != 0.0:
            # saturate(gain * img + brightness) (convertScaleAbs would mirror negatives)
            img = cv2.addWeighted(img, float(opt.gain), img, 0.0, float(opt.brightness))
        if opt.blur_ksize > 1:
            k = int(opt.blur_ksize)
            img = cv2.GaussianBlur(img, (k, k), float(opt.blur_sigma))
        if opt.noise_std > 0:
            cv2.setRNGSeed(int((opt.seed * 1_000_003 + self.frame_index) % (2**31 - 1)))
            H, W = img.shape[:2]
            noise = np.empty((H, W * 3), dtype=np.float32)  # one channel: same std for all
            cv2.randn(noise, 0.0, float(opt.noise_std))
            img = cv2.add(img, noise.reshape(H, W, 3), dtype=cv2.CV_8U)
        self.frame_index += 1
        return img
