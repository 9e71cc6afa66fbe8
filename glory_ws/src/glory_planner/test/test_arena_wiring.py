"""The planner's arena wiring (arena_wiring.py, arena_actions.py), without a node: the roster
and namespace checks, Reservation <-> glory_msgs/Reservation, refused messages counted and
logged once per cause, two members talking through real messages, the actions' verdicts."""

import math

from glory_common.node import DiagLevel
from glory_common.params import ParamError
from glory_msgs.action import FollowWaypoints, NavigateToPose
from glory_msgs.msg import PlannerStatus
from glory_msgs.msg import Reservation as ReservationMsg
from glory_planner.arena_actions import ArenaActions
from glory_planner.arena_plan.bounds import ArenaPlanConfig
from glory_planner.arena_plan.member import ArenaMember, MemberMode
from glory_planner.arena_plan.reservation import Reservation, ReservationState
from glory_planner.arena_plan.verdicts import ArenaVerdict
from glory_planner.arena_wiring import (
    ArenaIO,
    ArenaWiring,
    Refusal,
    RefusedMessageError,
    arena_roster,
    reservation_msg,
    reservation_of,
    robot_of_namespace,
    seconds,
    time_msg,
)
from glory_planner.outcomes import GoalError, Phase
from glory_planner.planner import Planner, PlannerConfig
import numpy as np
import pytest
from rclpy.task import Future

ROSTER = ('robot1', 'robot2')
T0 = 1_766_600_000.25  # s: a wall clock's epoch seconds (as use_sim_time false gives)


def test_roster_names_and_duplicates_are_checked_in_one_line():
    assert arena_roster([]) == ()
    assert arena_roster(['robot1', 'robot3']) == ('robot1', 'robot3')
    for names, words in [
        (['robot1', 'robotA'], "'robotA' is no robot name"),
        (['robot0'], "'robot0' is no robot name"),
        (['robot10'], "'robot10' is no robot name"),
        (['robot1', 'robot2', 'robot1'], "'robot1' given twice"),
    ]:
        with pytest.raises(ParamError, match=words) as err:
            arena_roster(names)
        assert '\n' not in str(err.value) and 'arena_robots' in str(err.value)


def test_the_robot_is_the_last_part_of_the_namespace():
    assert robot_of_namespace('/robot2', ROSTER) == 'robot2'
    assert robot_of_namespace('/lab/robot1', ROSTER) == 'robot1'
    for ns in ('/', '/robot3', '/glory'):
        with pytest.raises(ParamError, match=r'no robot of the arena .*__ns:=/robotK') as err:
            robot_of_namespace(ns, ROSTER)
        assert repr(ns) in str(err.value) and '\n' not in str(err.value)


def test_times_convert_to_the_nanosecond_and_zero_means_none():
    for t in (T0, 0.5, 12.999999999, 1e-9):
        assert seconds(time_msg(t)) == pytest.approx(t, abs=1e-9 + 1e-16 * t)
    assert time_msg(12.9999999999).nanosec < 1_000_000_000
    for none in (-math.inf, math.nan, 0.0, -3.0):
        msg = time_msg(none)
        assert (msg.sec, msg.nanosec) == (0, 0)
    assert seconds(time_msg(-math.inf), -math.inf) == -math.inf


def _following(robot: str = 'robot2', n: int = 12) -> Reservation:
    x = np.linspace(0.5, 1.6, n)
    return Reservation(
        robot,
        ReservationState.FOLLOWING,
        T0 + 0.1,
        T0 - 2.0,
        7,
        T0,
        0.1,
        x,
        0.4 + 0.5 * x,
        np.linspace(0.0, 0.15, n),
        goal=(1.6, 1.2),
        t_start=T0 + 0.6,
        speed_max=0.16,
        position=(0.5, 0.65),
        velocity=(0.01, -0.02),
    )


