"""mission.py goal's verdict rules on planner statuses, without ROS (test_goal.py: the graph)."""

from __future__ import annotations

from glory_bringup.goal_verdict import (
    GoalOutcome,
    GoalVerdict,
    ReachedJudge,
    VerdictJudge,
)
from glory_msgs.msg import PlannerStatus
import pytest

NAN = float('nan')


def status(
    phase: int,
    x: float,
    y: float,
    stamp_s: int = 0,
    text: str = '',
    left: float = 1.0,
    request_s: int = 0,
):
    s = PlannerStatus(phase=phase, text=text, distance_remaining=left)
    s.goal.x, s.goal.y = x, y
    s.goal_stamp.sec = stamp_s
    s.request_stamp.sec = request_s
    return s


def test_a_goal_rejected_again_right_after_the_same_rejection_is_rejected():
    # the planner rejected (5, 5) sent at t = 40 s; nothing runs, so every status since says so
    reason = 'goal rejected: goal (5.000, 5.000) m is outside the arena'
    old = status(PlannerStatus.REJECTED, NAN, NAN, text=reason, request_s=40)
    judge = VerdictJudge(5.0, 5.0, [old, old], request_ns=50_000_000_000)
    assert judge.judge(old) is None  # a status of before the planner took this goal
    outcome = judge.judge(status(PlannerStatus.REJECTED, NAN, NAN, text=reason, request_s=50))
    assert outcome == GoalOutcome(GoalVerdict.REJECTED, reason)
    # the same text, judged by the rules for planners that do not name the goal: no verdict
    assert (
        VerdictJudge(5.0, 5.0, [old]).judge(status(PlannerStatus.REJECTED, NAN, NAN, text=reason))
        is None
    )


def test_the_status_naming_this_goal_is_the_verdict_whatever_came_before():
    running = status(PlannerStatus.CRUISING, 1.0, 2.0, stamp_s=5, request_s=4)
    judge = VerdictJudge(1.0, 2.0, [running], request_ns=9_000_000_000)
    assert judge.judge(running) is None  # the same goal, sent before: not this one's verdict
    ok = judge.judge(status(PlannerStatus.ACCELERATING, 1.0, 2.0, 10, 'go', request_s=9))
    assert ok == GoalOutcome(GoalVerdict.ACCEPTED, 'go', 10_000_000_000)
    # rejected while another goal runs: the running goal's phase, the one-off text
    busy = VerdictJudge(5.0, 5.0, [running], request_ns=9_000_000_000)
    text = 'goal rejected: goal (5.000, 5.000) m is outside the arena (the running goal continues)'
    got = busy.judge(status(PlannerStatus.CRUISING, 1.0, 2.0, 5, text, request_s=9))
    assert got is not None and got.verdict is GoalVerdict.REJECTED and got.text == text


def test_acceptance_needs_a_new_goal_stamp():
    before = [status(PlannerStatus.CRUISING, 1.0, 2.0, stamp_s=5)]  # the same goal, sent before
    judge = VerdictJudge(1.0, 2.0, before)
    assert judge.judge(status(PlannerStatus.CRUISING, 1.0, 2.0, stamp_s=5)) is None
    assert judge.judge(status(PlannerStatus.IDLE, NAN, NAN)) is None
    outcome = judge.judge(status(PlannerStatus.ACCELERATING, 1.0, 2.0, stamp_s=9, text='go'))
    assert outcome == GoalOutcome(GoalVerdict.ACCEPTED, 'go', 9_000_000_000)
    assert outcome.exit_code == 0


def test_acceptance_by_a_planner_without_goal_stamps():
    first = VerdictJudge(1.0, 2.0, [status(PlannerStatus.IDLE, NAN, NAN)])
    got = first.judge(status(PlannerStatus.ACCELERATING, 1.0, 2.0))
    assert got == GoalOutcome(GoalVerdict.ACCEPTED, 'accepted', 0)
    again = VerdictJudge(1.0, 2.0, [status(PlannerStatus.CRUISING, 1.0, 2.0)])
    assert again.judge(status(PlannerStatus.CRUISING, 1.0, 2.0)) is None  # its old run
    got = again.judge(status(PlannerStatus.ACCELERATING, 1.0, 2.0, text='goal accepted'))
    assert got is not None and got.verdict is GoalVerdict.ACCEPTED


def test_rejection_with_the_planners_reason():
    judge = VerdictJudge(5.0, 5.0, [status(PlannerStatus.IDLE, NAN, NAN)])
    reason = 'goal rejected: goal (5.000, 5.000) m is outside the arena'
    outcome = judge.judge(status(PlannerStatus.REJECTED, 5.0, 5.0, text=reason))
    assert outcome == GoalOutcome(GoalVerdict.REJECTED, reason)
    assert outcome.exit_code == 1
    # a rejected goal is never read as accepted, whatever its stamp
    assert (
        judge.judge(status(PlannerStatus.REJECTED, 5.0, 5.0, stamp_s=3, text=reason)) is not None
    )


def test_reached_follows_phases_and_ends_on_reached():
    judge = ReachedJudge(1.0, 2.0, 9_000_000_000)
    seq = [
        status(PlannerStatus.ACCELERATING, 1.0, 2.0, 9, left=2.0),
        status(PlannerStatus.ACCELERATING, 1.0, 2.0, 9, left=1.9),
        status(PlannerStatus.REJECTED, 7.0, 7.0, text='goal rejected: outside'),  # not ours
        status(PlannerStatus.CRUISING, 1.0, 2.0, 9, left=1.0),
        status(PlannerStatus.REACHED, 1.0, 2.0, 9, left=0.004),
    ]
    results = [judge.follow(s) for s in seq]
    lines = [line for _, line in results if line]
    assert lines == [
        'accelerating: 2.000 m to go',
        'cruising: 1.000 m to go',
        'reached: 0.004 m to go',
    ]
    assert [o for o, _ in results[:-1]] == [None] * 4
    assert results[-1][0] == GoalOutcome(GoalVerdict.REACHED, 'reached, 0.004 m from the goal')


def test_another_goal_supersedes():
    judge = ReachedJudge(1.0, 2.0, 9_000_000_000)
    outcome, _ = judge.follow(status(PlannerStatus.ACCELERATING, 1.0, 2.0, 12))  # a re-send
    assert outcome == GoalOutcome(GoalVerdict.SUPERSEDED, 'superseded by goal (1, 2) m')
    assert outcome.exit_code == 1


@pytest.mark.parametrize(
    ('verdict', 'code'),
    [
        (GoalVerdict.ACCEPTED, 0),
        (GoalVerdict.REACHED, 0),
        (GoalVerdict.REJECTED, 1),
        (GoalVerdict.SUPERSEDED, 1),
        (GoalVerdict.NO_VERDICT, 1),
        (GoalVerdict.INTERRUPTED, 130),
    ],
)
def test_exit_codes(verdict, code):
    assert GoalOutcome(verdict, '').exit_code == code
