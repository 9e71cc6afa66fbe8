"""Process supervision for the graph runner: start, prefix logs, watch, respawn, stop. No rclpy.

Each child runs in its own session/process group (so a terminal's Ctrl-C reaches only the
runner, which forwards it), started through ``glory_bringup.named``: it is named after its node
(``glory_tracker`` in ps/top) and gets PR_SET_PDEATHSIG, so a runner killed with SIGKILL still
takes its children down. Children get ``ROS_PYTHON_CHECK_FIELDS=1`` unless the user set it
(rclpy then refuses a message field of the wrong type or length instead of sending garbage).
A child whose command has a respawn policy is started again when it dies (delay, backoff,
limit; see profiles.Respawn); with ``standby`` (the default) the runner keeps a spare process
of it that has done its imports and waits (glory_bringup.named), so a restart is a line on the
spare's stdin, and a new spare is started after it. Stopping is: SIGINT to every child (the
node, which stops its own helpers), wait ``sigint_grace`` s, SIGTERM to what is left, wait
``sigterm_grace`` s, SIGKILL. Every group is killed at the end, so grandchildren never survive
either; spares get end of file, then SIGKILL.

Children are started with SIGINT blocked (glory_bringup.named releases it once the script can
take it: no traceback from a node stopped while importing) and with their scheduling class
(``GLORY_SCHED``). The run's outcome names every node that failed, each with its exit and its
last line of output (the one-line error), not only the first.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Iterator, Mapping, Sequence
import contextlib
from dataclasses import dataclass, field
import os
from pathlib import Path
import signal
import subprocess
import sys
import threading
import time
from typing import IO

from .command_lines import Command
from .named import GO, STANDBY_ENV, SUPERVISOR_PID_ENV
from .scheduling import SCHED_ENV, lift_niceness, realtime_allowed

CHECK_FIELDS_ENV = 'ROS_PYTHON_CHECK_FIELDS'
RESPAWN_ENV = 'GLORY_RESPAWN'


@dataclass(frozen=True)
class SupervisorOptions:
    """Timing of the stop sequence [s] and where prefixed log lines go."""

    sigint_grace: float = 3.0
    sigterm_grace: float = 1.0
    poll_period: float = 0.05
    # s more after sigint_grace for a child still starting (SIGINT still blocked: it takes the
    # signal, or fails with its own error, once its imports and handlers are done)
    start_grace: float = 10.0


def describe_returncode(code: int | None) -> str:
    """'exit code 3' / 'killed by signal SIGKILL (9)' / 'still running'."""
    if code is None:
        return 'still running'
    if code < 0:
        try:
            name = signal.Signals(-code).name
        except ValueError:
            name = f'signal {-code}'
        return f'killed by signal {name} ({-code})'
    return f'exit code {code}'


def process_name(node_name: str) -> str:
    """The name a node's process shows in ps/top: ``glory_<node>`` (``glory_tracker``)."""
    return node_name if node_name.startswith('glory_') else f'glory_{node_name}'


@contextlib.contextmanager
def sigint_blocked() -> Iterator[None]:
    """SIGINT blocked in this thread meanwhile: a child forked now starts with it blocked."""
    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def launchable(command: Command) -> bool:
    """A Python entry script, started through the naming launcher (glory_bringup.named)."""
    argv = command.argv
    return len(argv) >= 2 and argv[1].endswith('.py') and 'python' in Path(argv[0]).name


def launch_argv(command: Command) -> list[str]:
    """The argv that runs ``command`` through the naming launcher (python commands only)."""
    argv = list(command.argv)
    if launchable(command):
        return [argv[0], '-m', 'glory_bringup.named', process_name(command.name), *argv[1:]]
    return argv


