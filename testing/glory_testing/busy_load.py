"""A load beside a graph: ``n`` busy processes (issue 24 §2's "4 busy processes on this 2-core
machine"), for the benches that measure a figure idle and loaded.

A stand-in until bench/bench_load.py (issue 24 §2, another engineer) is on main: the lead
unifies the two. Each process spins a pure-Python loop at the default priority (what a
compiler or a browser tab does to the scheduler), is started in its own session and is ended
by its pid when the ``with`` block ends.
"""

from __future__ import annotations

from collections.abc import Iterator
import contextlib
import subprocess
import sys

SPIN = 'while True:\n    pass\n'


@contextlib.contextmanager
def busy_processes(n: int) -> Iterator[list[int]]:
    """``n`` processes busy on the CPU for the duration of the block; yields their pids."""
    procs = [
        subprocess.Popen(
            [sys.executable, '-c', SPIN],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
        )
        for _ in range(max(0, int(n)))
    ]
    try:
        yield [p.pid for p in procs]
    finally:
        for p in procs:
            p.kill()
        for p in procs:
            p.wait(5.0)
