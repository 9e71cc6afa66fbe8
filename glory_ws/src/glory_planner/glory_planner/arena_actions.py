"""The planner node's action goals in an arena (several robots; action_goals.py's twin).

In an arena only pose goals are planned together: ``navigate_to_pose`` goes through the
member (`ArenaWiring.request_goal`) and its result carries the member's verdict (reached;
rejected with GOAL_TAKEN or NO_CONTACT_FREE_ROUTE and the reason; preempted by a newer goal;
canceled once at rest); ``follow_waypoints`` and ``follow_path``, and a pose goal with its own
tolerance or speed, are refused as UNSUPPORTED with the reason. The interface is
`ActionGoals`'s (``execute``, ``cancel``, ``check``, ``publish_feedback``, ``runs``); I/O
injected the same way (``clock()``, ``stamp()``, ``new_future()``, ``log``).
"""

from __future__ import annotations

from collections.abc import Callable
import math
from typing import Any

from glory_msgs.action import NavigateToPose

from .arena_plan.member import MemberMode
from .arena_plan.verdicts import ArenaVerdict
from .arena_wiring import ArenaWiring
from .navigation import RunningGoal, feedback_of, request_of, result_of
from .outcomes import GoalError

UNSUPPORTED_TEXT = (
    'waypoints and paths are not planned together with the other robots yet; in an arena '
    'send pose goals (goal_pose or navigate_to_pose)'
)


class ArenaActions:
    """The running navigate_to_pose goals of an arena member (module docstring)."""

    def __init__(
        self,
        wiring: ArenaWiring,
        clock: Callable[[], float],
        stamp: Callable[[], Any],
        new_future: Callable[[], Any],
        log: Any,
    ) -> None:
        self.wiring, self.member = wiring, wiring.member
        self.clock, self.stamp, self.new_future = clock, stamp, new_future
        self.log = log
        self.runs: dict[int, tuple[RunningGoal, float, int]] = {}  # run, requested_at, event
        self._next = 0

    def _refuse(self, action: type, handle: Any, error: GoalError, text: str) -> Any:
        self.log.warning(f'{action.__name__} goal rejected: {text}')
        handle.abort()
        return result_of(action, error, text)

    async def execute(self, action: type, handle: Any) -> Any:
        """One action goal: through the member, wait for its verdict, return the result."""
        if action is not NavigateToPose:
            return self._refuse(action, handle, GoalError.UNSUPPORTED, UNSUPPORTED_TEXT)
        req = request_of(action, handle.request)
        if req.tolerance or req.max_speed:
            text = (
                f'tolerance {req.tolerance:g} m / max_speed {req.max_speed:g} m/s: in an arena '
                'the reservations set both; send 0 (the defaults)'
            )
            return self._refuse(action, handle, GoalError.UNSUPPORTED, text)
        now = self.clock()
        (x, y), frame = req.points[0], req.frames[0]
        first = self.member.events.total
        ev = self.wiring.request_goal(x, y, frame, now)
        if ev.verdict is ArenaVerdict.REJECTED:
            handle.abort()
            return result_of(action, ev.error, ev.text)
        self._next += 1
        run = RunningGoal(action, handle, -self._next, now, self.new_future())
        self.runs[self._next] = (run, self.member.requested_at, first)
        error, text = await run.done
        if error is GoalError.CANCELED:
            handle.canceled()
        elif error is GoalError.NONE:
            handle.succeed()
        else:
            handle.abort()
        return result_of(action, error, text, run)

    def cancel(self, handle: Any) -> bool:
        """Cancel: the member drops the goal (braking first if rolling); CANCELED once idle
        at rest (`check`). False for a goal that is not running."""
        for key, (run, requested_at, _) in self.runs.items():
            if run.handle is handle:
                if requested_at == self.member.requested_at and not run.cancel_requested:
                    run.cancel_requested = True
                    self.wiring.stop(self.clock(), 'goal canceled')
                    self.log.info('goal canceled: braking and holding')
                elif requested_at != self.member.requested_at:
                    self._finish(key, GoalError.CANCELED, 'canceled')
                return True
        return False

    def _finish(self, key: int, error: GoalError, text: str) -> None:
        run, _, _ = self.runs.pop(key)
        if not run.done.done():
            run.done.set_result((error, text))

    def check(self, now: float) -> None:
        """End the runs whose goal ended: a newer goal (preempted), or the member idle again
        without a goal (the newest verdict since the run began says how)."""
        m = self.member
        for key, (run, requested_at, first) in list(self.runs.items()):
            run.t_end = now
            if m.goal is not None and m.planner.est.initialised:
                run.final_error = math.hypot(*(m.planner.est.position - m.goal))
            if requested_at != m.requested_at:
                self._finish(key, GoalError.PREEMPTED, 'preempted by a new goal')
                continue
            if m.goal is not None or m.mode is not MemberMode.IDLE:
                continue
            ends = (ArenaVerdict.REACHED, ArenaVerdict.REJECTED, ArenaVerdict.CANCELED)
            last = next((e for e in reversed(m.events.since(first)) if e.verdict in ends), None)
            if last is not None and last.verdict is ArenaVerdict.REACHED:
                run.final_error = math.hypot(*(m.planner.est.position - m.rest_xy))
                self._finish(key, GoalError.NONE, 'goal reached')
            elif last is not None and last.verdict is ArenaVerdict.REJECTED:
                self._finish(key, last.error, last.text)
            elif last is not None or run.cancel_requested:
                self._finish(key, GoalError.CANCELED, 'canceled: stopped and holding')
            else:
                self._finish(key, GoalError.STOPPED, f'stopped: {self.wiring.status_text}')

    def publish_feedback(self, now: float) -> None:
        """The running goal's feedback (the straight distance to the goal while it waits)."""
        m = self.member
        for run, requested_at, _ in self.runs.values():
            if requested_at != m.requested_at:
                continue
            fb = feedback_of(run, m.planner, now, self.stamp(), m.planner.cfg.frame_id)
            if m.mode is not MemberMode.FOLLOWING and m.goal is not None:
                if m.planner.est.initialised:
                    fb.distance_remaining = float(math.hypot(*(m.planner.est.position - m.goal)))
            run.handle.publish_feedback(fb)
