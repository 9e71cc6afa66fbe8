"""A route with its time law: the space-time path a robot reserves and follows (pure).

`time_law` gives the fastest profile along a `path.Route` from rest to rest within a speed
cap, the route's curvature limits (`Route.v_curve`) and an acceleration a: a forward pass at
a, a backward pass at a, times by the trapezoid rule (as `path.time_optimal`). A `Schedule`
starts that law at ``t_start`` (node clock) and holds the route's start before it and its end
after. The closed loop follows it through `Schedule.along_speed` (strategy.SpeedSchedule):
the reserved speed ``lead`` s ahead (the closed loop answers a speed change about that late:
the weights must first move the COM) plus ``follow_gain`` times the arc length the ball is
behind, within [-catch_up_speed, v_ref + catch_up_speed] — the bound the stop capsule assumes
(bounds.SeparationBounds.stop_length).
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

from ..path import Route


@dataclass(frozen=True)
class TimeLaw:
    """Arc length and speed along a route against the time since the motion began.

    t (K,) s from 0; s (K,) m from 0 to the route's length; v (K,) m/s, 0 at both ends."""

    t: np.ndarray
    s: np.ndarray
    v: np.ndarray

    @property
    def duration(self) -> float:
        """s from the start to rest at the end."""
        return float(self.t[-1])


def time_law(route: Route, speed: float, accel: float, curve_fraction: float = 1.0) -> TimeLaw:
    """The fastest rest-to-rest profile along ``route`` within ``speed`` (m/s),
    ``curve_fraction`` of the route's curvature limits (what the weights sustain on a curve:
    a share leaves the follower room to catch up) and ``accel`` (m/s^2, also the
    deceleration)."""
    s = route.s
    if len(s) < 2 or route.length < 1e-9:
        return TimeLaw(np.zeros(1), np.zeros(1), np.zeros(1))
    v = np.minimum(curve_fraction * route.v_curve, speed).astype(float)
    ds = np.diff(s)
    vl = v.tolist()
    vl[0] = 0.0
    for i in range(1, len(vl)):
        vl[i] = min(vl[i], math.sqrt(vl[i - 1] ** 2 + 2.0 * accel * ds[i - 1]))
    vl[-1] = 0.0
    for i in range(len(vl) - 2, -1, -1):
        vl[i] = min(vl[i], math.sqrt(vl[i + 1] ** 2 + 2.0 * accel * ds[i]))
    v = np.asarray(vl)
    vm = 0.5 * (v[1:] + v[:-1])
    # a segment starting from rest: ds = a t^2 / 2 (its trapezoid mean is 0 only for ds = 0)
    dt = np.where(vm > 1e-9, ds / np.maximum(vm, 1e-9), np.sqrt(2.0 * ds / accel))
    t = np.concatenate([[0.0], np.cumsum(dt)])
    return TimeLaw(t, s.astype(float).copy(), v)


@dataclass(frozen=True)
class Schedule:
    """A route, its time law and when the motion begins (s, node clock); the speed bounds
    of the follower (m/s, 1/s; bounds.ArenaPlanConfig)."""

    route: Route
    law: TimeLaw
    t_start: float
    follow_gain: float = 0.8
    catch_up_speed: float = 0.03
    lead: float = 0.3  # s: the speed is asked this early (the loop's response delay)

    @property
    def t_end(self) -> float:
        """s (node clock): at rest at the route's end from then on."""
        return self.t_start + self.law.duration

    def reference(self, now: float) -> tuple[float, float]:
        """(arc length m, speed m/s) reserved at ``now`` (s)."""
        tau = now - self.t_start
        law = self.law
        return float(np.interp(tau, law.t, law.s)), float(np.interp(tau, law.t, law.v))

    def along_speed(self, now: float, s: float) -> float:
        """The speed along the route to drive at ``now`` for the ball at arc length ``s``
        (strategy.SpeedSchedule; module docstring)."""
        s_ref, _ = self.reference(now)
        _, v_ref = self.reference(now + self.lead)
        want = v_ref + self.follow_gain * (s_ref - s)
        return min(max(want, -self.catch_up_speed), v_ref + self.catch_up_speed)

    def states(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Reserved centre (n, 2) m, speed (n,) m/s and unit direction of motion (n, 2) at
        ``times`` (n,) s."""
        tau = np.asarray(times, dtype=float) - self.t_start
        law = self.law
        s = np.interp(tau, law.t, law.s)
        v = np.interp(tau, law.t, law.v)
        xy, u = route_points(self.route, s)
        return xy, v, u


def route_points(route: Route, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points (..., 2) m and unit tangents (..., 2) of ``route`` at arc lengths ``s`` (...)."""
    s = np.asarray(s, dtype=float)
    x = np.interp(s, route.s, route.xy[:, 0])
    y = np.interp(s, route.s, route.xy[:, 1])
    idx = np.clip(np.searchsorted(route.s, s, side='right') - 1, 0, len(route.s) - 1)
    u = route.tangent[idx]
    return np.stack([x, y], axis=-1), u