def test_a_reservation_survives_the_message():
    res = _following()
    back = reservation_of(reservation_msg(res), ROSTER, 'robot2')
    assert (back.robot, back.state, back.plan_id) == ('robot2', ReservationState.FOLLOWING, 7)
    np.testing.assert_array_equal(back.x, res.x)
    np.testing.assert_array_equal(back.y, res.y)
    np.testing.assert_allclose(back.v, res.v, rtol=1e-7)  # float32 on the wire
    for name in ('stamp', 'priority', 't0', 't_start'):
        assert getattr(back, name) == pytest.approx(getattr(res, name), abs=1e-6), name
    assert back.dt == res.dt and back.goal == res.goal and back.speed_max == res.speed_max
    assert back.position == res.position and back.velocity == res.velocity
    assert math.isnan(back.brake_time)
    # an idle hold: no priority (never yields), no goal, no start
    hold = Reservation.hold('robot1', (0.6, 0.6), T0)
    back = reservation_of(reservation_msg(hold), ROSTER, 'robot1')
    assert back.priority == -math.inf and not back.has_goal and math.isnan(back.t_start)
    assert back.state is ReservationState.HOLDING and tuple(back.end) == (0.6, 0.6)
    braking = hold.with_state(ReservationState.BRAKING, T0 + 1.0, brake_time=T0 + 0.9)
    back = reservation_of(reservation_msg(braking), ROSTER, 'robot1')
    assert back.brake_time == pytest.approx(T0 + 0.9, abs=1e-6)


def _spoiled(change) -> ReservationMsg:
    msg = reservation_msg(_following())
    change(msg)
    return msg


BAD = [
    (lambda m: setattr(m, 'x', [*m.x[:3], math.nan, *m.x[4:]]), Refusal.NOT_FINITE),
    (lambda m: setattr(m, 'speed', [*m.speed[:-1], math.inf]), Refusal.NOT_FINITE),
    (lambda m: setattr(m, 'y', m.y[:-1]), Refusal.LENGTHS_DIFFER),
    (lambda m: (setattr(m, 'x', []), setattr(m, 'y', []), setattr(m, 'speed', [])), None),
    (lambda m: setattr(m, 'robot', 'robot7'), Refusal.NOT_IN_ROSTER),
    (lambda m: setattr(m, 'robot', 'robot1'), Refusal.WRONG_TOPIC),
    (lambda m: setattr(m, 'state', 9), Refusal.BAD_STATE),
    (lambda m: setattr(m, 'dt', 0.0), Refusal.NOT_FINITE),
    (lambda m: setattr(m, 'dt', math.nan), Refusal.NOT_FINITE),
    (lambda m: setattr(m, 't0', time_msg(0.0)), Refusal.NOT_FINITE),
]


@pytest.mark.parametrize('change, cause', BAD)
def test_a_message_that_does_not_convert_is_refused_with_its_cause(change, cause):
    with pytest.raises(RefusedMessageError) as err:
        reservation_of(_spoiled(change), ROSTER, 'robot2')
    assert err.value.cause is (cause or Refusal.LENGTHS_DIFFER)
    assert '/robot2/glory/reservation' in str(err.value) and '\n' not in str(err.value)


class _Log:
    def __init__(self) -> None:
        self.info: list[str] = []
        self.warning: list[str] = []


def _wiring(name: str, out: list, log: _Log, cfg: ArenaPlanConfig | None = None, clock=None):
    member = ArenaMember(name, ROSTER, Planner(PlannerConfig()), cfg or ArenaPlanConfig())
    events: list = []
    io = ArenaIO(
        out.append,
        log.info.append,
        log.warning.append,
        lambda t, e: events.append(e),
        clock or (lambda: math.nan),
    )
    return ArenaWiring(member, io), events


