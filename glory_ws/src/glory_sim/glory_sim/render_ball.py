"""Drawing one ball and its shadow into a frame of the overhead camera renderer.

The per-frame drawing of :class:`glory_sim.render.OverheadRenderer` (that module's docstring
and docs/camera.md describe the method): :func:`ball_box` finds the pixels a ball can touch
from the coarse grid of cell rays, :func:`shadow_cover` the floor pixels its shadow darkens
(with their shadow fraction), :func:`paint_shadows` lights the floor under the shadows of
all the balls of a frame (the union: the darkest of the overlapping shadows), and
:func:`draw_ball` shades the ball and blends it over what is already drawn by its coverage.
:class:`RenderView` is what these need of the renderer (camera geometry, options, floor).
No ROS imports.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import TYPE_CHECKING

from glory_vision.ball import BallAppearance
import numpy as np

from .render_options import RenderOptions

if TYPE_CHECKING:  # render.py imports this module
    from .render import CameraGeometry

__all__ = ['CELL', 'RenderView', 'ball_box', 'draw_ball', 'paint_shadows', 'shadow_cover']

CELL = 8  # px, side of the coarse grid cells used to find the ball's bounding box

Box = tuple[int, int, int, int]  # u0, v0, u1, v1 (end-exclusive) pixels


@dataclass(frozen=True)
class RenderView:
    """What drawing a ball needs of its renderer (read-only arrays).

    origin: (3,) camera optical centre in map, m; width, height: image size, px; geometry:
    the camera's rays (:class:`glory_sim.render.CameraGeometry`); options:
    the renderer's options; floor_albedo (H, W) float32 and vignette (H, W) float32 or None:
    of the cached floor; floor_light: the floor's light factor under full light.
    """

    origin: np.ndarray
    width: int
    height: int
    geometry: CameraGeometry
    options: RenderOptions
    floor_albedo: np.ndarray
    vignette: np.ndarray | None
    floor_light: float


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


def cells_to_box(view: RenderView, cells: np.ndarray) -> Box | None:
    """Pixel box of the marked cells of the coarse grid (None if none is marked)."""
    rows = np.flatnonzero(cells.any(axis=1))
    if rows.size == 0:
        return None
    cols = np.flatnonzero(cells.any(axis=0))
    S = CELL
    return (
        int(cols[0] * S),
        int(rows[0] * S),
        min(int((cols[-1] + 1) * S), view.width),
        min(int((rows[-1] + 1) * S), view.height),
    )


def ball_box(view: RenderView, c: np.ndarray, radius: float) -> Box | None:
    """Pixel box that holds every pixel a ball of ``radius`` m centred at ``c`` (map, m) can
    touch; None if it is out of view (or the camera is inside it)."""
    v = c - view.origin
    L = float(np.linalg.norm(v))
    r = radius
    if L <= r * 1.0001:
        return None
    ang = math.asin(r / L) + view.geometry.cell_radius
    if ang >= math.pi:
        cells = np.ones(view.geometry.cell_rays.shape[:2], dtype=bool)
    else:
        cells = view.geometry.cell_rays @ (v / L) >= math.cos(ang)
    return cells_to_box(view, cells)


def shadow_cover(view: RenderView, c: np.ndarray, radius: float) -> tuple[Box, np.ndarray] | None:
    """(box, fraction (h, w) float64 0..1 of the light the ball blocks at each floor pixel
    of the box), soft-edged; None without a shadow in view."""
    opt = view.options
    light = opt.light
    r = radius
    if opt.shadow <= 0 or light[2] <= 0.05 or c[2] - r > 10.0:
        return None
    # Footprint of the sphere's shadow on z = 0: ellipse around s, axes r and r / l_z.
    s = c[:2] - light[:2] * (c[2] / light[2])
    horiz = np.linalg.norm(light[:2])
    e_par = light[:2] / horiz if horiz > 1e-9 else np.array([1.0, 0.0])
    e_perp = np.array([-e_par[1], e_par[0]])
    grow = view.geometry.cell_floor_radius + opt.shadow_softness + 0.01
    a, b = r / light[2] + grow, r + grow
    rel = view.geometry.cell_floor - s
    with np.errstate(invalid='ignore'):
        cells = ((rel @ e_par) / a) ** 2 + ((rel @ e_perp) / b) ** 2 <= 1.0
    box = cells_to_box(view, cells)
    if box is None:
        return None
    u0, v0, u1, v1 = box
    d = view.geometry.rays[v0:v1, u0:u1].astype(np.float64)
    o = view.origin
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
    foot = t * view.geometry.pixel_angle / np.maximum(-dz, 1e-3)
    soft = np.maximum(opt.shadow_softness, foot)
    sh = np.clip((r - dist) / soft + 0.5, 0.0, 1.0) * (along < 0) * floor_hit
    if not np.any(sh > 0):
        return None
    return box, sh


def _overlap(a: Box, b: Box) -> Box | None:
    u0, v0 = max(a[0], b[0]), max(a[1], b[1])
    u1, v1 = min(a[2], b[2]), min(a[3], b[3])
    return (u0, v0, u1, v1) if u0 < u1 and v0 < v1 else None


def _crop(a: np.ndarray, box: Box, sub: Box) -> np.ndarray:
    """The part ``sub`` of an array ``a`` that covers ``box`` (a view)."""
    return a[sub[1] - box[1] : sub[3] - box[1], sub[0] - box[0] : sub[2] - box[0]]


def paint_shadows(view: RenderView, img: np.ndarray, covers: list[tuple[Box, np.ndarray]]) -> None:
    """Relight the floor of ``img`` in each shadow's box from the floor albedo, darkened by
    the largest shadow fraction of the shadows there (so overlapping shadows make one
    shadow, the union, not a double darkening)."""
    opt = view.options
    full = view.floor_light
    dark = opt.ambient + opt.diffuse * opt.light[2] * (1.0 - opt.shadow)
    for k, (box, sh) in enumerate(covers):
        for other, sh_o in covers[:k]:
            ov = _overlap(box, other)
            if ov is None:
                continue
            mine = _crop(sh, box, ov)
            np.maximum(mine, _crop(sh_o, other, ov), out=mine)
        u0, v0, u1, v1 = box
        lit = view.floor_albedo[v0:v1, u0:u1] * (full + (dark - full) * sh)
        img[v0:v1, u0:u1] = np.clip(np.rint(lit), 0, 255).astype(np.uint8)[..., None]


def draw_ball(
    view: RenderView, img: np.ndarray, c: np.ndarray, rot: np.ndarray, ball: BallAppearance
) -> None:
    """Draw ``ball`` centred at ``c`` (map, m) with rotation ``rot`` (body -> map) over
    ``img`` (shaded, stripes, blended by its anti-aliased coverage)."""
    box = ball_box(view, c, ball.radius)
    if box is None:
        return
    u0, v0, u1, v1 = box
    opt = view.options
    r = ball.radius
    d = view.geometry.rays[v0:v1, u0:u1]
    oc = (view.origin - c).astype(np.float32)
    L = float(np.linalg.norm(oc))
    b = d @ oc  # (h, w): d . (O - C)
    cos_t = np.clip(-b / L, -1.0, 1.0)
    theta = np.arccos(cos_t)
    theta_s = math.asin(r / L)
    if opt.antialias:
        g = _grad_mag(theta)
        g = np.maximum(g, 0.25 * view.geometry.pixel_angle)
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
    paint = np.asarray(ball.stripe_bgr, dtype=np.float32)
    albedo = shell + stripe[..., None] * (paint - shell)
    light = opt.light.astype(np.float32)
    lam = np.maximum(n @ light, 0.0)
    shade = opt.ambient + opt.diffuse * lam
    colour = albedo * shade[..., None]
    if opt.specular > 0:
        half = light - d  # l + v, v = -d (towards the camera)
        half /= np.linalg.norm(half, axis=2, keepdims=True)
        spec = opt.specular * np.maximum(np.sum(n * half, axis=2), 0.0) ** opt.shininess
        colour += (255.0 * spec * (lam > 0))[..., None]
    if view.vignette is not None:
        colour *= view.vignette[v0:v1, u0:u1, None]
    under = img[v0:v1, u0:u1].astype(np.float32)
    out = under + cov[..., None] * (colour - under)
    img[v0:v1, u0:u1] = np.clip(out + 0.5, 0, 255).astype(np.uint8)
