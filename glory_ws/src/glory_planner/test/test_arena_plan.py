"""Several robots, the pure scheme (arena_plan): the geometry, invariant (I) of the plans,
the verdicts on goals with their reasons, the protocol between planners, bad input."""

from dataclasses import replace
import math
import re

from glory_common.params import ParamError
from glory_msgs.msg import Reservation as ReservationMsg
from glory_planner.arena_plan.batch import plan_batch, planned_reservation
from glory_planner.arena_plan.bounds import ArenaPlanConfig, SeparationBounds
from glory_planner.arena_plan.member import ArenaMember, MemberMode
from glory_planner.arena_plan.peers import PeerBook, PeerHealth
from glory_planner.arena_plan.reservation import Reservation, ReservationState
from glory_planner.arena_plan.schedule import time_law
from glory_planner.arena_plan.separation import pair_margin, segment_distance
from glory_planner.arena_plan.space_time import (
    Blocked,
    BlockReason,
    Planned,
    PlanRequest,
    plan_robot,
)
from glory_planner.arena_plan.verdicts import ArenaVerdict, UnknownRobotError, resolve_robot
from glory_planner.outcomes import GoalError
from glory_planner.planner import Planner, PlannerConfig
from glory_sim.model import load_params
import numpy as np
import pytest

ROSTER = ('robot1', 'robot2', 'robot3')


@pytest.fixture(scope='module')
def planner() -> Planner:
    return Planner(PlannerConfig())


@pytest.fixture(scope='module')
def bounds() -> SeparationBounds:
    return SeparationBounds(load_params().shell_radius, ArenaPlanConfig())


def _member(planner_cfg: PlannerConfig, name: str, cfg: ArenaPlanConfig) -> ArenaMember:
    return ArenaMember(name, ROSTER[:2], Planner(planner_cfg), cfg)


def _build(planner: Planner):
    member = ArenaMember('robot1', ROSTER, planner, ArenaPlanConfig())
    return member.build_route


# ---------------------------------------------------------------------- geometry
def test_segment_distance_matches_a_dense_sampling():
    rng = np.random.default_rng(3)
    p1, q1, p2, q2 = (rng.uniform(-1, 1, (100, 2)) for _ in range(4))
    q1[:20] = p1[:20]  # a point against a segment
    q2[10:30] = p2[10:30]  # and two points
    d = segment_distance(p1, q1, p2, q2)
    s = np.linspace(0.0, 1.0, 201)
    a = p1[:, None] + s[None, :, None] * (q1 - p1)[:, None]
    b = p2[:, None] + s[None, :, None] * (q2 - p2)[:, None]
    brute = np.min(np.hypot(*(a[:, :, None] - b[:, None, :]).transpose(3, 0, 1, 2)), axis=(1, 2))
    assert np.all(d <= brute + 1e-9)
    assert np.all(brute - d < 0.02)  # the sampling's own resolution


def test_the_bounds_follow_the_robot_file(bounds):
    R = load_params().shell_radius
    assert R == pytest.approx(0.29)
    c = bounds.config
    assert bounds.keep == pytest.approx(2 * R + 0.02)
    assert bounds.separation == pytest.approx(
        2 * R + 0.02 + 2 * (c.tracking_margin + c.stop_margin)
    )
    w = 0.18 + c.catch_up_speed
    assert float(bounds.stop_length(0.18)) == pytest.approx(
        w * c.stop_reaction + w * w / (2 * c.stop_decel)
    )
    # issue 24's target for a planner or link loss from the cruise (0.35 m at ~0.21 m/s) is
    # inside the capsule of the fastest reservation
    assert float(bounds.stop_length(c.schedule_speed_max)) >= 0.35


def test_time_law_runs_from_rest_to_rest_within_its_limits(planner):
    route = _build(planner)(np.array([[0.0, 0.0], [1.5, 0.0]]))
    law = time_law(route, 0.15, 0.05)
    assert law.v[0] == 0.0 and law.v[-1] == 0.0
    assert np.all(np.diff(law.s) >= 0) and law.s[-1] == pytest.approx(1.5)
    assert law.v.max() == pytest.approx(0.15, abs=1e-3)
    # accelerate and brake at 0.05 m/s^2 to 0.15 m/s: 3 s each, 0.225 m each, cruise between
    assert law.duration == pytest.approx(2 * 3.0 + (1.5 - 0.45) / 0.15, rel=0.02)


