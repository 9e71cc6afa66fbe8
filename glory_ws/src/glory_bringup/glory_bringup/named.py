"""``python -m glory_bringup.named NAME SCRIPT [ARG...]``: run SCRIPT as a process named NAME.

The runner starts every node through this launcher (in the same process: no extra fork), so
that ``ps``/``top``/``pgrep`` show ``glory_tracker``, ``glory_planner``, ... instead of
``python3.11``: the kernel's process name (``prctl(PR_SET_NAME)``, 15 characters, what ``top``
and ``ps -e`` print) and the command line (``ps aux``) both carry NAME. It also asks the
kernel to send SIGTERM to the node when the runner dies (``PR_SET_PDEATHSIG``; set here, after
exec, so the runner may start nodes from any thread), and exits at once if the runner is
already gone. Then SCRIPT runs as ``__main__`` with ``sys.argv = [SCRIPT, ARG...]``, exactly as
``python SCRIPT ARG...`` would run it. No rclpy.

Scheduling (``GLORY_SCHED``, glory_bringup.scheduling): the node's class is applied to this
process first thing, before any import starts a thread, and one line says what was applied
and what was refused. A spare applies it only when told to go: it imports at the runner's own
priority, not against the running control path (its import threads keep that priority).

SIGINT during the start (issue 27: ``bringup.py real`` without hardware printed a 20-line
``Fatal Python error: init_import_site ... KeyboardInterrupt`` from a node the runner stopped
while it was importing): the runner starts its children with SIGINT blocked, so one sent
early waits. The script's imports run first with it blocked (the script is run under another
name, as for a spare, below), then it is unblocked before the script runs as ``__main__``,
except for a Glory node (its imports include ``glory_common.node``): its ``run_node``
unblocks it once its own handler is in place, and a SIGINT that came meanwhile is taken then.

Standby (``GLORY_STANDBY=1``, the runner's spare for a respawn): SCRIPT is first run under
another name, so that its imports happen (our entry scripts import their node's module at the
top and call ``main`` only under ``if __name__ == '__main__'``) but nothing starts; the process
then waits for a line on stdin. ``go`` runs SCRIPT as ``__main__`` (the modules are already
loaded: the node starts in a fraction of a cold start's time); end of file exits quietly.
"""

from __future__ import annotations

import ctypes
import inspect
import os
from pathlib import Path
import runpy
import signal
import sys

from .scheduling import SCHED_ENV, SchedClass, apply

PR_SET_PDEATHSIG = 1
PR_SET_NAME = 15
SUPERVISOR_PID_ENV = 'GLORY_SUPERVISOR_PID'
STANDBY_ENV = 'GLORY_STANDBY'
GO = 'go'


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


def warm_message_types() -> int:
    """Load the C type support of every ROS message/service class imported so far.

    rclpy does it at the first publisher/subscription of a type (``__import_type_support__``
    of the generated class, which also imports rosidl_generator_py); done here, a standby's
    node is built in about half the time. Nothing is initialized: no DDS participant. Returns
    the number of classes.
    """
    count = 0
    for name, module in list(sys.modules.items()):
        if not ('.msg._' in name or '.srv._' in name or '.action._' in name):
            continue
        for obj in list(vars(module).values()):
            load = getattr(type(obj), '__import_type_support__', None)
            if isinstance(obj, type) and load is not None and obj.__module__ == name:
                try:
                    load()
                    count += 1
                except Exception:  # noqa: BLE001 - rclpy will report it when it needs the type
                    pass
    return count


def import_script(script: str) -> None:
    """Run ``script`` under another name than ``__main__``: its imports happen, nothing starts
    (our entry scripts call ``main`` only under ``if __name__ == '__main__'``)."""
    runpy.run_path(script, run_name='__glory_standby__')


def release_sigint() -> None:
    """Unblock SIGINT unless the script is a Glory node, whose run_node does it once its
    handler is in place (module docstring)."""
    if 'glory_common.node' not in sys.modules:
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


def stand_by(script: str) -> bool:
    """Import what ``script`` imports, then wait for ``go`` on stdin; False at end of file."""
    import_script(script)
    warm_message_types()
    inspect.getmodule(sys._getframe())  # fills inspect's module cache (rclpy's logger uses it)
    try:
        line = sys.stdin.readline()
    except KeyboardInterrupt:  # a Ctrl-C meant for the graph: a spare just leaves
        return False
    devnull = os.open(os.devnull, os.O_RDONLY)  # the node gets what a cold start gets
    os.dup2(devnull, 0)
    os.close(devnull)
    return line.strip() == GO


def main(argv: list[str] | None = None) -> None:
    args = list(sys.argv[1:] if argv is None else argv)
    if len(args) < 2:
        raise SystemExit('usage: python -m glory_bringup.named NAME SCRIPT [ARG...]')
    name, script, *rest = args
    parent = os.environ.pop(SUPERVISOR_PID_ENV, None)
    standby = os.environ.pop(STANDBY_ENV, '') == '1'
    sched = os.environ.pop(SCHED_ENV, '')
    if sched and SchedClass.from_env(sched) == SchedClass():
        sched = ''  # the default class: nothing to apply, nothing to say
    die_with_parent(int(parent) if parent and parent.isdigit() else None)
    set_process_name(name)
    if sched and not standby:
        print(f'{name}: {apply(SchedClass.from_env(sched))}', file=sys.stderr, flush=True)
    sys.argv = [script, *rest]
    sys.path[0] = str(Path(script).resolve().parent)  # as `python SCRIPT` sets it
    if standby:
        if not stand_by(script):
            return
        if sched:  # a spare imports at the runner's own priority, not against the nodes
            print(f'{name}: {apply(SchedClass.from_env(sched))}', file=sys.stderr, flush=True)
    else:
        import_script(script)
    release_sigint()
    try:
        runpy.run_path(script, run_name='__main__')
    finally:
        # the script is done: a SIGINT from now on (the runner stopping the graph while this
        # process exits) must not replace its exit code by 'killed by SIGINT': Python puts the
        # default action back while it finalizes, and its other threads (DDS) take signals
        # too, so ignored for the whole process (an ignored one is left ignored then)
        signal.signal(signal.SIGINT, signal.SIG_IGN)


if __name__ == '__main__':
    main()
