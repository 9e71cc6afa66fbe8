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
   `corner_deviation` (paths), or half the tolerance (waypoints the ball must pass).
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
        0.05, 'path: largest distance of a rounded corner from the path vertex', unit='m',
        min=0.0, min_open=True,
    )  # fmt: skip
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
    max_waypoints: int = setting(1000, 'waypoints accepted in one goal', min=1)
    max_path_points: int = setting(20000, 'poses accepted in one path', min=2)
    search_window: float = setting(
        0.4, 'path: how far ahead of the last nearest point the next is searched', unit='m',
        min=0.01,
    )  # fmt: skip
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


def _rounded(points: np.ndarray, deviation: float) -> list[tuple]:
    """Pieces of the smoothed path: ('line', a, b) and ('arc', centre, r, a0, dtheta)."""
    pieces: list[tuple] = []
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
        if abs(theta) > math.pi - 1e-3 or r < 1e-4:  # a reversal: a sharp stop-and-turn
            pieces.append(('line', cur, b.copy()))
            cur = b.copy()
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
    return pieces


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

    def project(self, p: np.ndarray, hint: int, window: float) -> tuple[int, float, float, float]:
        """Nearest sample to p searched in [s(hint) - window / 4, s(hint) + window]; a
        global search if that one is more than ``window`` away. Returns (index, s clamped to
        the route, s unclamped (along the tangent beyond the ends), signed cross-track m,
        left positive)."""
        s0 = self.s[hint]
        lo = int(np.searchsorted(self.s, s0 - 0.25 * window))
        hi = int(np.searchsorted(self.s, s0 + window)) + 1
        seg = self.xy[lo:hi]
        d2 = (seg[:, 0] - p[0]) ** 2 + (seg[:, 1] - p[1]) ** 2
        j = int(np.argmin(d2))
        if d2[j] > window * window:
            d2 = (self.xy[:, 0] - p[0]) ** 2 + (self.xy[:, 1] - p[1]) ** 2
            i = int(np.argmin(d2))
        else:
            i = lo + j
        t = self.tangent[i]
        rel = p - self.xy[i]
        along = float(t @ rel)
        s_free = float(self.s[i] + along)
        s = min(max(s_free, 0.0), float(self.s[-1]))
        e = float(t[0] * rel[1] - t[1] * rel[0])
        return i, s, s_free, e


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
    pieces = _rounded(pts, dev)
    xy_l, kap_l = [], []
    h = config.spacing
    for piece in pieces:
        if piece[0] == 'line':
            a, b = piece[1], piece[2]
            L = math.hypot(*(b - a))
            n = max(1, int(math.ceil(L / h)))
            f = np.arange(n) / n
            xy_l.append(a[None, :] + f[:, None] * (b - a)[None, :])
            kap_l.append(np.zeros(n))
        else:
            _, c, r, a0, dth = piece
            n = max(2, int(math.ceil(r * abs(dth) / h)))
            ang = a0 + dth * np.arange(n) / n
            xy_l.append(np.stack([c[0] + r * np.cos(ang), c[1] + r * np.sin(ang)], axis=1))
            kap_l.append(np.full(n, math.copysign(1.0 / r, dth)))
    xy = np.concatenate(xy_l + [pts[-1][None, :]])
    kappa = np.concatenate(kap_l + [np.zeros(1)])
    # drop resampling duplicates (a zero-length line between two arcs)
    keep = np.ones(len(xy), bool)
    keep[1:] = np.hypot(*(np.diff(xy, axis=0).T)) > 1e-9
    xy, kappa = xy[keep], kappa[keep]
    ds = np.hypot(*(np.diff(xy, axis=0).T))
    s = np.concatenate([[0.0], np.cumsum(ds)])
    tangent = np.empty_like(xy)
    d = np.diff(xy, axis=0) / ds[:, None]
    tangent[:-1] = d
    tangent[-1] = d[-1]
    v_curve = np.full(len(xy), float(speed_limit))
    k_abs = np.abs(kappa)
    curved = k_abs > 1e-9
    v_curve[curved] = np.minimum(
        v_curve[curved], np.sqrt(config.lateral_accel_max / k_abs[curved])
    )
    if robot is not None:
        v_curve[curved] = np.minimum(
            v_curve[curved],
            curve_speed_limit(robot, k_abs[curved], step_rate, friction, config.slew_fraction),
        )
    # waypoints: nearest sample of each input point (in order along the route)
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
    stops = sorted({float(wp_s[i]) for i in stop_at if 0 <= i < len(raw)} | {float(s[-1])})
    # the stops themselves are applied at run time (the brake law toward the next stop):
    # a stop once made must let the ball go on
    # backward pass: able to brake at brake_decel to every later limit (only curves limit)
    if np.any(curved):
        vc = v_curve.tolist()
        for i in range(len(vc) - 2, -1, -1):
            vc[i] = min(vc[i], math.sqrt(vc[i + 1] * vc[i + 1] + 2.0 * brake_decel * ds[i]))
        v_curve = np.asarray(vc)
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
