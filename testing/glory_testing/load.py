"""A load generator for the loaded-base-station figures and tests (issue 24 Sec. 2).

A base station is a shared laptop: a browser, a compiler, a second recording. `BusyLoad`
stands for them: ``n`` processes that each spin on the CPU (a plain Python loop, no I/O), at
the caller's niceness (under ``nice`` they move with it), each in a process group of its own,
killed when the ``with`` block ends (also when the caller fails). Used by
``bench/bench_load.py``, ``bench/bench_respawn.py --busy N`` and the loaded-graph smoke test.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

BUSY_CODE = 'while True:\n    pass\n'
TICK = os.sysconf('SC_CLK_TCK')


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process so far [s] (/proc)."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICK


class BusyLoad:
    """``n`` busy processes while the ``with`` block runs (module docstring)."""

    def __init__(self, n: int = 4) -> None:
        self.n = n
        self.procs: list[subprocess.Popen] = []
        self._t0 = 0.0
        self._cpu0: list[float] = []

    def __enter__(self) -> BusyLoad:
        for _ in range(self.n):
            self.procs.append(
                subprocess.Popen(
                    [sys.executable, '-S', '-c', BUSY_CODE],
                    stdin=subprocess.DEVNULL,
                    stdout=subprocess.DEVNULL,
                    stderr=subprocess.DEVNULL,
                    start_new_session=True,
                )
            )
        self._t0 = time.monotonic()
        self._cpu0 = [cpu_seconds(p.pid) for p in self.procs]
        return self

    def share(self) -> float:
        """The CPU the busy processes got since the start, in cores (2.0 = both cores)."""
        dt = time.monotonic() - self._t0
        if not self.procs or dt <= 0:
            return 0.0
        used = 0.0
        for p, c0 in zip(self.procs, self._cpu0, strict=True):
            with contextlib.suppress(FileNotFoundError, ProcessLookupError):
                used += cpu_seconds(p.pid) - c0
        return used / dt

    def __exit__(self, *_exc: object) -> None:
        for p in self.procs:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(p.pid, signal.SIGKILL)
        for p in self.procs:
            with contextlib.suppress(subprocess.TimeoutExpired):
                p.wait(5.0)
        self.procs.clear()
