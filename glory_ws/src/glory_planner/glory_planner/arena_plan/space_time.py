"""One robot's plan in space and time around the reservations it knows (pure).

Path-velocity decomposition (Kant and Zucker 1986) over a small set of paths: the straight
route to the goal, and detours either side of the line by each of ``detour_offsets`` (through
one point half way, or along a lane from a quarter to three quarters of the way; inside the
arena, without a stop), each followed on the fastest time law (schedule.time_law) at the
reservation speeds ``speed_scales``, started after a delay (0 to ``max_start_delay`` in
steps of ``start_delay_step``). Every (path, speed, delay) is checked against every other
reservation on the ``plan_period`` grid, all delays of one path at once (one conflict table
per other robot, `_feasible_delays`); the earliest arrival wins, and the winner is checked
again on the finer ``verify_period`` grid (separation.pair_margin).
Before any search the goal itself is judged against where every other robot rests for ever:
closer than the separation to another robot's goal (a FOLLOWING reservation's end) it is
`Blocked` as GOAL_RESERVED (rejected: that place is taken); to a robot at rest (idle,
waiting, braking or failed) as GOAL_OCCUPIED (delayed: it may leave); with the reason and who.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
import enum
import math

import numpy as np

from ..arena import Arena
from ..path import PathError, Route
from .bounds import SeparationBounds
from .reservation import Reservation, ReservationState
from .schedule import Schedule, TimeLaw, route_points, time_law
from .separation import capsule_ends, capsules, pair_margin, segment_distance

#: builds the route the robot's planner will follow through points (N, 2) m (PathError)
RouteBuilder = Callable[[np.ndarray], Route]


class BlockReason(enum.Enum):
    """Why a goal has no contact-free plan now."""

    GOAL_RESERVED = 'goal reserved'  # another robot's goal or a failed ball: rejected
    GOAL_OCCUPIED = 'goal occupied'  # an idle robot rests there: delayed until it leaves
    NO_ROUTE = 'no route'  # no path, speed and start delay tried avoids the others: delayed


@dataclass(frozen=True)
class PlanRequest:
    """A robot to plan: from rest at ``start`` to ``goal`` (m), rolling at most ``speed``
    (m/s), the plan published at ``t_plan`` (s) and moving ``commit_delay`` later at the
    earliest."""

    robot: str
    start: tuple[float, float]
    goal: tuple[float, float]
    speed: float
    t_plan: float
    priority: float


@dataclass(frozen=True)
class Planned:
    """A contact-free plan: the schedule, which path ('straight' or 'detour f, o m'), the
    start delay (s), the speed (m/s) and the arrival (s, node clock)."""

    schedule: Schedule
    path: str
    start_delay: float
    speed: float
    arrival: float


@dataclass(frozen=True)
class Blocked:
    """No plan now: why, in one line, and the robot in the way ('' none)."""

    reason: BlockReason
    text: str
    blocker: str = ''


@dataclass(frozen=True)
class _Candidate:
    name: str
    route: Route
    law: TimeLaw
    speed: float


def _paths(
    req: PlanRequest, build: RouteBuilder, arena: Arena, bounds: SeparationBounds
) -> list[tuple[str, Route]]:
    """The straight route and the detours that the planner can follow (no stops inside: a
    stop would break the time law; module docstring)."""
    a, b = np.asarray(req.start, float), np.asarray(req.goal, float)
    d = b - a
    length = math.hypot(*d)
    pts = [('straight', np.array([a, b]))]
    if length > 1e-6:
        n = np.array([-d[1], d[0]]) / length
        for o in bounds.config.detour_offsets:
            for side in (1.0, -1.0):
                off = side * o * n
                pts.append((f'detour {side * o:+g} m', np.array([a, a + 0.5 * d + off, b])))
                lane = np.array([a, a + 0.25 * d + off, a + 0.75 * d + off, b])
                pts.append((f'lane {side * o:+g} m', lane))
    out: list[tuple[str, Route]] = []
    for name, p in pts:
        if not all(arena.contains(q) for q in p[1:-1]):
            continue
        try:
            route = build(p)
        except PathError:
            continue
        if len(route.stops) <= 1:
            out.append((name, route))
    return out


def _goal_verdict(
    req: PlanRequest, others: Sequence[Reservation], bounds: SeparationBounds
) -> Blocked | None:
    """The goal against the others' rest points for ever (module docstring)."""
    g = np.asarray(req.goal, float)
    cfg = bounds.config
    # both at rest for ever: the capsules' rest length L(0) each way and the grid's allowance
    need = (
        bounds.separation
        + cfg.catch_up_speed * cfg.plan_period
        + 2.0 * float(bounds.stop_length(0.0))
    )
    for o in others:
        end = o.end
        dist = math.hypot(*(g - end))
        if dist >= need:
            continue
        where = f'({end[0]:.2f}, {end[1]:.2f})'
        tail = (
            f'goal ({g[0]:.2f}, {g[1]:.2f}) is {dist:.2f} m from {o.robot}'
            if dist > 0.005
            else f'goal ({g[0]:.2f}, {g[1]:.2f}) is on {o.robot}'
        )
        gap = f'two balls need {need:.2f} m between reserved centres'
        if o.state is not ReservationState.FOLLOWING:
            return Blocked(
                BlockReason.GOAL_OCCUPIED,
                f'{tail}, at rest at {where} ({gap}): waiting for {o.robot} to leave',
                o.robot,
            )
        return Blocked(
            BlockReason.GOAL_RESERVED,
            f"{tail}'s goal {where} ({gap}); choose a goal at least {need:.2f} m from it",
            o.robot,
        )
    return None


