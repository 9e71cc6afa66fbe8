"""The metrics of one goal of a mission bag, from the track (pure numpy, no ROS).

A goal is judged over its span: from its arrival to the next goal's (the waypoints of a
FollowWaypoints goal share its arrival and its span). A final goal: where the ball was at the
span's end (``final_error_m``), when it came within the tolerance, the planner's REACHED; a
FollowPath or FollowWaypoints goal's ``max_cross_track_m`` is the track's largest distance
from the route the planner published (glory/planner/route), from where the ball was at the
goal's arrival through every point and on beyond the end, as the planner drives it (its own figure:
``planner_cross_track_m``). An intermediate waypoint: its closest approach during the goal
(``final_error_m``, ``final_m``; ``reached`` within the tolerance, as the action's
``reached_waypoints`` counts it), and when the planner moved on and where the ball was then
(``passed_s``, ``passed_at_m``, ``passed_error_m``).
"""

from __future__ import annotations

import math

from glory_common.mission_goals import MissionGoal
import numpy as np

from .mission_data import MissionData
from .planner_phase import PlannerPhase

#: The goals whose route is more than a straight line to the goal.
ROUTE_SOURCES = ('follow_path', 'follow_waypoints')


def route_cross_track(points: np.ndarray, route: np.ndarray, chunk: int = 512) -> np.ndarray:
    """|Cross-track| [m] of each point (N, 2) to the polyline ``route`` (M >= 1 points, m):
    the distance to its nearest segment, the first and the last continued beyond the route's
    ends (as the planner measures it: overshooting the end is not off the route)."""
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    route = np.asarray(route, dtype=float).reshape(-1, 2)
    if len(route) == 1:
        return np.linalg.norm(points - route[0], axis=1)
    a, ab = route[:-1], np.diff(route, axis=0)
    length2 = np.maximum(np.sum(ab * ab, axis=1), 1e-18)
    lo, hi = np.zeros(len(a)), np.ones(len(a))
    lo[0], hi[-1] = -np.inf, np.inf
    out = np.empty(len(points))
    for i in range(0, len(points), chunk):  # (chunk, M - 1) at a time
        rel = points[i : i + chunk, None, :] - a[None]
        u = np.clip(np.sum(rel * ab[None], axis=2) / length2, lo, hi)
        gap = rel - u[..., None] * ab[None]
        out[i : i + chunk] = np.sqrt(np.min(np.sum(gap * gap, axis=2), axis=1))
    return out


def _span_end(goal_t: np.ndarray, k: int) -> float:
    """When goal ``k``'s span ends [s]: the next goal's arrival (not a waypoint of the same
    FollowWaypoints goal: they share its arrival)."""
    later = goal_t[k + 1 :][goal_t[k + 1 :] > goal_t[k]]
    return float(later[0]) if len(later) else math.inf


def _waypoint(data: MissionData, g: MissionGoal, t: np.ndarray, xy: np.ndarray) -> dict:
    """When the planner moved on from a waypoint [s], where the ball was then [m] and how far
    from the waypoint (when its position is known)."""
    if g.end_ns is None:
        return {}
    tp = data.t_of_log(g.end_ns)
    j = int(np.argmin(np.abs(t - tp)))  # the track's sample nearest that moment
    out = {'passed_s': round(tp, 3), 'passed_at_m': [round(float(v), 4) for v in xy[j]]}
    if g.has_position:
        out['passed_error_m'] = round(float(np.hypot(xy[j, 0] - g.x, xy[j, 1] - g.y)), 4)
    return out


def _planner_reached(data: MissionData, goal: np.ndarray, t_begin: float, t_end: float):
    """When the planner first said REACHED for this goal [s], None if it did not."""
    if not len(data.status):
        return None
    st = data.t(data.status)
    sv = data.status.values
    hit = np.nonzero(
        (st >= t_begin)
        & (st <= t_end)
        & np.isclose(sv[:, 3], goal[0], atol=1e-6)
        & np.isclose(sv[:, 4], goal[1], atol=1e-6)
        & (sv[:, 0] == PlannerPhase.REACHED)
    )[0]
    return float(st[hit[0]]) if len(hit) else None


