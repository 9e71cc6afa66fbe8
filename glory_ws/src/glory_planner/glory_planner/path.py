"""Routes for the closed loop: a smoothed path with a speed profile, and projection onto it.

A `Route` is built from points in map [m] (a straight goal is the two-point route from the
ball to the goal, waypoints and nav_msgs/Path give more):

1. **Clean-up.** Non-finite points are refused; consecutive points closer than
   `min_point_spacing` are merged (a repeated point is not an error); fewer than two distinct
   points is a degenerate path (refused by the caller with the reason).
2. **Corner rounding.** Each interior vertex with turn angle theta is replaced by a circular arc
   tangent to both segments, the largest the geometry allows (half of the shorter adjacent
   segment / tan(theta / 2): on a densely sampled curve this recovers its own radius) within
   the allowed deviation: the arc passes the vertex at r (1 / cos(theta / 2) - 1) <=
   `corner_deviation` (paths), or a quarter of the tolerance (waypoints the ball must
   pass). A corner turning more than `sharp_turn` (120 deg) is not rounded: the ball has to
   reverse there, so it is a stop.
3. **Resampling** every `spacing` m; tangent and signed curvature per sample (the arcs' exact
   1/r, 0 on straight parts).
4. **Speed profile.** The curvature limit: on a curve of curvature k at speed v the world COM
   offset must supply the rolling resistance (h_f = c v / (M g R)) and the centripetal
   acceleration (h_c = v^2 k / G, G = M g R / I_P, Eqs. (8)-(10) about the contact point), and
   the body-frame COM must turn with the roll at v / R: (v / R) |h| <= S, S = rho m_w d_w f / M
   the COM slew the steppers deliver (the sustainable-speed derivation, docs/planner.md),
   with the slew fraction of the cruise; plus a lateral-acceleration cap. A backward pass
   limits the speed ahead of every curve and every stop to sqrt(v_next^2 + 2 a_b ds).
   The cruise (which adapts to the estimated friction) and the goal's max_speed are applied
   at run time on top, with the same brake-distance law as the straight line.

`project` finds the point of the route nearest the ball, searching forward from the previous
one (a figure-eight crosses itself; the search window keeps the follower on its branch).
Pure numpy, no ROS.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
import math

from glory_common.params import setting, validate_fields
import numpy as np

from .robot import RobotConstants


@dataclass(frozen=True)
class PathConfig:
    """Path smoothing, speed-profile and size limits (SI units); ranges enforced here."""

    corner_deviation: float = setting(
        0.05,
        'path: largest distance of a rounded corner from the path vertex',
        unit='m',
        min=0.0,
        min_open=True,
    )
    spacing: float = setting(
        0.005, 'path: resampling step of the smoothed path', unit='m', min=0.001, max=0.05
    )
    min_point_spacing: float = setting(
        0.002, 'path: consecutive points closer than this are merged', unit='m', min=0.0
    )
    lateral_accel_max: float = setting(
        0.05, 'path: bound of the centripetal acceleration', unit='m/s^2', min=0.0, min_open=True
    )
    slew_fraction: float = setting(
        0.9, 'path: share of the COM slew rate a curve may use', min=0.0, min_open=True, max=1.0
    )
    sharp_turn: float = setting(
        1.6,
        'path: a corner turning more than this is a stop (the ball reverses there)',
        unit='rad',
        min=0.5,
        max=math.pi,
    )
    corner_speed_min: float = setting(
        0.02,
        'path: the curvature limit never goes below this (a sharp corner is crept '
        'round, not stopped at)',
        unit='m/s',
        min=0.001,
    )
    off_path_distance: float = setting(
        0.15,
        'path: farther from the path the ball only returns to it (the speed along it '
        'falls linearly to 0 at this cross-track)',
        unit='m',
        min=0.01,
    )
    max_waypoints: int = setting(1000, 'waypoints accepted in one goal', min=1)
    max_path_points: int = setting(20000, 'poses accepted in one path', min=2)
    search_window: float = setting(
        0.05,
        'path: how far ahead of the last nearest point the next is searched (short: '
        'a corner is not cut where its legs run close)',
        unit='m',
        min=0.005,
    )
    lookahead_time: float = setting(
        0.25, 'path: the direction and curvature are taken this far ahead', unit='s', min=0.0
    )

    def __post_init__(self) -> None:
        validate_fields(self)


class PathError(ValueError):
    """Points that do not make a path (the text says which and why)."""


def clean_points(points: np.ndarray, min_spacing: float) -> tuple[np.ndarray, list[int], int]:
    """Merge consecutive points closer than ``min_spacing`` m.

    Returns (kept points (K, 2), index into the kept points of every input point, number
    merged). PathError for a non-finite point (names its index).
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    bad = np.nonzero(~np.all(np.isfinite(pts), axis=1))[0]
    if len(bad):
        raise PathError(f'point {int(bad[0])} is not finite: {pts[bad[0]].tolist()}')
    kept = [pts[0]]
    where = [0]
    for p in pts[1:]:
        if math.hypot(*(p - kept[-1])) > min_spacing:
            kept.append(p)
        where.append(len(kept) - 1)
    return np.asarray(kept), where, len(pts) - len(kept)