def test_reservation_holds_before_and_after_its_samples():
    r = Reservation(
        'robot1', ReservationState.FOLLOWING, 0.0, 0.0, 1, 10.0, 0.5,
        np.array([0.0, 0.1, 0.2]), np.zeros(3), np.array([0.0, 0.2, 0.0]),
    )  # fmt: off
    xy, v, u = r.states(np.array([0.0, 10.25, 10.5, 99.0]))
    assert xy[:, 0] == pytest.approx([0.0, 0.05, 0.1, 0.2])
    assert v == pytest.approx([0.0, 0.1, 0.2, 0.0])
    assert u[2] == pytest.approx([1.0, 0.0])
    assert r.t_end == 11.0 and tuple(r.end) == (0.2, 0.0)


@pytest.mark.parametrize(
    'samples, what',
    [
        (([0.0, math.nan], [0.0, 0.0], [0.0, 0.0]), 'finite'),
        (([0.0, 1.0], [0.0], [0.0, 0.0]), 'one length'),
        (([], [], []), 'one length'),
    ],
)
def test_a_reservation_with_bad_samples_is_refused_in_one_line(samples, what):
    x, y, v = (np.asarray(a, float) for a in samples)
    with pytest.raises(ValueError, match=what):
        Reservation('robot2', ReservationState.FOLLOWING, 0.0, 0.0, 1, 0.0, 0.1, x, y, v)


def test_state_constants_equal_the_message():
    assert {s.name: s.value for s in ReservationState} == {
        n: getattr(ReservationMsg, n) for n in ('HOLDING', 'PENDING', 'FOLLOWING', 'BRAKING')
    }


# ---------------------------------------------------------------------- the plans
SCENES = {  # balls of 0.58 m: the starts 1.8-2.2 m apart
    'swap, the third to the far side of it': (
        [(-0.3, 0.6), (1.9, 0.6), (0.8, 2.4)],
        [(1.9, 0.6), (-0.3, 0.6), (0.8, -0.5)],
    ),
    'rotation': ([(-0.2, 0.2), (1.8, 0.2), (0.8, 2.0)], [(1.8, 0.2), (0.8, 2.0), (-0.2, 0.2)]),
    'swap, the third through the middle of it': (
        [(-0.3, 1.2), (1.9, 1.2), (0.8, -0.3)],
        [(1.9, 1.2), (-0.3, 1.2), (0.8, 2.7)],
    ),
}


@pytest.mark.parametrize('scene', sorted(SCENES))
def test_batch_plans_keep_the_invariant_and_the_bound(scene, planner, bounds):
    starts, goals = SCENES[scene]
    reqs = [
        PlanRequest(f'robot{i + 1}', s, g, 0.16, 0.0, 0.1 * i)
        for i, (s, g) in enumerate(zip(starts, goals, strict=True))
    ]
    bp = plan_batch(reqs, [], bounds, planner.arena, _build(planner), 0.05)
    assert all(isinstance(o, Planned) for o in bp.outcomes.values()), bp.outcomes
    res = [planned_reservation(r, bp.outcomes[r.robot], 0.05) for r in reqs]
    t = np.arange(0.0, max(r.t_end for r in res) + 1.0, 0.02)
    centres = [r.states(t)[0] for r in res]
    for i in range(3):
        for j in range(i + 1, 3):
            assert pair_margin(res[i], res[j], bounds, 0.0, 0.05).holds
            d = np.hypot(*(centres[i] - centres[j]).T)
            # reserved centres: never closer than the guaranteed distance plus both robots'
            # tracking and stop margins
            assert d.min() >= bounds.separation - 1e-6, (scene, i, j, d.min())
    ends = {r.robot: tuple(r.end) for r in res}
    assert ends == {f'robot{i + 1}': pytest.approx(g, abs=1e-6) for i, g in enumerate(goals)}


