"""Overhead camera renderer: what the 2.6 m camera of paper Sec. 3.2 sees.

A shaded blue sphere with the two red stripes of :mod:`glory_vision.ball`, drawn with the
ball's true orientation and perspective through the calibrated camera of
:mod:`glory_vision.camera` (lens distortion included), on a tiled grey floor.

How a frame is made (docs/camera.md has the details):

* Once per camera model (:func:`camera_geometry`, shared by its renderers): the unit ray of
  every pixel in ``map`` (through ``cv2.undistortPoints``, so any distortion model is handled
  exactly) and a coarse grid of those rays (8x8-pixel cells) to find the ball's pixels
  quickly; once per renderer: the lit floor image.
* Per frame: copy the floor; find the cells whose rays can hit the (slightly grown) sphere;
  in their bounding box intersect each pixel's ray with the sphere, take the surface point,
  rotate it into the body frame, test the stripes (|n . p| < sin(w / 2R)), shade (Lambert with
  a directional light from above plus ambient) and blend with the floor by the pixel's
  coverage. Coverage is anti-aliased analytically: the signed distance, in pixels, of the
  pixel centre from the silhouette (angle to the sphere centre against the silhouette's
  angular radius, divided by that angle's gradient per pixel) and likewise for the stripe
  edges. The 50 % coverage line is the exact silhouette.
* Then optional soft shadow, occluder, gain/brightness, Gaussian blur and Gaussian noise.

No ROS imports. Options come from the frozen :class:`RenderOptions` (with :class:`Occluder`,
validated at construction, in :mod:`glory_sim.render_options`).
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass
import math
from typing import Any
import weakref

import cv2
from glory_vision.ball import BallAppearance
from glory_vision.camera import CameraModel
import numpy as np

from .render_options import Occluder, RenderOptions

__all__ = [
    'CameraGeometry',
    'FloorLook',
    'Occluder',
    'OverheadRenderer',
    'RenderOptions',
    'camera_geometry',
    'floor_images',
]

_CELL = 8  # px, side of the coarse grid cells used to find the ball's bounding box


def _grad_mag(a: np.ndarray) -> np.ndarray:
    """|gradient| per pixel of a 2-D array (central differences; 0 along a length-1 axis)."""
    g2 = np.zeros(a.shape, dtype=np.float32)
    for axis in (0, 1):
        if a.shape[axis] >= 2:
            g = np.gradient(a, axis=axis)
            g2 += g * g
    return np.sqrt(g2)


def _ramp(signed_px: np.ndarray) -> np.ndarray:
    """Coverage of a pixel whose centre is signed_px pixels inside an edge (box filter)."""
    return np.clip(signed_px + 0.5, 0.0, 1.0)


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
    S = _CELL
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


class OverheadRenderer:
    """Renders BGR frames of the ball seen by the overhead camera.

    Args:
        camera: the calibrated camera (``glory_vision.camera.load_camera()``).
        ball: the ball appearance (``glory_vision.ball.load_ball()``).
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
        self._origin = camera.position.astype(np.float64)
        geo = camera_geometry(camera)
        self._rays = geo.rays
        self._pixel_angle = geo.pixel_angle
        self._cell_rays = geo.cell_rays
        self._cell_radius = geo.cell_radius
        self._cell_floor = geo.cell_floor
        self._cell_floor_radius = geo.cell_floor_radius
        look = FloorLook.of(self.options)
        self._floor_light = look.light
        self._floor_albedo, self._vignette, self._floor = floor_images(camera, look)

    @property
    def floor(self) -> np.ndarray:
        """The cached lit floor image (read-only, HxWx3 BGR uint8)."""
        return self._floor

    # ------------------------------------------------------------------------- per frame

    def ball_bbox(self, center_map: Any) -> tuple[int, int, int, int] | None:
        """Pixel box (u0, v0, u1, v1), end-exclusive, that holds every pixel the ball can
        touch; None if the ball is out of view (or the camera is inside it)."""
        c = np.asarray(center_map, dtype=np.float64).reshape(3)
        v = c - self._origin
        L = float(np.linalg.norm(v))
        r = self.ball.radius
        if L <= r * 1.0001:
            return None
        ang = math.asin(r / L) + self._cell_radius
        if ang >= math.pi:
            cells = np.ones(self._cell_rays.shape[:2], dtype=bool)
        else:
            cells = self._cell_rays @ (v / L) >= math.cos(ang)
        return self._cells_to_box(cells)

    def _cells_to_box(self, cells: np.ndarray) -> tuple[int, int, int, int] | None:
        rows = np.flatnonzero(cells.any(axis=1))
        if rows.size == 0:
            return None
        cols = np.flatnonzero(cells.any(axis=0))
        S = _CELL
        W, H = self.camera.width, self.camera.height
        return (
            int(cols[0] * S),
            int(rows[0] * S),
            min(int((cols[-1] + 1) * S), W),
            min(int((rows[-1] + 1) * S), H),
        )

    def _shadow(self, img: np.ndarray, c: np.ndarray) -> None:
        """Darken the floor where the ball blocks the light (soft edge)."""
        opt = self.options
        light = opt.light
        r = self.ball.radius
        if opt.shadow <= 0 or light[2] <= 0.05 or c[2] - r > 10.0:
            return
        # Footprint of the sphere's shadow on z = 0: ellipse around s, axes r and r / l_z.
        s = c[:2] - light[:2] * (c[2] / light[2])
        horiz = np.linalg.norm(light[:2])
        e_par = light[:2] / horiz if horiz > 1e-9 else np.array([1.0, 0.0])
        e_perp = np.array([-e_par[1], e_par[0]])
        grow = self._cell_floor_radius + opt.shadow_softness + 0.01
        a, b = r / light[2] + grow, r + grow
        rel = self._cell_floor - s
        with np.errstate(invalid='ignore'):
            cells = ((rel @ e_par) / a) ** 2 + ((rel @ e_perp) / b) ** 2 <= 1.0
        box = self._cells_to_box(cells)
        if box is None:
            return
        u0, v0, u1, v1 = box
        d = self._rays[v0:v1, u0:u1].astype(np.float64)
        o = self._origin
        dz = d[..., 2]
        floor_hit = dz < -1e-9
        t = np.where(floor_hit, -o[2] / np.where(floor_hit, dz, -1.0), 0.0)
        fx = o[0] + t * d[..., 0] - c[0]
        fy = o[1] + t * d[..., 1] - c[1]
        fz = -c[2]
        # Distance of the sphere centre from the line floor point + k light (k > 0).
        along = fx * light[0] + fy * light[1] + fz * light[2]
        dist2 = fx * fx + fy * fy + fz * fz - along * along
        dist = np.sqrt(np.maximum(dist2, 0.0))
        foot = t * self._pixel_angle / np.maximum(-dz, 1e-3)
        soft = np.maximum(opt.shadow_softness, foot)
        sh = np.clip((r - dist) / soft + 0.5, 0.0, 1.0) * (along < 0) * floor_hit
        if not np.any(sh > 0):
            return
        full = self._floor_light
        dark = opt.ambient + opt.diffuse * light[2] * (1.0 - opt.shadow)
        lit = self._floor_albedo[v0:v1, u0:u1] * (full + (dark - full) * sh)
        img[v0:v1, u0:u1] = np.clip(np.rint(lit), 0, 255).astype(np.uint8)[..., None]

    def _draw_ball(self, img: np.ndarray, c: np.ndarray, rot: np.ndarray) -> None:
        box = self.ball_bbox(c)
        if box is None:
            return
        u0, v0, u1, v1 = box
        opt = self.options
        ball = self.ball
        r = ball.radius
        d = self._rays[v0:v1, u0:u1]
        oc = (self._origin - c).astype(np.float32)
        L = float(np.linalg.norm(oc))
        b = d @ oc  # (h, w): d . (O - C)
        cos_t = np.clip(-b / L, -1.0, 1.0)
        theta = np.arccos(cos_t)
        theta_s = math.asin(r / L)
        if opt.antialias:
            g = _grad_mag(theta)
            g = np.maximum(g, 0.25 * self._pixel_angle)
            cov = _ramp((theta_s - theta) / g)
        else:
            cov = (theta <= theta_s).astype(np.float32)
        if not np.any(cov > 0):
            return
        # Surface point: the ray's entry point; for a miss, the closest point to the centre
        # (just outside the limb), so that edge pixels take the limb's colour.
        disc = np.maximum(b * b - (L * L - r * r), 0.0)
        t = -b - np.sqrt(disc)
        p = oc + t[..., None] * d  # P - C, map frame
        n = p / np.linalg.norm(p, axis=2, keepdims=True)
        nb = n @ rot.astype(np.float32)  # body frame: n_b = rot^T n  (row form n @ rot)
        gk = nb @ ball.stripe_normals.T.astype(np.float32)  # (h, w, 2): sin(angle to circle)
        sin_h = math.sin(ball.stripe_half_angle)
        stripe = np.zeros(cov.shape, dtype=np.float32)
        for k in range(gk.shape[2]):
            gkk = gk[..., k]
            if opt.antialias:
                gg = np.maximum(_grad_mag(gkk), 1e-6)
                sk = _ramp((sin_h - np.abs(gkk)) / gg)
            else:
                sk = (np.abs(gkk) < sin_h).astype(np.float32)
            np.maximum(stripe, sk, out=stripe)
        shell = np.asarray(ball.shell_bgr, dtype=np.float32)
        red = np.asarray(ball.stripe_bgr, dtype=np.float32)
        albedo = shell + stripe[..., None] * (red - shell)
        light = opt.light.astype(np.float32)
        lam = np.maximum(n @ light, 0.0)
        shade = opt.ambient + opt.diffuse * lam
        colour = albedo * shade[..., None]
        if opt.specular > 0:
            half = light - d  # l + v, v = -d (towards the camera)
            half /= np.linalg.norm(half, axis=2, keepdims=True)
            spec = opt.specular * np.maximum(np.sum(n * half, axis=2), 0.0) ** opt.shininess
            colour += (255.0 * spec * (lam > 0))[..., None]
        if self._vignette is not None:
            colour *= self._vignette[v0:v1, u0:u1, None]
        under = img[v0:v1, u0:u1].astype(np.float32)
        out = under + cov[..., None] * (colour - under)
        img[v0:v1, u0:u1] = np.clip(out + 0.5, 0, 255).astype(np.uint8)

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
        """Render one frame.

        Args:
            center_map: (3,) ball centre in map, m (on the floor: z = R).
            rotation: 3x3 rotation body (base_link) -> map.
        Returns:
            HxWx3 uint8 BGR image (a new array). Each call advances the noise sequence.
        """
        c = np.asarray(center_map, dtype=np.float64).reshape(3)
        rot = np.asarray(rotation, dtype=np.float64).reshape(3, 3)
        if not (np.all(np.isfinite(c)) and np.all(np.isfinite(rot))):
            raise ValueError(f'render: non-finite pose: centre {c.tolist()}')
        err = float(np.max(np.abs(rot.T @ rot - np.eye(3))))
        if err > 1e-3 or np.linalg.det(rot) < 0:
            raise ValueError(
                f'render: rotation (body -> map) is not a rotation matrix (max |R^T R - I| = '
                f'{err:.2g}, det {np.linalg.det(rot):.4f}): {rot.tolist()}'
            )
        if err > 1e-12:  # re-orthonormalise small drift (nearest rotation, polar decomposition)
            u, _, vt = np.linalg.svd(rot)
            rot = u @ vt
        opt = self.options
        img = self._floor.copy()
        self._shadow(img, c)
        self._draw_ball(img, c, rot)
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