def test_refused_messages_are_counted_logged_once_per_cause_and_never_acted_on():
    log = _Log()
    w, _ = _wiring('robot1', [], log)
    good = reservation_msg(_following())
    assert w.on_reservation('robot2', good, T0 + 0.1)
    held = w.member.peers.peers['robot2'].res
    for _ in range(3):
        assert not w.on_reservation('robot2', _spoiled(BAD[0][0]), T0 + 0.2)
    assert not w.on_reservation('robot2', _spoiled(BAD[2][0]), T0 + 0.2)
    older = reservation_msg(_following())
    older.header.stamp = time_msg(T0 - 1.0)
    assert not w.on_reservation('robot2', older, T0 + 0.2)
    assert not w.on_pose('robot2', T0, math.nan, 1.0, 'map')
    assert not w.on_pose('robot2', T0, 1.0, 1.0, 'odom')
    assert w.on_pose('robot2', T0, 1.0, 1.0, 'map')
    assert w.refused[Refusal.NOT_FINITE] == 3 and w.refused[Refusal.LENGTHS_DIFFER] == 1
    assert w.refused[Refusal.OLDER] == 1 and w.refused[Refusal.BAD_POSE] == 2
    assert len(log.warning) == 4  # one line per cause
    assert all('refused and counted' in line and '\n' not in line for line in log.warning)
    assert w.member.peers.peers['robot2'].res is held  # the good one is still what counts
    values = {}
    name, level, text = w.diagnostics(DiagLevel.OK, 'IDLE: no goal', values)
    assert (name, level, text) == ('glory_planner: robot1', DiagLevel.WARN, 'IDLE: no goal yet')
    assert values['arena_refused_not_finite'] == 3 and values['arena_refused_older'] == 1
    assert values['arena_robot'] == 'robot1' and values['arena_peer_robot2'] == 'unknown'


class _Link:
    """Two wirings whose messages go through glory_msgs/Reservation to the other, planners
    fed a fix where each ball rests (nothing moves), on one clock from T0."""

    def __init__(self, starts, cfg: ArenaPlanConfig | None = None) -> None:
        self.out = {n: [] for n in ROSTER}
        self.log = {n: _Log() for n in ROSTER}
        self.plan_wall = 0.0  # s: how long a tick takes on the node clock (planning)
        made = {
            n: _wiring(n, self.out[n], self.log[n], cfg, lambda: self.t + self.plan_wall)
            for n in ROSTER
        }
        self.w = {n: made[n][0] for n in ROSTER}
        self.events = {n: made[n][1] for n in ROSTER}
        self.starts = dict(zip(ROSTER, starts, strict=True))
        self.t = T0

    def run(self, seconds_: float) -> None:
        end = self.t + seconds_
        while self.t < end - 1e-9:
            for n, w in self.w.items():
                x, y = self.starts[n]
                w.member.planner.on_pose(self.t, x, y, None, 0.0, self.t)
                for o in self.w:
                    if o != n:
                        w.on_pose(o, self.t, *self.starts[o], 'map')
            for w in self.w.values():
                w.tick(self.t)
            for n, out in self.out.items():
                for msg in out:
                    for o, w in self.w.items():
                        if o != n:
                            assert w.on_reservation(n, msg, self.t)
                out.clear()
            for w in self.w.values():
                w.member.planner.step(self.t)
            self.t += 0.05


def test_two_members_plan_through_messages_and_a_taken_goal_is_rejected():
    link = _Link([(0.6, 0.6), (1.8, 0.6)])
    link.run(0.5)
    r1, r2 = link.w['robot1'], link.w['robot2']
    view = r1.member.peers.peers['robot2']
    assert view.res.state is ReservationState.HOLDING
    assert tuple(view.res.end) == pytest.approx((1.8, 0.6), abs=1e-9)
    ev = r2.request_goal(1.8, 2.0, 'map', link.t)
    assert ev.verdict is ArenaVerdict.PENDING
    assert link.events['robot2'][-1] is ev  # handed on to the node at once (its status)
    link.run(0.1)
    assert r1.member.peers.peers['robot2'].res.state is ReservationState.PENDING
    link.run(0.6)
    assert r2.member.mode is MemberMode.FOLLOWING
    seen = r1.member.peers.peers['robot2'].res
    assert seen.state is ReservationState.FOLLOWING and len(seen.x) > 10
    assert seen.goal == pytest.approx((1.8, 2.0))
    verdicts = [e.verdict for e in link.events['robot2']]
    assert verdicts[:2] == [ArenaVerdict.PENDING, ArenaVerdict.PLANNED]
    assert r2.slow_plans == 0 and not link.log['robot2'].warning
    # robot1 asks for robot2's goal: rejected once planned, with the code in the status
    r1.request_goal(1.8, 2.05, 'map', link.t)
    link.run(0.5)
    last = r1.member.events[-1]
    assert last.verdict is ArenaVerdict.REJECTED and last.error is GoalError.GOAL_TAKEN
    assert 'robot2' in r1.status_text and r1.status_text.endswith('[GOAL_TAKEN]')
    assert any('[GOAL_TAKEN]' in line for line in link.log['robot1'].warning)
    msg = PlannerStatus(phase=int(Phase.IDLE))
    r1.dress(msg, last.t)
    assert msg.phase == PlannerStatus.REJECTED and msg.text == r1.status_text
    msg = PlannerStatus(phase=int(Phase.IDLE))
    r1.dress(msg, last.t + 0.1)  # reported once
    assert msg.phase == PlannerStatus.IDLE
    values = {}
    assert r1.diagnostics(DiagLevel.OK, 'HOLDING: x', values)[1] == DiagLevel.OK
    assert values['arena_peer_robot2'] == 'ok' and values['arena_reservations_published'] > 5
    values = {}
    r2.diagnostics(DiagLevel.ERROR, 'CRUISING: x', values)
    assert values['arena_plans'] == 1 and values['arena_mode'] == 'following'