def test_a_plan_waits_for_a_robot_crossing_its_line(planner, bounds):
    build = _build(planner)
    first = plan_robot(
        PlanRequest('robot1', (0.8, -0.3), (0.8, 2.5), 0.18, 0.0, 0.0), [], bounds,
        planner.arena, build,
    )  # fmt: off
    assert isinstance(first, Planned) and first.start_delay == 0.0
    crossing = planned_reservation(
        PlanRequest('robot1', (0.8, -0.3), (0.8, 2.5), 0.18, 0.0, 0.0), first, 0.1
    )
    second = plan_robot(
        PlanRequest('robot2', (-0.4, 1.1), (2.0, 1.1), 0.18, 0.0, 1.0), [crossing], bounds,
        planner.arena, build,
    )  # fmt: off
    assert isinstance(second, Planned)
    assert second.start_delay > 0.0 or second.path != 'straight'
    mine = planned_reservation(
        PlanRequest('robot2', (-0.4, 1.1), (2.0, 1.1), 0.18, 0.0, 1.0), second, 0.05
    )
    assert pair_margin(mine, crossing, bounds, 0.0, 0.05).holds


# ---------------------------------------------------------------------- goal verdicts
def test_a_goal_on_another_robots_goal_is_rejected_with_who(planner, bounds):
    build = _build(planner)
    req1 = PlanRequest('robot1', (0.0, 0.0), (1.2, 1.2), 0.18, 0.0, 0.0)
    r1 = planned_reservation(req1, plan_robot(req1, [], bounds, planner.arena, build), 0.1)
    out = plan_robot(
        PlanRequest('robot2', (1.5, 2.5), (1.3, 1.1), 0.18, 0.0, 1.0), [r1], bounds,
        planner.arena, build,
    )  # fmt: off
    assert isinstance(out, Blocked) and out.reason is BlockReason.GOAL_RESERVED
    assert out.blocker == 'robot1' and "robot1's goal (1.20, 1.20)" in out.text
    assert 'choose a goal at least' in out.text


def test_a_goal_on_a_robot_at_rest_waits_for_it(planner, bounds):
    idle = Reservation.hold('robot2', (1.0, 1.0), 0.0)
    out = plan_robot(
        PlanRequest('robot1', (0.0, 0.0), (1.0, 1.0), 0.18, 0.0, 0.0), [idle], bounds,
        planner.arena, _build(planner),
    )  # fmt: off
    assert isinstance(out, Blocked) and out.reason is BlockReason.GOAL_OCCUPIED
    assert out.text.startswith('goal (1.00, 1.00) is on robot2, at rest at (1.00, 1.00)')
    assert 'waiting for robot2 to leave' in out.text


def test_a_goal_for_a_robot_that_does_not_exist():
    with pytest.raises(
        UnknownRobotError,
        match=r"no robot 'robot7' in this arena \(robots: robot1, robot2, robot3\)",
    ):
        resolve_robot('robot7', ROSTER)
    assert resolve_robot('robot2', ROSTER) == 'robot2'


class _Pair:
    """Two members on one clock, their planners fed a fix where each ball rests (no model:
    nothing moves), messages delivered at once."""

    def __init__(self, starts, cfg: ArenaPlanConfig) -> None:
        pc = PlannerConfig()
        self.m = {n: _member(pc, n, cfg) for n in ROSTER[:2]}
        self.starts = dict(zip(ROSTER[:2], starts, strict=True))
        self.t = 0.0

    def run(self, seconds: float, lose=None) -> None:
        """``lose``: messages for which it is true are lost."""
        end = self.t + seconds
        while self.t < end - 1e-9:
            for n, m in self.m.items():
                x, y = self.starts[n]
                m.planner.on_pose(self.t, x, y, None, 0.0, self.t)
                for o in self.m:
                    if o != n:
                        m.on_peer_pose(o, self.t, *self.starts[o])
            for n, m in self.m.items():
                msg = m.tick(self.t)
                if msg is not None and not (lose and lose(msg)):
                    for o, mo in self.m.items():
                        if o != n:
                            mo.on_reservation(msg, self.t)
            for m in self.m.values():
                m.planner.step(self.t)
            self.t += 0.05