def _cross_track(g: MissionGoal | None, seg: np.ndarray, start: np.ndarray, goal) -> dict:
    """Largest cross-track [m]: to the published route (FollowPath, FollowWaypoints), else to
    the straight line from the start to the goal."""
    out = {}
    line = goal - start
    length = float(np.linalg.norm(line))
    if length > 0:
        rel = seg - start
        cross = (line[0] * rel[:, 1] - line[1] * rel[:, 0]) / length
        out['max_cross_track_m'] = round(float(np.max(np.abs(cross))), 4)
    planner = g is not None and math.isfinite(g.route_cross_track_m)
    if g is not None and g.source in ROUTE_SOURCES and g.route:
        route = np.vstack([start[None, :], np.asarray(g.route, dtype=float)])
        out['max_cross_track_m'] = round(float(np.max(route_cross_track(seg, route))), 4)
        if planner:
            out['planner_cross_track_m'] = round(g.route_cross_track_m, 4)
    elif planner:  # a bag without the route: the planner's own figure
        out['max_cross_track_m'] = round(g.route_cross_track_m, 4)
    return out


def goal_metrics(
    data: MissionData, k: int, tolerance: float = 0.02, start: np.ndarray | None = None
) -> dict:
    """Metrics of goal ``k`` of the bag over its span (module doc).

    source, verdict, outcome, reason: the goal as :mod:`glory_common.mission_goals` found it
    (``accepted`` when the planner drove to it, ``rejected`` with the planner's reason,
    ``unknown`` without planner statuses). mission_time_s: from the goal to the track's first
    sample within ``tolerance``; planner_reached_s: from the goal to the first REACHED status
    carrying it (None without). ``start``: where the ball was at the goal's arrival [m]
    (default: from the track).
    """
    track = data.odom if len(data.odom) else data.pose
    t = data.t(track)
    xy = track.values[:, :2]
    goal_t = data.t(data.goal)
    t_begin = float(goal_t[k])
    g = data.goals[k] if k < len(data.goals) else None
    t_end = _span_end(goal_t, k)
    goal = data.goal.values[k]
    idx = np.nonzero((t >= t_begin) & (t <= t_end))[0]
    i0 = int(np.clip(np.searchsorted(t, t_begin), 0, len(t) - 1))
    if start is None:
        start = xy[max(0, i0 - 1)] if t[i0] > t_begin and i0 > 0 else xy[i0]
    seg = xy[idx] if len(idx) else xy[i0 : i0 + 1]
    seg_t = t[idx] if len(idx) else t[i0 : i0 + 1]
    out: dict = {
        'source': g.label if g is not None else 'topic /goal_pose',
        'goal_m': [round(float(v), 4) for v in goal],
        'at_s': round(t_begin, 3),
        'start_m': [round(float(v), 4) for v in start],
        'verdict': g.verdict if g is not None else 'unknown',
    }
    if g is not None and g.outcome:
        out['outcome'] = g.outcome
    if g is not None and g.reason:
        out['reason'] = g.reason
    if out['verdict'] == 'rejected':
        return out
    if g is not None and not g.has_position:  # an intermediate waypoint of an older bag
        return {**out, **_waypoint(data, g, t, xy)}
    err = np.linalg.norm(seg - goal, axis=1)
    within = np.nonzero(err < tolerance)[0]
    entered_t = float(seg_t[within[0]]) if len(within) else None
    passing = g is not None and g.intermediate  # judged by its closest approach
    j = int(np.argmin(err)) if passing else len(err) - 1
    out['final_m'] = [round(float(v), 4) for v in seg[j]]
    out['final_error_m'] = round(float(err[j]), 4)
    if not passing:
        out.update(_cross_track(g, seg, start, goal))
        length = np.sum(np.linalg.norm(np.diff(seg, axis=0), axis=1))
        out['path_length_m'] = round(float(length), 4)
    out['reached'] = bool(err[j] < tolerance)
    out['mission_time_s'] = round(entered_t - t_begin, 3) if entered_t is not None else None
    if passing:
        return {**out, **_waypoint(data, g, t, xy)}
    planner_t = _planner_reached(data, goal, t_begin, t_end)
    out['planner_reached_s'] = round(planner_t - t_begin, 3) if planner_t is not None else None
    return out