class _Logger:
    """A logger's two calls, the lines kept."""

    def __init__(self) -> None:
        self.lines: list[str] = []

    def info(self, text: str) -> None:
        self.lines.append(text)

    def warning(self, text: str) -> None:
        self.lines.append(text)


class _Handle:
    """The few calls ArenaActions makes on rclpy's ServerGoalHandle."""

    def __init__(self, request) -> None:
        self.request = request
        self.ended = ''
        self.feedback: list = []

    def abort(self) -> None:
        self.ended = 'aborted'

    def succeed(self) -> None:
        self.ended = 'succeeded'

    def canceled(self) -> None:
        self.ended = 'canceled'

    def publish_feedback(self, fb) -> None:
        self.feedback.append(fb)


def _nav(x: float, y: float, **extra):
    goal = NavigateToPose.Goal(**extra)
    goal.pose.header.frame_id = 'map'
    goal.pose.pose.position.x, goal.pose.pose.position.y = x, y
    return goal


def _drive(coro):
    """Run the execute coroutine until it waits (None) or returns (its result)."""
    try:
        coro.send(None)
    except StopIteration as stop:
        return stop.value
    return None


def test_actions_in_an_arena_carry_the_members_verdict():
    link = _Link([(0.6, 0.6), (1.8, 0.6)])
    link.run(0.5)
    acts = {
        n: ArenaActions(link.w[n], lambda: link.t, lambda: None, Future, _Logger()) for n in ROSTER
    }
    # waypoints: refused, with the reason
    h = _Handle(FollowWaypoints.Goal())
    res = _drive(acts['robot2'].execute(FollowWaypoints, h))
    assert h.ended == 'aborted' and res.error_code == FollowWaypoints.Result.UNSUPPORTED
    assert 'pose goals' in res.error_msg
    h = _Handle(_nav(1.8, 2.0, max_speed=0.1))
    res = _drive(acts['robot2'].execute(NavigateToPose, h))
    assert res.error_code == NavigateToPose.Result.UNSUPPORTED and 'max_speed' in res.error_msg
    # a pose goal: waits for the member's verdict
    h2 = _Handle(_nav(1.8, 2.0))
    run2 = acts['robot2'].execute(NavigateToPose, h2)
    assert _drive(run2) is None and len(acts['robot2'].runs) == 1
    link.run(1.0)
    acts['robot2'].check(link.t)
    acts['robot2'].publish_feedback(link.t)
    assert h2.ended == '' and h2.feedback
    # robot1's goal on robot2's: aborted GOAL_TAKEN once planned
    h1 = _Handle(_nav(1.8, 2.05))
    run1 = acts['robot1'].execute(NavigateToPose, h1)
    assert _drive(run1) is None
    link.run(0.5)
    acts['robot1'].check(link.t)
    res = _drive(run1)
    assert h1.ended == 'aborted' and res.error_code == NavigateToPose.Result.GOAL_TAKEN
    assert 'robot2' in res.error_msg
    # a bad pose goal while robot2's runs: refused at once, robot2's goal runs on
    h3 = _Handle(_nav(math.nan, 1.0))
    res = _drive(acts['robot2'].execute(NavigateToPose, h3))
    assert res.error_code == NavigateToPose.Result.NOT_FINITE
    acts['robot2'].check(link.t)
    assert h2.ended == '' and link.w['robot2'].member.goal is not None
    # cancel: the member drops the goal (braking if rolling); CANCELED once idle at rest
    assert acts['robot2'].cancel(h2)
    assert link.w['robot2'].member.goal is None
    for _ in range(100):
        link.run(0.1)
        acts['robot2'].check(link.t)
        if h2.ended:
            break
    res = _drive(run2)
    assert h2.ended == 'canceled' and res.error_code == NavigateToPose.Result.CANCELED
    assert link.w['robot2'].member.mode is MemberMode.IDLE