class _Others:
    """The other reservations' capsules on the planning grid (computed once per plan)."""

    def __init__(
        self,
        others: Sequence[Reservation],
        t0: float,
        n: int,
        period: float,
        bounds: SeparationBounds,
    ) -> None:
        self.robots = [o.robot for o in others]
        self.times = t0 + period * np.arange(n)
        self.period = period
        self.caps = [capsules(o, self.times, bounds) for o in others]


@dataclass(frozen=True)
class Yielding:
    """A robot of lower priority in the same batch, still at rest at ``point`` (m): kept
    clear until ``until`` (s), the time it has to get out of the way in its own plan."""

    robot: str
    point: tuple[float, float]
    until: float


def _feasible_delays(
    cand: _Candidate,
    shifts: np.ndarray,
    others: _Others,
    bounds: SeparationBounds,
    yielding: Sequence[Yielding] = (),
) -> tuple[np.ndarray, tuple[str, float]]:
    """Which start delays (``shifts``, whole grid periods) keep invariant (I) against every
    other (bool per delay), and the first conflict without delay (robot, time s).

    The candidate's states on the grid after its start, i = 0..N, against the others' at
    grid time k make one conflict table C[i, k]; a delay of m periods puts the candidate in
    state clip(k - m, 0, N) at time k (waiting at the start before, at rest at the end
    after), so each delay is one diagonal of C."""
    P = others.period
    N = int(math.ceil(cand.law.duration / P))
    tau = P * np.arange(N + 1)
    s = np.interp(tau, cand.law.t, cand.law.s)
    v = np.interp(tau, cand.law.t, cand.law.v)
    xy, u = route_points(cand.route, s)
    q = capsule_ends(xy, v, u, bounds)
    K = len(others.times)
    cu = bounds.config.catch_up_speed
    k = np.arange(K)
    ok = np.ones(len(shifts), bool)
    worst = ('', math.nan)
    mid = 0.5 * (xy + q)
    half = 0.5 * np.hypot(*(q - xy).T)
    for name, (po, qo, vo) in zip(others.robots, others.caps, strict=True):
        need = bounds.separation + 0.5 * (v[:, None] + vo[None] + 2.0 * cu) * P  # (N+1, K)
        # segment distance >= midpoint distance - the half lengths: exact only where close
        mo = 0.5 * (po + qo)
        ho = 0.5 * np.hypot(*(qo - po).T)
        dm = np.hypot(mid[:, None, 0] - mo[None, :, 0], mid[:, None, 1] - mo[None, :, 1])
        close = np.nonzero(dm - half[:, None] - ho[None, :] < need)
        conflict = np.zeros(need.shape, bool)
        if len(close[0]):
            ia, ko = close
            gap = segment_distance(xy[ia], q[ia], po[ko], qo[ko])
            conflict[ia, ko] = gap < need[ia, ko]
        i = np.clip(k[None, :] - shifts[:, None], 0, N)  # (J, K)
        bad = conflict[i, k[None, :]].any(axis=1)
        if bad[0] and not worst[0]:
            kk = int(np.argmax(conflict[np.clip(k, 0, N), k]))
            worst = (name, float(others.times[kk]))
        ok &= ~bad
    for y in yielding:
        p = np.asarray(y.point, float)
        gap = segment_distance(xy, q, p, p)
        near = gap < bounds.separation + (0.5 * v + cu) * P  # (N+1,)
        conflict = near[:, None] & (others.times <= y.until)[None, :]
        i = np.clip(k[None, :] - shifts[:, None], 0, N)
        ok &= ~conflict[i, k[None, :]].any(axis=1)
    return ok, worst