def _rounded(points: np.ndarray, deviation: float, sharp: float) -> tuple[list[tuple], list]:
    """Pieces of the smoothed path: ('line', a, b) and ('arc', centre, r, a0, dtheta), and
    the indices of the vertices turning more than ``sharp`` rad (kept sharp: stops)."""
    pieces: list[tuple] = []
    sharp_corners: list[int] = []
    n = len(points)
    cur = points[0]
    for i in range(1, n - 1):
        a, b, c = points[i - 1], points[i], points[i + 1]
        u1, u2 = b - a, c - b
        l1, l2 = math.hypot(*u1), math.hypot(*u2)
        u1, u2 = u1 / l1, u2 / l2
        cross = u1[0] * u2[1] - u1[1] * u2[0]
        theta = math.atan2(cross, float(u1 @ u2))  # signed turn angle
        if abs(theta) < 1e-6:
            continue
        half = abs(theta) / 2.0
        t = math.tan(half)
        r = 0.5 * min(l1, l2) / t
        sag = 1.0 / math.cos(half) - 1.0
        if sag > 1e-12:
            r = min(r, deviation / sag)
        if abs(theta) > sharp or r < 1e-4:  # a reversal: a sharp stop-and-turn
            pieces.append(('line', cur, b.copy()))
            pieces.append(('tip',))
            cur = b.copy()
            sharp_corners.append(i)
            continue
        d = r * t
        p_in, p_out = b - u1 * d, b + u2 * d
        left = np.array([-u1[1], u1[0]]) * math.copysign(1.0, theta)
        centre = p_in + left * r
        a0 = math.atan2(p_in[1] - centre[1], p_in[0] - centre[0])
        pieces.append(('line', cur, p_in))
        pieces.append(('arc', centre, r, a0, theta))
        cur = p_out
    pieces.append(('line', cur, points[-1].copy()))
    return pieces, sharp_corners