class Child:
    """A started node process; its output is read line by line and prefixed with its name.

    ``restarts``: how many times this node was started before (GLORY_RESPAWN in its
    environment); ``streak``: of those, how many in a row without a healthy run (the respawn
    delay and limit count these). ``standby``: a spare that waits for :meth:`activate`.
    """

    def __init__(
        self,
        command: Command,
        base_env: Mapping[str, str],
        out: IO[str],
        lock: threading.Lock,
        width: int,
        restarts: int = 0,
        streak: int = 0,
        standby: bool = False,
    ) -> None:
        self.command = command
        self.name = command.name
        self.restarts = restarts
        self.streak = streak
        self.standby = standby
        self.respawn_at: float | None = None  # monotonic time of a pending restart
        env = dict(base_env)
        env.update(command.env)
        env.setdefault('PYTHONUNBUFFERED', '1')
        env[SUPERVISOR_PID_ENV] = str(os.getpid())
        if restarts:
            env[RESPAWN_ENV] = str(restarts)
        if standby:
            env[STANDBY_ENV] = '1'
        env[SCHED_ENV] = command.scheduling.to_env(realtime_allowed(env))
        self.started_at = time.monotonic()
        with sigint_blocked():  # released by glory_bringup.named / run_node (module docstring)
            self.popen = subprocess.Popen(
                launch_argv(command),
                env=env,
                stdin=subprocess.PIPE if standby else subprocess.DEVNULL,
                stdout=subprocess.PIPE,
                stderr=subprocess.STDOUT,
                start_new_session=True,  # setsid; the launcher sets PR_SET_PDEATHSIG
            )
        self.pid = self.popen.pid
        self.last_lines: deque[str] = deque(maxlen=8)  # its newest non-empty output lines
        self.ended_on_its_own = False  # exited before the runner stopped it
        self.stop_reason = ''
        self._out = out
        self._lock = lock
        self._prefix = f'[{self.name}]'.ljust(width + 2) + ' '
        self._reader = threading.Thread(target=self._pump, name=f'log-{self.name}', daemon=True)

    def activate(self, streak: int) -> bool:
        """Tell a standby to start its node now; False if it has ended (or will not listen)."""
        assert self.popen.stdin is not None
        self.streak = streak
        self.standby = False
        self.started_at = time.monotonic()
        try:
            self.popen.stdin.write(GO.encode() + b'\n')
            self.popen.stdin.close()
        except (BrokenPipeError, ValueError):
            return False
        return self.poll() is None

    def dismiss(self) -> None:
        """End a standby (end of file on its stdin; SIGKILL of its group in stop_all)."""
        if self.popen.stdin is not None:
            with contextlib.suppress(OSError, ValueError):
                self.popen.stdin.close()

    def start_log(self) -> None:
        """Start copying the child's output (after every child is forked)."""
        self._reader.start()

    def _pump(self) -> None:
        assert self.popen.stdout is not None
        for raw in iter(self.popen.stdout.readline, b''):
            line = raw.decode(errors='replace').rstrip('\n')
            if line.strip():
                self.last_lines.append(line.strip())
            with self._lock:
                self._out.write(self._prefix + line + '\n')
                self._out.flush()
        self.popen.stdout.close()

    def poll(self) -> int | None:
        return self.popen.poll()

    def signal_group(self, sig: int) -> bool:
        """Send ``sig`` to the child's process group; False when the group is gone."""
        try:
            os.killpg(self.pid, sig)
            return True
        except (ProcessLookupError, PermissionError):
            return False

    def signal_leader(self, sig: int) -> bool:
        """Send ``sig`` to the child process itself; False when it is gone."""
        try:
            os.kill(self.pid, sig)
            return True
        except (ProcessLookupError, PermissionError):
            return False

    def group_alive(self) -> bool:
        return self.signal_group(0)

    def starting(self) -> bool:
        """Still starting: SIGINT blocked in its main thread (glory_bringup.named releases it
        once the script can take it); False once it can, or when it is gone."""
        try:
            status = Path(f'/proc/{self.pid}/status').read_text()
        except OSError:
            return False
        for line in status.splitlines():
            if line.startswith('SigBlk:'):
                return bool(int(line.split()[1], 16) & (1 << (signal.SIGINT - 1)))
        return False

    def join_log(self, timeout: float = 1.0) -> None:
        if self._reader.is_alive():
            self._reader.join(timeout)

    def why(self) -> str:
        """Why it failed: its one-line error (``SCRIPT.py: ...``, run_node's) among its last
        lines of output, else the last line that is not a DDS library's log; shortened."""
        lines = list(self.last_lines)
        errors = [ln for ln in lines if ln.partition(': ')[0].endswith('.py')]
        plain = [ln for ln in lines if '\x1b[' not in ln and 'RTPS_' not in ln]
        line = (errors or plain or lines or [''])[-1]
        head, sep, rest = line.partition(': ')
        if sep and head.startswith('/') and head.endswith('.py'):
            line = f'{Path(head).name}: {rest}'  # the script's path as its name
        return line if len(line) <= 300 else line[:297] + '...'


@dataclass
class RunOutcome:
    """How a supervised run ended."""

    exit_code: int
    reason: str
    culprit: str | None = None
    results: dict[str, str] | None = None
    failed: dict[str, str] = field(default_factory=dict)  # node -> how it failed and why

    def closing_line(self) -> str:
        """The runner's last line: the reason, and every node that failed with its why."""
        if not self.failed:
            return self.reason
        parts = [f'{name}: {why}' for name, why in self.failed.items()]
        n = len(parts)
        return f'{self.reason}; {n} node{"s" if n > 1 else ""} failed: ' + '; '.join(parts)