def test_a_goal_on_an_idle_robot_is_delayed_then_rejected_after_the_timeout():
    pair = _Pair([(0.0, 0.0), (1.0, 1.0)], ArenaPlanConfig(delay_timeout=3.0))
    pair.run(0.5)
    ev = pair.m['robot1'].request_goal(1.0, 1.05, 'map', pair.t)
    assert ev.verdict is ArenaVerdict.PENDING
    pair.run(5.0)
    events = pair.m['robot1'].events
    delayed = [e for e in events if e.verdict is ArenaVerdict.DELAYED]
    assert delayed and 'is 0.05 m from robot2, at rest at (1.00, 1.00)' in delayed[0].text
    last = events[-1]
    assert last.verdict is ArenaVerdict.REJECTED
    assert last.error is GoalError.NO_CONTACT_FREE_ROUTE
    assert 'within 3 s' in last.text and 'robot2' in last.text
    assert pair.m['robot1'].mode is MemberMode.IDLE


@pytest.mark.parametrize(
    'x, y, frame, error',
    [
        (math.nan, 1.0, 'map', GoalError.NOT_FINITE),
        (9.0, 1.0, 'map', GoalError.OUTSIDE_ARENA),
        (1.0, 1.0, 'odom', GoalError.UNKNOWN_FRAME),
    ],
)
def test_a_bad_goal_is_refused_as_for_one_robot(x, y, frame, error):
    pair = _Pair([(0.0, 0.0), (1.5, 1.5)], ArenaPlanConfig())
    pair.run(0.3)
    ev = pair.m['robot1'].request_goal(x, y, frame, pair.t)
    assert ev.verdict is ArenaVerdict.REJECTED and ev.error is error
    assert pair.m['robot1'].mode is MemberMode.IDLE  # nothing changed
    pair.run(0.5)
    # an idle robot holds where it rests (a ball with its COM off the centre would roll)
    assert tuple(pair.m['robot1'].planner.goals.goal) == pytest.approx((0.0, 0.0), abs=1e-9)


def test_plans_made_without_each_others_message_are_replanned_before_the_start():
    """Both plan in the same window without hearing the other (lost messages): their
    reservations violate (I); the first to hear the other's re-plans before its start
    (nobody has moved), and the plans then agree."""
    pair = _Pair([(0.0, 0.5), (1.6, 0.5)], ArenaPlanConfig(peer_timeout=1.0))
    pair.run(0.3)
    pair.m['robot1'].request_goal(1.6, 2.0, 'map', pair.t)
    pair.m['robot2'].request_goal(0.0, 2.0, 'map', pair.t)
    # both plan alone (their goal and plan messages lost): straight lines crossing at once
    waiting = (ReservationState.PENDING, ReservationState.FOLLOWING)
    pair.run(0.35, lose=lambda msg: msg.state in waiting)
    a, b = (pair.m[n] for n in ROSTER[:2])
    assert a.mode is MemberMode.FOLLOWING and b.mode is MemberMode.FOLLOWING
    assert not pair_margin(a.res, b.res, a.bounds, pair.t, 0.05).holds
    starts = {m.name: m.schedule.t_start for m in (a, b)}
    pair.run(1.5)
    replans = [e for m in (a, b) for e in m.events if e.verdict is ArenaVerdict.REPLANNED]
    assert replans and all(e.t < starts[e.robot] for e in replans), replans
    assert a.mode is MemberMode.FOLLOWING and b.mode is MemberMode.FOLLOWING
    assert pair_margin(a.res, b.res, a.bounds, pair.t, 0.05).holds
    assert a.counters['late_conflicts'] == b.counters['late_conflicts'] == 0


