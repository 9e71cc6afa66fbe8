"""The action goals of the planner node's three action servers (navigation.py's messages).

`ActionGoals` starts each accepted action goal on the planner, waits for its end (an awaited
future the node's executor resolves), ends it when the planner's goal ends (reached,
stopped, canceled, preempted: `check`), turns a cancel into the planner's brake-and-hold,
and publishes the running goal's feedback. Its I/O is injected: ``clock()`` the node clock
(s), ``stamp()`` a header stamp, ``new_future()`` an awaitable future, ``status(now,
rejected_text)`` the node's PlannerStatus, ``on_accept()`` its count and goal stamp,
``log`` its logger (``info``, ``warning``); the goal handles are
rclpy's (``abort``, ``succeed``, ``canceled``, ``publish_feedback``, ``request``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from .navigation import ACTIONS, RunningGoal, feedback_of, request_of, result_of
from .outcomes import GoalError, Phase
from .planner import Planner


class ActionGoals:
    """The running action goals by planner goal id (module docstring)."""

    def __init__(
        self,
        planner: Planner,
        clock: Callable[[], float],
        stamp: Callable[[], Any],
        new_future: Callable[[], Any],
        status: Callable[[float, str | None], None],
        on_accept: Callable[[], None],
        log: Any,
    ) -> None:
        self.planner = planner
        self.clock, self.stamp, self.new_future = clock, stamp, new_future
        self.status, self.on_accept, self.log = status, on_accept, log
        self.runs: dict[int, RunningGoal] = {}

    async def execute(self, action: type, handle: Any) -> Any:
        """One action goal: start it on the planner, wait for its end, return the result."""
        pl = self.planner
        now = self.clock()
        res = pl.start_goal(request_of(action, handle.request), now)
        if not res.accepted:
            self.log.warning(f'{action.__name__} goal rejected: {res.reason}')
            self.status(now, res.reason)
            handle.abort()
            return result_of(action, res.error, res.reason)
        self.on_accept()
        self.log.info(f'{action.__name__}: {pl.text}')
        run = RunningGoal(action, handle, res.goal_id, now, self.new_future())
        self.runs[res.goal_id] = run
        self.status(now, None)
        error, text = await run.done
        if error is GoalError.CANCELED:
            handle.canceled()
        elif error is GoalError.NONE:
            handle.succeed()
        else:
            handle.abort()
        return result_of(action, error, text, run)

    def cancel(self, handle: Any) -> bool:
        """Cancel: brake along the current direction and hold; CANCELED once below the
        reached speed (`check`). False for a goal that is not running (refuse the cancel)."""
        current = self.planner.goals.goal_id
        for gid, run in self.runs.items():
            if run.handle is handle:
                if gid == current and not run.cancel_requested:
                    run.cancel_requested = True
                    self.planner.stop(self.clock())
                    self.log.info('goal canceled: braking and holding')
                elif gid != current:
                    self.finish(gid, GoalError.CANCELED, 'canceled')
                return True
        return False

    def finish(self, gid: int, error: GoalError, text: str) -> None:
        """End the action goal of planner goal ``gid`` with ``error`` and ``text``."""
        run = self.runs.pop(gid, None)
        if run is not None and not run.done.done():
            run.done.set_result((error, text))

    def check(self, now: float) -> None:
        """End the action goals whose planner goal ended (reached, stopped, preempted)."""
        pl = self.planner
        for gid, run in list(self.runs.items()):
            if gid != pl.goals.goal_id:
                self.finish(gid, GoalError.PREEMPTED, 'preempted by a new goal')
                continue
            finished = pl.phase == Phase.REACHED or pl.phases.stopped
            run.snapshot(pl, now, finished)
            if pl.phase == Phase.REACHED:
                missed = run.missed if run.action is not ACTIONS[0][0] else []
                if missed:
                    self.finish(gid, GoalError.NONE, f'reached the end; missed waypoints {missed}')
                else:
                    self.finish(gid, GoalError.NONE, 'goal reached')
            elif pl.phases.stopped:
                if run.cancel_requested:
                    self.finish(gid, GoalError.CANCELED, 'canceled: stopped and holding')
                else:
                    self.finish(gid, GoalError.STOPPED, f'stopped: {pl.text}')

    def publish_feedback(self, now: float) -> None:
        """The running goal's feedback (if the planner's goal is an action goal)."""
        run = self.runs.get(self.planner.goals.goal_id)
        if run is not None:
            fb = feedback_of(run, self.planner, now, self.stamp(), self.planner.cfg.frame_id)
            run.handle.publish_feedback(fb)
