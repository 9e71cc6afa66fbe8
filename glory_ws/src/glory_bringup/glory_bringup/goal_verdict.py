"""What the planner did with one goal, read from its statuses (no rclpy).

``mission.py goal`` sends a goal and then reads ``/glory/planner/status``;
:class:`VerdictJudge` decides, status by status, whether the planner accepted or rejected
this goal (or neither yet), and :class:`ReachedJudge` follows it until it is REACHED or
another goal takes over. Both take any object with PlannerStatus's fields; the phases are
the message's constants (:class:`~glory_bringup.planner_phase.PlannerPhase`).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
import enum
import math
from typing import Any

from .planner_phase import PlannerPhase, phase_name

EXIT_OK = 0
EXIT_FAIL = 1
EXIT_INTERRUPTED = 130


class GoalVerdict(enum.Enum):
    """What the planner did with the goal (or why nothing is known)."""

    ACCEPTED = 'accepted'
    REJECTED = 'rejected'
    REACHED = 'reached'
    SUPERSEDED = 'superseded'
    NO_VERDICT = 'no verdict'
    INTERRUPTED = 'interrupted'


@dataclass(frozen=True)
class GoalOutcome:
    """A verdict, its text, and the accepted goal's ``goal_stamp`` [ns] (0: not known)."""

    verdict: GoalVerdict
    text: str
    goal_stamp_ns: int = 0

    @property
    def exit_code(self) -> int:
        """``mission.py goal``'s exit code: 0 accepted or reached, 130 interrupted, else 1."""
        if self.verdict in (GoalVerdict.ACCEPTED, GoalVerdict.REACHED):
            return EXIT_OK
        return EXIT_INTERRUPTED if self.verdict is GoalVerdict.INTERRUPTED else EXIT_FAIL


def stamp_ns(t: Any) -> int:
    """A builtin_interfaces/Time [ns]."""
    return int(t.sec) * 1_000_000_000 + int(t.nanosec)


def _same(a: float, b: float) -> bool:
    return (math.isnan(a) and math.isnan(b)) or a == b or abs(a - b) <= 1e-9 * max(1.0, abs(b))


def is_rejection(status: Any) -> bool:
    """A status that says the planner rejected a goal."""
    return status.phase == PlannerPhase.REJECTED or status.text.startswith('goal rejected')


class VerdictJudge:
    """The planner's verdict on goal (x, y) [m] sent with header stamp ``request_ns`` [ns],
    one status at a time.

    A planner that fills ``request_stamp`` names the goal each status answers: the first
    status whose ``request_stamp`` is this goal's is the verdict (a rejection: rejected, else
    accepted when it carries this goal); statuses answering an earlier goal are not, so a goal
    rejected again right after the same rejection is reported rejected.

    A planner that leaves ``request_stamp`` zero (an older one, a stand-in): ``before``, the
    statuses received before the goal was sent, are not the verdict. Accepted: the first
    status carrying this goal with a new ``goal_stamp`` (a planner that leaves it zero: its
    text says accepted, or it is the first status with this goal when none before had it).
    Rejected: a rejection whose text was not there before.
    """

    def __init__(self, x: float, y: float, before: Iterable[Any], request_ns: int = 0) -> None:
        before = list(before)
        self.x, self.y = x, y
        self.request_ns = request_ns
        self._old_stamps = {stamp_ns(s.goal_stamp) for s in before}
        self._old_texts = {s.text for s in before if is_rejection(s)}
        self._was_mine = any(self._mine(s) for s in before)

    def _mine(self, status: Any) -> bool:
        return _same(status.goal.x, self.x) and _same(status.goal.y, self.y)

    def judge(self, status: Any) -> GoalOutcome | None:
        """The verdict this status gives, or None (not about this goal, or nothing new)."""
        answered = stamp_ns(status.request_stamp) if hasattr(status, 'request_stamp') else 0
        if self.request_ns and answered:
            return self._answer(status) if answered == self.request_ns else None
        return self._guess(status)

    def _answer(self, status: Any) -> GoalOutcome | None:
        """A status answering this very goal (its ``request_stamp``)."""
        if is_rejection(status):
            return GoalOutcome(GoalVerdict.REJECTED, status.text or 'rejected (no reason given)')
        if self._mine(status):
            return GoalOutcome(
                GoalVerdict.ACCEPTED, status.text or 'accepted', stamp_ns(status.goal_stamp)
            )
        return None

    def _guess(self, status: Any) -> GoalOutcome | None:
        """The verdict of a planner that does not name the goal it answers (class docstring)."""
        stamp = stamp_ns(status.goal_stamp)
        if self._mine(status) and status.phase != PlannerPhase.REJECTED:
            text = status.text or 'accepted'
            if stamp and stamp not in self._old_stamps:
                return GoalOutcome(GoalVerdict.ACCEPTED, text, stamp)
            if not stamp and (status.text.endswith('accepted') or not self._was_mine):
                return GoalOutcome(GoalVerdict.ACCEPTED, text, 0)
        if is_rejection(status) and status.text not in self._old_texts:
            return GoalOutcome(GoalVerdict.REJECTED, status.text or 'rejected (no reason given)')
        return None


class ReachedJudge:
    """Follows the accepted goal (x, y) [m] with ``goal_stamp_ns`` until it is REACHED.

    :meth:`follow` gives the outcome (reached, or superseded by another goal) and a line to
    print when the phase changed.
    """

    def __init__(self, x: float, y: float, goal_stamp_ns: int) -> None:
        self.x, self.y = x, y
        self.goal_stamp_ns = goal_stamp_ns
        self._phase: int | None = None

    def follow(self, status: Any) -> tuple[GoalOutcome | None, str | None]:
        """(the outcome if this status ends the wait, the progress line if the phase changed)."""
        stamp = stamp_ns(status.goal_stamp)
        mine = (
            _same(status.goal.x, self.x)
            and _same(status.goal.y, self.y)
            and (stamp == self.goal_stamp_ns or not stamp)
        )
        if not mine:
            if is_rejection(status):
                return None, None  # another goal's rejection; ours runs on
            text = f'superseded by goal ({status.goal.x:g}, {status.goal.y:g}) m'
            return GoalOutcome(GoalVerdict.SUPERSEDED, text), None
        line = None
        if status.phase != self._phase:
            self._phase = status.phase
            name = phase_name(status.phase).lower()
            line = f'{name}: {status.distance_remaining:.3f} m to go {status.text}'.rstrip()
        if status.phase == PlannerPhase.REACHED:
            text = f'reached, {status.distance_remaining:.3f} m from the goal'
            return GoalOutcome(GoalVerdict.REACHED, text), line
        return None, line
