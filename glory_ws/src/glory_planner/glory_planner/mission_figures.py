"""Figures of an in-process mission's true track (no ROS): how the ball came to rest after
an event (`stop_figures`), after the planner's death (`death_figures`), and the distance of
a track to a route (`route_deviation`)."""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Protocol

import numpy as np

from .stop_sequence import StopPlan


@dataclass(frozen=True)
class StopFigures:
    """How the ball came to rest after an event (ground truth; SI units)."""

    speed_at_event: float  # m/s
    time_to_rest: float  # s from the event to the first speed below rest_speed (inf: never)
    distance_to_rest: float  # m, largest displacement from the position at the event until rest
    drift_after_rest: float  # m, largest displacement from the rest point afterwards
    rest_speed: float = 0.01  # m/s


class TrueTrack(Protocol):
    """A true track: times ``t`` (N,) s and positions ``true_xy`` (N, 2) m (a MissionResult)."""

    t: np.ndarray
    true_xy: np.ndarray


def stop_figures(r: TrueTrack, t_event: float, rest_speed: float = 0.01) -> StopFigures:
    """Speed at ``t_event`` (s), time and distance to rest (speed < ``rest_speed`` m/s) and
    the drift after rest, from the mission's true track (issue 13's targets)."""
    true_xy = r.true_xy
    v = np.hypot(*np.diff(true_xy, axis=0).T) / np.diff(r.t)
    t = r.t[1:]
    k = min(int(np.searchsorted(t, t_event)), len(t) - 1)
    rest = np.nonzero((t > t_event) & (v < rest_speed))[0]
    if not len(rest):
        return StopFigures(float(v[k]), math.inf, math.inf, math.inf, rest_speed)
    j = rest[0] + 1
    after = true_xy[j:] - true_xy[j]
    before = true_xy[k + 1 : j + 1] - true_xy[k + 1]
    return StopFigures(
        speed_at_event=float(v[k]),
        time_to_rest=float(t[rest[0]] - t_event),
        distance_to_rest=float(np.max(np.hypot(before[:, 0], before[:, 1]))),
        drift_after_rest=float(np.max(np.hypot(after[:, 0], after[:, 1]))),
        rest_speed=rest_speed,
    )


@dataclass(frozen=True)
class DeathFigures:
    """After the planner's death (ground truth, SI units): the speed at death, the time (s
    after death) and distance (m from the death point) of the first rest (speed < 1 cm/s;
    inf: never), the largest displacement after it and in all, the onboard rule's counters,
    the stop sequences' compute and CPU times (s) and the last one computed."""

    t_dead: float
    speed_dead: float
    counters: dict[str, int]
    compute_s: tuple[float, ...]
    cpu_s: tuple[float, ...]
    last_plan: StopPlan | None
    rest_time: float
    rest_distance: float
    after_rest: float
    max_distance: float


def death_figures(
    dead_at: float,
    t: np.ndarray,
    xy: np.ndarray,
    speed: np.ndarray,
    counters: dict[str, int],
    plans: list[tuple[float, StopPlan | None]],
) -> DeathFigures:
    """`DeathFigures` of a track (times s, positions m, speeds m/s per step) for a death at
    ``dead_at`` s; ``plans``: (time s, plan) of the stop sequences computed before it."""
    k0 = int(np.searchsorted(t, dead_at + 1e-9))
    p0 = xy[max(k0 - 1, 0)]
    rest = np.nonzero(speed[k0:] < 0.01)[0]
    rest_time = rest_distance = after_rest = math.inf
    if len(rest):
        kr = k0 + int(rest[0])
        rest_time = float(t[kr] - dead_at)
        rest_distance = float(np.hypot(*(xy[kr] - p0)))
        after_rest = float(np.max(np.hypot(*(xy[kr:] - xy[kr]).T)))
    return DeathFigures(
        t_dead=dead_at,
        speed_dead=float(speed[max(k0 - 1, 0)]),
        counters=counters,
        compute_s=tuple(pl.compute_s for _, pl in plans if pl is not None),
        cpu_s=tuple(pl.cpu_s for _, pl in plans if pl is not None),
        last_plan=plans[-1][1] if plans else None,
        rest_time=rest_time,
        rest_distance=rest_distance,
        after_rest=after_rest,
        max_distance=float(np.max(np.hypot(*(xy[k0:] - p0).T))) if k0 < len(xy) else 0.0,
    )


def route_deviation(xy: np.ndarray, route: np.ndarray) -> np.ndarray:
    """Distance (m) of each point of xy (N, 2) to the polyline ``route`` (M, 2)."""
    a, b = route[:-1], route[1:]
    ab = b - a
    L2 = np.maximum(np.einsum('ij,ij->i', ab, ab), 1e-18)
    out = np.empty(len(xy))
    for k in range(0, len(xy), 256):
        p = xy[k : k + 256, None, :]
        f = np.clip(np.einsum('nmj,mj->nm', p - a[None], ab) / L2[None], 0.0, 1.0)
        d = p - (a[None] + f[..., None] * ab[None])
        out[k : k + 256] = np.sqrt(np.min(np.einsum('nmj,nmj->nm', d, d), axis=1))
    return out
