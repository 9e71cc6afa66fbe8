"""``python -m glory_bringup.named NAME SCRIPT [ARG...]``: run SCRIPT as a process named NAME.

The runner starts every node through this launcher (in the same process: no extra fork), so
that ``ps``/``top``/``pgrep`` show ``glory_tracker``, ``glory_planner``, ... instead of
``python3.11``: the kernel's process name (``prctl(PR_SET_NAME)``, 15 characters, what ``top``
and ``ps -e`` print) and the command line (``ps aux``) both carry NAME. It also asks the
kernel to send SIGTERM to the node when the runner dies (``PR_SET_PDEATHSIG``; set here, after
exec, so the runner may start nodes from any thread), and exits at once if the runner is
already gone. Then SCRIPT runs as ``__main__`` with ``sys.argv = [SCRIPT, ARG...]``, exactly as
``python SCRIPT ARG...`` would run it. No rclpy.
"""

from __future__ import annotations

import ctypes
import os
from pathlib import Path
import runpy
import signal
import sys

PR_SET_PDEATHSIG = 1
PR_SET_NAME = 15
SUPERVISOR_PID_ENV = 'GLORY_SUPERVISOR_PID'


def _prctl(option: int, arg: int | bytes) -> bool:
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(option, arg, 0, 0, 0) == 0
    except (OSError, AttributeError):  # not Linux
        return False


def set_process_name(name: str) -> bool:
    """Set the kernel's name of this process (truncated to 15 bytes); False if unsupported."""
    return _prctl(PR_SET_NAME, name.encode()[:15])


def die_with_parent(expected_parent: int | None) -> None:
    """SIGTERM to this process when its parent dies; exit now if it has died already."""
    _prctl(PR_SET_PDEATHSIG, int(signal.SIGTERM))
    if expected_parent is not None and os.getppid() != expected_parent:
        raise SystemExit(f'glory_bringup.named: the runner (pid {expected_parent}) is gone')


def main(argv: list[str] | None = None) -> None:
    args = list(sys.argv[1:] if argv is None else argv)
    if len(args) < 2:
        raise SystemExit('usage: python -m glory_bringup.named NAME SCRIPT [ARG...]')
    name, script, *rest = args
    parent = os.environ.pop(SUPERVISOR_PID_ENV, None)
    die_with_parent(int(parent) if parent and parent.isdigit() else None)
    set_process_name(name)
    sys.argv = [script, *rest]
    sys.path[0] = str(Path(script).resolve().parent)  # as `python SCRIPT` sets it
    runpy.run_path(script, run_name='__main__')


if __name__ == '__main__':
    main()
