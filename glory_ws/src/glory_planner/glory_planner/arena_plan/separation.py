"""Invariant (I) between reservations: the distance of their stop capsules over time (pure).

A stop capsule at one time is the segment from the reserved centre along the direction of
motion, of length L(v) (bounds.SeparationBounds.stop_length). `segment_distance` is the
distance of two segments (closest points, clamped: Ericson, Real-Time Collision Detection,
5.1.9), vectorised; `capsules` gives a reservation's segments at given times; `pair_margin`
checks two reservations on a time grid, every sample with the motion between samples added
((v_a + v_b) dt / 2: each centre moves at most that far from its nearest sample), and
returns how far above the required separation the worst time is (negative: a conflict).
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

from .bounds import SeparationBounds
from .reservation import Reservation

_EPS = 1e-12


def segment_distance(p1: np.ndarray, q1: np.ndarray, p2: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """Distance (m) between segments [p1, q1] and [p2, q2]; arrays (..., 2) that broadcast."""
    d1 = q1 - p1
    d2 = q2 - p2
    r = p1 - p2
    a = np.sum(d1 * d1, axis=-1)
    e = np.sum(d2 * d2, axis=-1)
    f = np.sum(d2 * r, axis=-1)
    c = np.sum(d1 * r, axis=-1)
    b = np.sum(d1 * d2, axis=-1)
    denom = a * e - b * b
    a_ok = a > _EPS
    e_ok = e > _EPS
    s = np.where(
        a_ok & e_ok & (denom > _EPS),
        np.clip((b * f - c * e) / np.where(denom > _EPS, denom, 1.0), 0.0, 1.0),
        0.0,
    )
    s = np.where(a_ok & ~e_ok, np.clip(-c / np.where(a_ok, a, 1.0), 0.0, 1.0), s)
    t = np.where(e_ok, (b * s + f) / np.where(e_ok, e, 1.0), 0.0)
    # t outside [0, 1]: clamp it and recompute s for the clamped t
    lo = t < 0.0
    hi = t > 1.0
    t = np.clip(t, 0.0, 1.0)
    s_lo = np.clip(-c / np.where(a_ok, a, 1.0), 0.0, 1.0)
    s_hi = np.clip((b - c) / np.where(a_ok, a, 1.0), 0.0, 1.0)
    s = np.where(lo & a_ok, s_lo, np.where(hi & a_ok, s_hi, s))
    s = np.where(a_ok, s, 0.0)
    c1 = p1 + d1 * s[..., None]
    c2 = p2 + d2 * t[..., None]
    return np.hypot(c1[..., 0] - c2[..., 0], c1[..., 1] - c2[..., 1])


def capsule_ends(
    xy: np.ndarray, v: np.ndarray, u: np.ndarray, bounds: SeparationBounds
) -> np.ndarray:
    """The far end (..., 2) m of the stop capsules of centres ``xy`` at speeds ``v`` (m/s)
    moving along ``u`` (a point at rest: L(0) along no direction is the point itself)."""
    return xy + bounds.stop_length(v)[..., None] * u


def capsules(
    res: Reservation, times: np.ndarray, bounds: SeparationBounds
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A reservation's stop capsules at ``times`` (n,) s: start (n, 2), end (n, 2) m and
    the reserved speed (n,) m/s."""
    xy, v, u = res.states(times)
    return xy, capsule_ends(xy, v, u, bounds), v


@dataclass(frozen=True)
class PairMargin:
    """The worst time of two reservations: the capsule distance less the required
    separation and the sampling allowance (m; >= 0: invariant (I) holds) and when (s)."""

    margin: float
    time: float
    robots: tuple[str, str]

    @property
    def holds(self) -> bool:
        return self.margin >= 0.0


def pair_margin(
    a: Reservation,
    b: Reservation,
    bounds: SeparationBounds,
    t_from: float,
    period: float,
) -> PairMargin:
    """Invariant (I) for ``a`` and ``b`` from ``t_from`` (s) until both rest at their ends,
    on a grid of ``period`` (s) (module docstring)."""
    t_last = max(a.t_end, b.t_end, t_from) + period
    n = int(math.ceil((t_last - t_from) / period)) + 1
    times = t_from + period * np.arange(n)
    pa, qa, va = capsules(a, times, bounds)
    pb, qb, vb = capsules(b, times, bounds)
    gap = segment_distance(pa, qa, pb, qb)
    need = bounds.separation + 0.5 * (va + vb + 2.0 * bounds.config.catch_up_speed) * period
    m = gap - need
    k = int(np.argmin(m))
    return PairMargin(float(m[k]), float(times[k]), (a.robot, b.robot))