class Supervisor:
    """Runs a list of commands until one exits (by its policy) or a stop is requested."""

    def __init__(
        self,
        commands: Sequence[Command],
        options: SupervisorOptions | None = None,
        env: Mapping[str, str] | None = None,
        out: IO[str] | None = None,
        err: Callable[[str], None] | None = None,
    ) -> None:
        self.commands = list(commands)
        self.options = options or SupervisorOptions()
        self.env = dict(os.environ if env is None else env)
        self.env.setdefault(CHECK_FIELDS_ENV, '1')
        self.out = out or sys.stdout
        self.err = err or (lambda text: print(text, file=sys.stderr, flush=True))
        self.children: list[Child] = []
        self.standbys: dict[str, Child] = {}  # node name -> its spare for the next respawn
        self._lock = threading.Lock()
        self._stop_signal: int | None = None
        self._signals_seen = 0
        self._finished: set[str] = set()
        self._dismissed: list[Child] = []  # spares no longer needed, ended in stop_all
        self._width = max((len(c.name) for c in self.commands), default=4)

    def request_stop(self, signum: int) -> None:
        """Signal-handler entry: the first call stops gracefully, a third one kills now."""
        self._stop_signal = signum
        self._signals_seen += 1

    def _child(self, command: Command, **kwargs: int | bool) -> Child:
        """Start a process of ``command`` (Child's keyword arguments) and copy its output."""
        child = Child(command, self.env, self.out, self._lock, self._width, **kwargs)
        child.start_log()
        return child

    def start(self) -> None:
        for command in self.commands:
            child = self._child(command)
            self.children.append(child)
            self.err(f'bringup: started {child.name} (pid {child.pid}): {" ".join(command.argv)}')
        for child in list(self.children):
            self._start_standby(child)

    def _start_standby(self, current: Child) -> None:
        """A spare for the next restart of ``current``'s node, if its policy wants one."""
        policy = current.command.respawn
        if policy is None or not policy.standby or policy.limit < 1:
            return
        if not launchable(current.command):
            return
        spare = self._child(current.command, restarts=current.restarts + 1, standby=True)
        self.standbys[current.name] = spare
        self.err(
            f'bringup: spare of {current.name} started (pid {spare.pid}), for its next respawn'
        )

    def child(self, name: str) -> Child:
        """The current process of node ``name`` (after a respawn: the new one)."""
        return next(c for c in self.children if c.name == name)

    def run(self) -> RunOutcome:
        """Start everything, watch, and stop everything. Always returns after a full stop."""
        try:
            self.start()
            outcome = self._watch()
        except BaseException:
            self.stop_all()
            raise
        results = self.stop_all()
        outcome.results = results
        outcome.failed = self.failures()
        return outcome

    def failures(self) -> dict[str, str]:
        """Every node that failed (after stop_all): exited non-zero on its own, before or during
        the stop (not by the runner's signals), with its exit and its last output line."""
        ours = {-signal.SIGINT, -signal.SIGTERM, -signal.SIGKILL}
        out = {}
        for child in self.children:
            code = child.poll()
            if code is None or code == 0 or (code in ours and not child.ended_on_its_own):
                continue
            why = child.why()
            out[child.name] = describe_returncode(code) + (f' ({why})' if why else '')
        return out

    def _watch(self) -> RunOutcome:
        while True:
            outcome = self.poll()
            if outcome is not None:
                return outcome
            time.sleep(self.options.poll_period)

    def poll(self) -> RunOutcome | None:
        """One look at every child: respawn what is due; a RunOutcome when the graph must stop.

        Call it from the thread that started the children (their PR_SET_PDEATHSIG follows
        that thread).
        """
        if self._stop_signal is not None:
            name = signal.Signals(self._stop_signal).name
            return RunOutcome(0, f'stopped by {name}')
        running = 0
        now = time.monotonic()
        for i, child in enumerate(self.children):
            if child.name in self._finished:
                continue
            if child.respawn_at is not None:
                running += 1
                if now >= child.respawn_at:
                    self.children[i] = self._respawn(child)
                continue
            code = child.poll()
            if code is None:
                running += 1
                continue
            how = describe_returncode(code)
            child.ended_on_its_own = True
            policy = child.command.respawn
            if policy is not None and now - child.started_at >= policy.reset_after:
                child.streak = 0  # it ran long enough: this death is a first one again
            if policy is not None and child.streak < policy.limit:
                delay = policy.delay_before(child.streak + 1)
                child.respawn_at = now + delay
                running += 1
                self.err(
                    f'bringup: {child.name} (pid {child.pid}) ended: {how}; respawn '
                    f'{child.streak + 1} of {policy.limit} in {delay:g} s'
                )
                continue
            self._finished.add(child.name)
            if child.name in self.standbys:
                spare = self.standbys.pop(child.name)
                spare.dismiss()
                self._dismissed.append(spare)
            if policy is not None:
                how += f' after {child.streak} respawns (the limit)'
            if child.command.on_exit == 'ignore':
                self.err(f'bringup: {child.name} (pid {child.pid}) ended: {how}; ignored')
                continue
            if child.command.on_exit == 'shutdown' and code == 0:
                return RunOutcome(0, f'{child.name} finished (exit code 0); shutting down')
            return RunOutcome(
                1, f'node {child.name!r} (pid {child.pid}) died: {how}', culprit=child.name
            )
        if running == 0:
            return RunOutcome(0, 'every node ended')
        return None

    def _respawn(self, old: Child) -> Child:
        if old.group_alive():  # whatever it left behind in its group
            old.signal_group(signal.SIGKILL)
        streak = old.streak + 1
        spare = self.standbys.pop(old.name, None)
        if spare is not None and spare.activate(streak):
            child, how = spare, 'standby'
        else:
            if spare is not None:
                self.err(
                    f'bringup: the standby of {old.name} (pid {spare.pid}) ended: '
                    f'{describe_returncode(spare.poll())}; starting it cold'
                )
                self._dismissed.append(spare)
            child = self._child(old.command, restarts=old.restarts + 1, streak=streak)
            how = 'cold'
        self.err(
            f'bringup: respawned {child.name} (pid {child.pid}, restart {child.restarts}, {how})'
        )
        old.join_log(0.2)
        self._start_standby(child)
        return child

    def stop_all(self) -> dict[str, str]:
        """SIGINT, then SIGTERM, then SIGKILL to every process group; returns how each ended."""
        opts = self.options
        self._dismissed.extend(self.standbys.values())
        self.standbys.clear()
        for spare in self._dismissed:
            spare.dismiss()  # end of file: a waiting spare exits; SIGKILL below if it does not
        live = [c for c in self.children if c.poll() is None]
        base = os.nice(0)
        for child in live:
            lift_niceness(child.pid, base)  # a display node's shutdown is not starved
        for child in live:
            # the node itself, not its group: a node stops its own helpers (the planner's
            # stop-sequence worker), and one of them still starting would print a traceback
            child.signal_leader(signal.SIGINT)
        self._wait(live, opts.sigint_grace, opts.start_grace)
        live = [c for c in live if c.poll() is None]
        for child in live:
            child.stop_reason = 'needed SIGTERM'
            self.err(f'bringup: {child.name} ignored SIGINT for {opts.sigint_grace} s; SIGTERM')
            child.signal_group(signal.SIGTERM)
        self._wait(live, opts.sigterm_grace)
        for child in self.children:
            if child.poll() is None:
                child.stop_reason = 'needed SIGKILL'
                self.err(f'bringup: {child.name} ignored SIGTERM; SIGKILL')
            # Leaders and whatever they left behind in their groups.
            if child.group_alive():
                child.signal_group(signal.SIGKILL)
        for spare in self._dismissed:
            if spare.group_alive():
                spare.signal_group(signal.SIGKILL)
            with contextlib.suppress(subprocess.TimeoutExpired):
                spare.popen.wait(2.0)
            spare.join_log(1.0)
        results = {}
        for child in self.children:
            with contextlib.suppress(subprocess.TimeoutExpired):
                child.popen.wait(2.0)
            child.join_log(1.0)
            results[child.name] = describe_returncode(child.poll()) + (
                f' ({child.stop_reason})' if child.stop_reason else ''
            )
        return results

    def _wait(self, children: Sequence[Child], timeout: float, start_grace: float = 0.0) -> None:
        """Until every child ended or ``timeout`` s; a child still starting (it takes the signal
        once it can: no traceback) gets ``timeout`` from then, within ``start_grace`` s more."""
        t0 = time.monotonic()
        end = t0 + timeout + start_grace
        # a child starting when the signal came gets ``timeout`` from when it can take it
        until = {c.pid: t0 + timeout for c in children}
        starting = {c.pid for c in children if start_grace > 0 and c.starting()}
        while True:
            if self._signals_seen >= 3:  # impatient user: skip the grace period
                return
            live = [c for c in children if c.poll() is None]
            if not live:
                return
            now = time.monotonic()
            for c in live:
                if c.pid in starting and not c.starting():
                    starting.discard(c.pid)
                    until[c.pid] = max(until[c.pid], now + timeout)
            waiting = [c for c in live if c.pid in starting or now < until[c.pid]]
            if not waiting or now >= end:
                return
            time.sleep(0.02)
