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


def status(phase: int, x: float, y: float, stamp_s: int = 0, text: str = '', left: float = 1.0):
    s = PlannerStatus(phase=phase, text=text, distance_remaining=left)
    s.goal.x, s.goal.y = x, y
    s.goal_stamp.sec = stamp_s
    return s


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
