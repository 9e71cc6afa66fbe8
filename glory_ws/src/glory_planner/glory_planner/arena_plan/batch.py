"""Prioritised planning of the goals that wait at one time (pure, deterministic).

Every pending robot's planner runs `plan_batch` on the same published data (the peers'
reservations and pending goals) and adopts its own entry; the result depends on nothing
else, so every planner finds the same plans. In one priority order, each robot plans
(space_time.plan_robot) around the committed reservations and the plans of the robots before
it; the pending robots after it are obstacles where they wait only for ``yield_time`` (they
must get out of its way in their own plans: prioritised planning, which lets three robots
rotate their places; the head start keeps the first from driving straight at the second). An
order is taken only when every robot in it finds a plan. The orders tried: the priority
order (older request first, then the robot name), then the other permutations, at most
``max_orders``. When no order plans them all, the fallback is first come, first served with
every pending robot that is not planned yet an obstacle at rest where it waits: always
consistent, and the robots left over get their `Blocked` reason (they wait and try again).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
import itertools

from ..arena import Arena
from .bounds import SeparationBounds
from .reservation import Reservation, ReservationState
from .space_time import Blocked, Planned, PlanRequest, RouteBuilder, Yielding, plan_robot

MAX_ORDERS = 4
YIELD_TIME = 6.0  # s: from rest, about 0.8 m sideways at the reservation's speed and accel


@dataclass(frozen=True)
class BatchPlan:
    """Per pending robot its plan or why not; ``order``: the priority order that planned
    them all (empty: the fallback)."""

    outcomes: dict[str, Planned | Blocked]
    order: tuple[str, ...]


def planned_reservation(
    req: PlanRequest, plan: Planned, dt: float, plan_id: int = 0
) -> Reservation:
    """The reservation of a plan, sampled every ``dt`` s from its publication."""
    return Reservation.from_schedule(
        req.robot,
        plan.schedule,
        req.t_plan,
        dt,
        priority=req.priority,
        plan_id=plan_id,
        speed_max=req.speed,
    )


def plan_batch(
    pending: Sequence[PlanRequest],
    committed: Sequence[Reservation],
    bounds: SeparationBounds,
    arena: Arena,
    build: RouteBuilder,
    dt: float,
    max_orders: int = MAX_ORDERS,
    yield_time: float = YIELD_TIME,
) -> BatchPlan:
    """Plans for every ``pending`` request around the ``committed`` reservations (module
    docstring); ``dt``: the sample period of the reservations planned; ``yield_time``: how
    long a robot later in the order has to get out of the way (s)."""
    first = sorted(pending, key=lambda r: (r.priority, r.robot))
    for order in itertools.islice(itertools.permutations(first), max_orders):
        outcomes: dict[str, Planned | Blocked] = {}
        planned: list[Reservation] = []
        for n, req in enumerate(order):
            later = [
                Yielding(r.robot, r.start, r.t_plan + bounds.config.commit_delay + yield_time)
                for r in order[n + 1 :]
            ]
            res = plan_robot(req, [*committed, *planned], bounds, arena, build, later)
            outcomes[req.robot] = res
            if isinstance(res, Blocked):
                break
            planned.append(planned_reservation(req, res, dt))
        if len(planned) == len(order):
            return BatchPlan(outcomes, tuple(r.robot for r in order))
    return BatchPlan(_first_come(first, committed, bounds, arena, build, dt), ())


def _first_come(
    first: Sequence[PlanRequest],
    committed: Sequence[Reservation],
    bounds: SeparationBounds,
    arena: Arena,
    build: RouteBuilder,
    dt: float,
) -> dict[str, Planned | Blocked]:
    """First come, first served; a pending robot not planned is an obstacle where it waits."""
    outcomes: dict[str, Planned | Blocked] = {}
    planned: list[Reservation] = []
    for i, req in enumerate(first):
        waiting = [
            Reservation.hold(
                r.robot,
                r.start,
                r.t_plan,
                state=ReservationState.PENDING,
                priority=r.priority,
                goal=r.goal,
            )
            for r in first[i + 1 :]
        ] + [
            Reservation.hold(
                r.robot,
                r.start,
                r.t_plan,
                state=ReservationState.PENDING,
                priority=r.priority,
                goal=r.goal,
            )
            for r in first[:i]
            if isinstance(outcomes[r.robot], Blocked)
        ]
        res = plan_robot(req, [*committed, *planned, *waiting], bounds, arena, build)
        outcomes[req.robot] = res
        if isinstance(res, Planned):
            planned.append(planned_reservation(req, res, dt))
    return outcomes