def test_a_tick_after_a_stall_of_the_node_is_deferred_once():
    """After a stall the peers' messages that waited are taken first: a late tick is
    deferred once (never two in a row), so a stall of our own is no peer's silence."""
    link = _Link([(0.6, 0.6), (1.8, 0.6)])
    link.run(0.5)
    w = link.w['robot1']
    view = w.member.peers.peers['robot2']
    t = link.t + 0.6  # robot1 stalled 0.6 s; robot2's messages wait in its queue
    w.tick(t)
    assert w.deferred == 1 and view.health.value == 'ok'
    w.on_reservation('robot2', reservation_msg(Reservation.hold('robot2', (1.8, 0.6), t)), t)
    w.tick(t + 0.05)
    assert view.health.value == 'ok'
    w.tick(t + 1.0)  # late again: deferred
    w.tick(t + 2.0)  # late once more, but not deferred twice in a row: robot2 is silent
    assert w.deferred == 2 and view.health.value == 'failed' and 'silent' in view.failure


def test_a_waiting_peer_may_be_silent_while_it_plans_and_plans_after_it_said_so():
    """On a real clock a batch takes a while to plan, in each planner at once: a PENDING
    peer (at rest) is failed only after pending_timeout, a following one after peer_timeout;
    and a member plans only once its PENDING state is out."""
    link = _Link([(0.6, 0.6), (1.8, 0.6)])
    link.run(0.5)
    r1, r2 = link.w['robot1'], link.w['robot2']
    view = r1.member.peers.peers['robot2']
    ev = r2.member.request_goal(1.8, 2.0, 'map', link.t)  # not through the wiring: no tick
    assert ev.verdict is ArenaVerdict.PENDING and r2.member.dirty
    r2.member.next_attempt = link.t  # due at once, but not yet announced
    assert r2.member.tick(link.t).state is ReservationState.PENDING  # announced, not planned
    assert r2.member.mode is MemberMode.PENDING and r2.member.counters['plans'] == 0
    r1.on_reservation('robot2', reservation_msg(r2.member.message(link.t)), link.t)
    silent_from = link.t
    for dt in (0.5, 0.55, 1.5, 1.55, 2.9, 2.95):  # robot2 plans, silent: still ok
        r1.tick(silent_from + dt)
        assert view.health.value == 'ok', dt
    r1.tick(silent_from + 3.05)
    r1.tick(silent_from + 3.1)
    assert view.health.value == 'failed' and view.failure == 'silent for more than 3 s'
    with pytest.raises(ParamError, match='pending_timeout'):
        ArenaPlanConfig(pending_timeout=0.2)


def test_a_plan_that_takes_half_the_commit_delay_is_counted_and_warned_once():
    link = _Link([(0.6, 0.6), (1.8, 0.6)])
    link.run(0.5)
    link.plan_wall = 0.35  # the tick that plans takes 0.35 s of the 0.6 s commit_delay
    r2 = link.w['robot2']
    r2.request_goal(1.8, 2.0, 'map', link.t)
    link.run(0.6)
    assert r2.member.counters['plans'] == 1 and r2.slow_plans == 1
    slow = [line for line in link.log['robot2'].warning if 'commit_delay' in line]
    assert len(slow) == 1 and 'planning took 0.35 s of the 0.6 s' in slow[0]
    values = {}
    r2.diagnostics(DiagLevel.OK, 'IDLE: x', values)
    assert values['arena_slow_plans'] == 1