@dataclass
class Route:
    """A smoothed, resampled path with its curvature-limited speed profile.

    xy (M, 2) m; s (M,) arc length m; tangent (M, 2); kappa (M,) signed curvature 1/m (left
    positive); v_curve (M,) m/s: the curvature and stop limits after the backward pass
    (without the cruise); waypoint_s: arc length of each input waypoint's nearest sample;
    stops: arc lengths where the ball must come to rest (the end always).
    """

    xy: np.ndarray
    s: np.ndarray
    tangent: np.ndarray
    kappa: np.ndarray
    v_curve: np.ndarray
    waypoints: np.ndarray
    waypoint_s: np.ndarray
    stops: np.ndarray
    merged: int = 0

    @property
    def length(self) -> float:
        return float(self.s[-1])

    @property
    def end(self) -> np.ndarray:
        return self.xy[-1]

    def index_at(self, s: float) -> int:
        return int(min(max(np.searchsorted(self.s, s), 0), len(self.s) - 1))

    def project(
        self,
        p: np.ndarray,
        hint: int,
        window: float,
        lost: float = 0.15,
        s_max: float = math.inf,
        s_min: float = -math.inf,
    ) -> tuple[int, float, float, float, np.ndarray]:
        """Nearest sample to p searched in [s(hint) - window / 4, s(hint) + window]; if that
        one is more than ``lost`` m away, in [s(hint) - lost, s(hint) + 3 lost]; never beyond
        ``s_max`` (the next stop: a pushed ball may not skip a part of the route) nor before
        ``s_min`` (the last stop made). Returns (index, s clamped to
        the route, s unclamped (along the tangent beyond the ends), signed cross-track m,
        left positive, the nearest point of the route (2,) m)."""
        s0 = self.s[hint]
        top = min(s_max + 1e-9, float(self.s[-1]))
        for back, ahead in ((0.25 * window, window), (lost, 3.0 * lost)):
            lo = int(np.searchsorted(self.s, max(s0 - back, s_min - 1e-9)))
            hi = max(int(np.searchsorted(self.s, min(s0 + ahead, top), side='right')), lo + 1)
            seg = self.xy[lo:hi]
            d2 = (seg[:, 0] - p[0]) ** 2 + (seg[:, 1] - p[1]) ** 2
            j = int(np.argmin(d2))
            i = lo + j
            if d2[j] <= lost * lost:
                break
        t = self.tangent[i]
        rel = p - self.xy[i]
        along = float(t @ rel)
        s_free = float(self.s[i] + along)
        s = min(max(s_free, 0.0, s_min), float(self.s[-1]))
        e = float(t[0] * rel[1] - t[1] * rel[0])
        # the foot point stays on the sample's own segments (at a sharp corner the tangent
        # line runs far from the route)
        lo_s = self.s[i - 1] - self.s[i] if i > 0 else 0.0
        hi_s = self.s[i + 1] - self.s[i] if i + 1 < len(self.s) else 0.0
        foot = self.xy[i] + t * min(max(along, lo_s), hi_s)
        return i, s, s_free, e, foot