def plan_robot(
    req: PlanRequest,
    others: Sequence[Reservation],
    bounds: SeparationBounds,
    arena: Arena,
    build: RouteBuilder,
    yielding: Sequence[Yielding] = (),
) -> Planned | Blocked:
    """The earliest-arriving contact-free plan for ``req`` around ``others`` (module
    docstring), leaving the ``yielding`` robots their time to get out of the way; or why
    there is none."""
    verdict = _goal_verdict(req, others, bounds)
    if verdict is not None:
        return verdict
    cfg = bounds.config
    paths = _paths(req, build, arena, bounds)
    if not paths:
        return Blocked(BlockReason.NO_ROUTE, 'no route the planner can follow to the goal')
    cands = [
        _Candidate(
            name,
            route,
            time_law(route, req.speed * k, cfg.schedule_accel, cfg.schedule_fraction),
            req.speed * k,
        )
        for k in cfg.speed_scales
        for name, route in paths
    ]
    t0 = req.t_plan + cfg.commit_delay
    P = cfg.plan_period
    step = max(1, round(cfg.start_delay_step / P))
    shifts = step * np.arange(int(cfg.max_start_delay / (step * P)) + 1)
    delays = P * shifts
    t_last = max([o.t_end for o in others] + [t0])
    longest = max(c.law.duration for c in cands) + float(delays[-1])
    n = int(math.ceil((max(t_last, t0 + longest) - t0) / P)) + 2
    grid = _Others(others, t0, n, P, bounds)
    found: list[tuple[float, _Candidate, float]] = []
    first_conflict = ('', math.nan)
    for i, cand in enumerate(cands):
        if not others and not yielding:
            found.append((t0 + cand.law.duration, cand, 0.0))
            break
        ok, worst = _feasible_delays(cand, shifts, grid, bounds, yielding)
        if i == 0:
            first_conflict = worst
        for j in np.nonzero(ok)[0][:3]:  # the earliest few: the finer check may refuse one
            found.append((t0 + float(delays[j]) + cand.law.duration, cand, float(delays[j])))
        if i == 0 and ok[0]:
            break  # straight, at once, at full speed: nothing arrives sooner
    for arrival, cand, delay in sorted(found, key=lambda f: f[0]):
        sched = Schedule(
            cand.route, cand.law, t0 + delay, cfg.follow_gain, cfg.catch_up_speed, cfg.follow_lead
        )
        if _verified(req, sched, others, bounds):
            return Planned(sched, cand.name, delay, cand.speed, arrival)
    who, when = first_conflict
    text = (
        f'no contact-free route: {len(paths)} paths x {len(cfg.speed_scales)} speeds, start '
        f'delays up to {cfg.max_start_delay:g} s'
    )
    if who:
        text += f'; the straight line meets {who} at t = {when:.1f} s'
    return Blocked(BlockReason.NO_ROUTE, text, who)


def _verified(
    req: PlanRequest, sched: Schedule, others: Sequence[Reservation], bounds: SeparationBounds
) -> bool:
    """The plan against every other on the finer grid (invariant (I))."""
    cfg = bounds.config
    mine = Reservation.from_schedule(
        req.robot,
        sched,
        req.t_plan,
        cfg.verify_period,
        priority=req.priority,
        plan_id=0,
        speed_max=req.speed,
    )
    return all(pair_margin(mine, o, bounds, req.t_plan, cfg.verify_period).holds for o in others)
