"""Processes run by a Supervisor from a script's main thread, with their log (no rclpy).

``demo.py`` runs the recorder and the graph this way: a :class:`ProcessGroup` starts its
commands under :class:`~glory_bringup.supervisor.Supervisor` (as ``bringup.py`` does), is
polled with :meth:`~ProcessGroup.alive`, and writes every prefixed line to a
:class:`LogSink` (a log file, kept in memory to search, echoed when asked).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from .command_lines import Command
from .pty_pair import LinkedPtyPair
from .supervisor import RunOutcome, Supervisor, SupervisorOptions


class LogSink:
    """Where a supervisor's prefixed lines go: a log file, kept in memory, echoed if asked."""

    def __init__(self, path: Path, echo: bool) -> None:
        self.path = path
        self.lines: list[str] = []
        self._file = open(path, 'w')  # noqa: SIM115 - closed in close()
        self._echo = echo

    def write(self, text: str) -> None:
        if self._file.closed:  # a log thread still draining after stop()
            return
        self._file.write(text)
        for line in text.splitlines():
            self.lines.append(line)
            if self._echo:
                print(f'  | {line}', flush=True)

    def write_line(self, text: str) -> None:
        self.write(text + '\n')
        self.flush()

    def flush(self) -> None:
        if not self._file.closed:
            self._file.flush()

    def saw(self, text: str) -> bool:
        return any(text in line for line in list(self.lines))

    def tail(self, n: int = 15) -> str:
        return '\n'.join(self.lines[-n:])

    def close(self) -> None:
        self._file.close()


class ProcessGroup:
    """Processes run by a Supervisor (polled from the main thread), with their log.

    ``ptys``: the linked pseudo-terminal pairs the commands use, closed at :meth:`stop`.
    """

    def __init__(
        self,
        name: str,
        commands: Sequence[Command],
        log: LogSink,
        ptys: Sequence[LinkedPtyPair] = (),
    ) -> None:
        self.name = name
        self.log = log
        self.ptys = list(ptys)
        self.outcome: RunOutcome | None = None
        self.supervisor = Supervisor(
            commands,
            SupervisorOptions(sigint_grace=10.0, sigterm_grace=2.0),
            out=log,
            err=log.write_line,
        )
        self.supervisor.start()

    def alive(self) -> bool:
        if self.outcome is None:
            self.outcome = self.supervisor.poll()
        return self.outcome is None

    def stop(self) -> RunOutcome:
        results = self.supervisor.stop_all()
        for pty in self.ptys:
            pty.close()
        outcome = self.outcome or RunOutcome(0, 'stopped by the demo')
        outcome.results = results
        self.log.close()
        return outcome

    def saw(self, text: str) -> bool:
        return self.log.saw(text)

    def tail(self, n: int = 15) -> str:
        return self.log.tail(n)