def build_route(
    points: Sequence[Sequence[float]],
    config: PathConfig,
    brake_decel: float,
    speed_limit: float,
    *,
    corner_deviation: float | None = None,
    stop_at: Sequence[int] = (),
    allow_point: bool = False,
    robot: RobotConstants | None = None,
    step_rate: float = 100.0,
    friction: float = 0.8,
) -> Route:
    """Route through ``points`` (N, 2) m (see the module docstring).

    speed_limit: m/s ceiling of the profile (the planner's cruise cap); corner_deviation: m,
    None = the config's (paths), waypoints pass half their tolerance; stop_at: indices of
    input points to stop at (the last is always a stop); allow_point: a single distinct
    point gives a zero-length route (hold there; a ball already at its goal). PathError when
    the points do not make a path.
    """
    raw = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(raw) < 2:
        raise PathError(f'{len(raw)} point(s): a path needs at least two')
    pts, where, merged = clean_points(raw, config.min_point_spacing)
    if len(pts) < 2 and allow_point:
        p0 = pts[-1]
        return Route(
            xy=p0[None, :].copy(),
            s=np.zeros(1),
            tangent=np.array([[1.0, 0.0]]),
            kappa=np.zeros(1),
            v_curve=np.full(1, float(speed_limit)),
            waypoints=raw.copy(),
            waypoint_s=np.zeros(len(raw)),
            stops=np.zeros(1),
            merged=merged,
        )
    if len(pts) < 2:
        raise PathError(
            f'all {len(raw)} points lie within {config.min_point_spacing} m of each other'
        )
    dev = config.corner_deviation if corner_deviation is None else corner_deviation
    pieces, _ = _rounded(pts, dev, config.sharp_turn)
    xy, kappa, tips = _sample(pieces, pts[-1], config.spacing)
    # drop resampling duplicates (a zero-length line between two arcs)
    keep = np.ones(len(xy), bool)
    keep[1:] = np.hypot(*(np.diff(xy, axis=0).T)) > 1e-9
    xy, kappa = xy[keep], kappa[keep]
    new_index = np.cumsum(keep) - 1
    ds = np.hypot(*(np.diff(xy, axis=0).T))
    s = np.concatenate([[0.0], np.cumsum(ds)])
    tangent = np.empty_like(xy)
    d = np.diff(xy, axis=0) / ds[:, None]
    tangent[:-1] = d
    tangent[-1] = d[-1]
    curve = (robot, step_rate, friction) if robot is not None else None
    v_curve = _curve_limits(kappa, ds, config, speed_limit, brake_decel, curve)
    wp_s = _waypoint_arc(raw, xy, s)
    stops = {float(wp_s[i]) for i in stop_at if 0 <= i < len(raw)} | {float(s[-1])}
    for k in tips:  # a sharp corner: a stop at its sample
        stops.add(float(s[new_index[min(k, len(new_index) - 1)]]))
    stops = sorted(stops)
    # the stops themselves are applied at run time (the brake law toward the next stop):
    # a stop once made must let the ball go on
    return Route(
        xy=xy,
        s=s,
        tangent=tangent,
        kappa=kappa,
        v_curve=v_curve,
        waypoints=raw.copy(),
        waypoint_s=wp_s,
        stops=np.asarray(stops),
        merged=merged,
    )