# ---------------------------------------------------------------------- peers
def test_a_silent_peer_is_an_obstacle_braking_then_at_rest(bounds):
    book = PeerBook('robot1', ROSTER, bounds)
    res = Reservation(
        'robot2', ReservationState.FOLLOWING, 1.0, 0.0, 1, 0.0, 0.1,
        0.15 * 0.1 * np.arange(100), np.zeros(100), np.full(100, 0.15),
    )  # fmt: off
    assert book.on_reservation(res, 1.0)
    book.on_pose('robot2', 1.0, 0.15, 0.0)
    assert book.update(1.2) == [] and book.peers['robot2'].health is PeerHealth.OK
    new = book.update(1.5)  # silent for 0.5 s > peer_timeout
    view = book.peers['robot2']
    assert new == ['robot2'] and view.failure.startswith('silent for more than')
    ((robot, p, q),) = book.stop_sets()
    assert robot == 'robot2' and p[0, 0] == pytest.approx(0.15)
    assert q[-1, 0] - p[-1, 0] == pytest.approx(float(bounds.stop_length(0.15)), rel=1e-6)
    assert book.moving_obstacles() == ['robot2']
    for k in range(30):  # at rest 0.4 m on (within its stop capsule)
        book.on_pose('robot2', 1.5 + 0.05 * k, 0.4, 0.0)
        book.update(1.5 + 0.05 * k)
    assert view.rest_point == pytest.approx([0.4, 0.0])
    assert book.moving_obstacles() == []
    (hold,) = book.committed(3.0)
    assert hold.state is ReservationState.BRAKING and tuple(hold.end) == (0.4, 0.0)


def test_a_peer_off_its_reservation_fails(bounds):
    book = PeerBook('robot1', ROSTER, bounds)
    book.on_reservation(Reservation.hold('robot3', (1.0, 1.0), 0.0), 0.0)
    book.on_pose('robot3', 0.0, 1.0, 1.0 + bounds.config.tracking_margin + 0.02)
    assert book.update(0.05) == ['robot3']
    assert 'off its reservation' in book.peers['robot3'].failure


def test_messages_from_unknown_robots_and_old_messages_are_ignored(bounds):
    book = PeerBook('robot1', ROSTER, bounds)
    assert not book.on_reservation(Reservation.hold('robot9', (0.0, 0.0), 0.0), 0.0)
    assert book.on_reservation(Reservation.hold('robot2', (0.0, 0.0), 2.0), 2.0)
    assert not book.on_reservation(Reservation.hold('robot2', (1.0, 0.0), 1.0), 2.1)
    assert not book.on_pose('robot2', 0.0, math.nan, 0.0)
    assert book.ignored == 3
    assert tuple(book.peers['robot2'].res.end) == (0.0, 0.0)


def test_a_peer_off_its_reservation_stays_failed_until_it_publishes_a_new_one(bounds):
    book = PeerBook('robot1', ROSTER, bounds)
    hold = Reservation.hold('robot3', (1.0, 1.0), 0.0, plan_id=4)
    book.on_reservation(hold, 0.0)
    book.on_pose('robot3', 0.0, 1.2, 1.0)  # 0.2 m off
    assert book.update(0.05) == ['robot3']
    book.on_reservation(replace(hold, stamp=0.1), 0.1)  # the same reservation again
    assert book.update(0.1) == [] and book.peers['robot3'].health is PeerHealth.FAILED
    book.on_reservation(Reservation.hold('robot3', (1.2, 1.0), 0.2, plan_id=5), 0.2)
    assert book.peers['robot3'].health is PeerHealth.OK
    assert book.update(0.25) == [] and book.peers['robot3'].health is PeerHealth.OK


@pytest.mark.parametrize(
    'name, value, what',
    [
        ('stop_decel', 0.0, "parameter 'stop_decel': 0.0 is out of range"),
        ('tracking_margin', -0.01, "parameter 'tracking_margin'"),
        ('self_deviation', 0.08, 'must be below tracking_margin 0.07'),
        ('schedule_speed_max', 0.5, "parameter 'schedule_speed_max'"),
        ('detour_offsets', (0.5, 0.0), "parameter 'detour_offsets'"),
    ],
)
def test_bad_arena_settings_are_refused_in_one_line(name, value, what):
    with pytest.raises(ParamError, match=re.escape(what)) as info:
        ArenaPlanConfig(**{name: value})
    assert '\n' not in str(info.value)
