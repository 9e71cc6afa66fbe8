"""The output-loss monitor: do the planner's motor commands reach the robot? (no ROS)

Issue 13: the commands go nowhere when glory/motor_cmd has had no subscriber for
``sink_timeout``, or the radio bridge's /diagnostics status reports ERROR or, once seen,
falls silent for ``bridge_timeout``. `OutputMonitor.check` returns the reason (the planner
then holds, `Planner.output_lost`; the node reports ERROR), '' while they are delivered.
"""

from __future__ import annotations

from glory_common.node import DiagLevel


class OutputMonitor:
    """Whether the commands are delivered (module docstring); times in s, node clock."""

    def __init__(self, sink_timeout: float, bridge_name: str, bridge_timeout: float) -> None:
        self.sink_timeout = sink_timeout
        self.bridge_name = bridge_name  # '' = the bridge is not watched
        self.bridge_timeout = bridge_timeout
        self.bridge_seen: tuple[float, int, str] | None = None  # (time, level, message)
        self.unmatched_since: float | None = None

    def on_status(self, name: str, level: int, message: str, now: float) -> None:
        """A /diagnostics status (only the bridge's is kept)."""
        if self.bridge_name and name == self.bridge_name:
            self.bridge_seen = (now, int(level), message)

    def check(self, now: float, subscribers: int) -> str:
        """Why the commands go nowhere now ('' = delivered); ``subscribers``: of
        glory/motor_cmd."""
        reason = ''
        if subscribers == 0:
            if self.unmatched_since is None:
                self.unmatched_since = now
            elif now - self.unmatched_since > self.sink_timeout:
                reason = 'no subscriber on glory/motor_cmd: the commands go nowhere; holding'
        else:
            self.unmatched_since = None
        if not reason and self.bridge_seen is not None:
            t, level, message = self.bridge_seen
            if level >= int(DiagLevel.ERROR):
                reason = f'radio bridge reports ERROR ({message}): holding'
            elif now - t > self.bridge_timeout:
                reason = f'radio bridge diagnostics silent for {now - t:.1f} s: holding'
        return reason