def _sample(pieces: list, end: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """The pieces of a rounded polyline (`_rounded`) sampled every ``h`` m: positions (M, 2)
    m ending at ``end``, signed curvature (M,) 1/m, and the sample index of each sharp corner
    (the next piece starts there)."""
    xy_l, kap_l = [], []
    tips: list[int] = []
    count = 0
    for piece in pieces:
        if piece[0] == 'tip':
            tips.append(count)
            continue
        if piece[0] == 'line':
            a, b = piece[1], piece[2]
            L = math.hypot(*(b - a))
            if L < 1e-9:  # two arcs meeting (a densely sampled curve)
                continue
            n = max(1, int(math.ceil(L / h)))
            f = np.arange(n) / n
            xy_l.append(a[None, :] + f[:, None] * (b - a)[None, :])
            kap_l.append(np.zeros(n))
            count += n
        else:
            _, c, r, a0, dth = piece
            n = max(2, int(math.ceil(r * abs(dth) / h)))
            ang = a0 + dth * np.arange(n) / n
            xy_l.append(np.stack([c[0] + r * np.cos(ang), c[1] + r * np.sin(ang)], axis=1))
            kap_l.append(np.full(n, math.copysign(1.0 / r, dth)))
            count += n
    xy = np.concatenate(xy_l + [end[None, :]])
    kappa = np.concatenate(kap_l + [np.zeros(1)])
    return xy, kappa, tips


def _curve_limits(
    kappa: np.ndarray,
    ds: np.ndarray,
    config: PathConfig,
    speed_limit: float,
    brake_decel: float,
    curve: tuple[RobotConstants, float, float] | None,
) -> np.ndarray:
    """The speed limit (m/s) at each sample: ``speed_limit``, on curves the lateral
    acceleration cap and (``curve``: robot, step rate, friction) what the weights sustain,
    never below ``corner_speed_min``; then a backward pass makes every limit reachable at
    ``brake_decel`` (only curves limit)."""
    v_curve = np.full(len(kappa), float(speed_limit))
    k_abs = np.abs(kappa)
    curved = k_abs > 1e-9
    v_curve[curved] = np.minimum(
        v_curve[curved], np.sqrt(config.lateral_accel_max / k_abs[curved])
    )
    if curve is not None:
        robot, step_rate, friction = curve
        v_curve[curved] = np.minimum(
            v_curve[curved],
            curve_speed_limit(robot, k_abs[curved], step_rate, friction, config.slew_fraction),
        )
    v_curve = np.maximum(v_curve, min(config.corner_speed_min, float(speed_limit)))
    if np.any(curved):
        vc = v_curve.tolist()
        for i in range(len(vc) - 2, -1, -1):
            vc[i] = min(vc[i], math.sqrt(vc[i + 1] * vc[i + 1] + 2.0 * brake_decel * ds[i]))
        v_curve = np.asarray(vc)
    return v_curve


def _waypoint_arc(raw: np.ndarray, xy: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Arc length (m) of the nearest sample of each input point, in order along the route
    (the last at the end)."""
    wp_s = np.zeros(len(raw))
    j = 0
    for k, p in enumerate(raw):
        seg = xy[j:]
        i = j + int(np.argmin(np.hypot(seg[:, 0] - p[0], seg[:, 1] - p[1])))
        if k < len(raw) - 1:
            # do not jump past the next point's neighbourhood on a self-crossing route
            j = i
        wp_s[k] = s[i]
    wp_s[-1] = s[-1]
    return wp_s


def curve_speed_limit(
    robot: RobotConstants,
    kappa: np.ndarray,
    step_rate: float,
    friction: float,
    slew_fraction: float,
) -> np.ndarray:
    """Highest speed (m/s) the weights sustain on curvature ``kappa`` (1/m): the COM offset
    for the rolling resistance and the centripetal acceleration, turned at the roll rate,
    within ``slew_fraction`` of the steppers' COM slew (module docstring). Bisection."""
    rb = robot
    MgR = rb.mass * rb.gravity * rb.R
    G = rb.accel_gain()
    S = slew_fraction * rb.rho * rb.weight_mass * rb.step * step_rate / rb.mass
    k = np.asarray(kappa, dtype=float)
    lo = np.zeros_like(k)
    hi = np.full_like(k, 1.0)
    for _ in range(40):
        v = 0.5 * (lo + hi)
        need = (v / rb.R) * np.hypot(friction * v / MgR, v * v * k / G)
        ok = need <= S
        lo = np.where(ok, v, lo)
        hi = np.where(ok, hi, v)
    return lo


def remaining_times(route: Route, speed: float, brake: float) -> np.ndarray:
    """Time still to go (s) from every sample to the end at the profile's speed (capped at
    ``speed``, braking at ``brake`` to the stops): the feedback's estimated time remaining."""
    v = np.minimum(route.v_curve, speed)
    for st in route.stops:
        ahead = route.s <= st
        v[ahead] = np.minimum(v[ahead], np.sqrt(2.0 * brake * (st - route.s[ahead])))
    ds = np.diff(route.s)
    vm = np.maximum(0.5 * (v[1:] + v[:-1]), 0.02)
    dt = ds / vm
    return np.concatenate([np.cumsum(dt[::-1])[::-1], [0.0]])


def time_optimal(route: Route, speed: float, accel: float, brake: float) -> float:
    """Time (s) of the fastest profile within the route's limits and ``speed`` (m/s): forward
    pass at ``accel``, backward pass at ``brake`` (m/s^2), from rest. The reference for the
    square's time target."""
    v = np.minimum(route.v_curve, speed)
    ds = np.diff(route.s)
    v[0] = 0.0
    for i in range(1, len(v)):
        v[i] = min(v[i], math.sqrt(v[i - 1] ** 2 + 2.0 * accel * ds[i - 1]))
    for i in range(len(v) - 2, -1, -1):
        v[i] = min(v[i], math.sqrt(v[i + 1] ** 2 + 2.0 * brake * ds[i]))
    vm = 0.5 * (v[1:] + v[:-1])
    return float(np.sum(ds / np.maximum(vm, 1e-6)))
