"""Test harness for Glory: real node processes in an isolated DDS domain.

Fixtures (registered by the repository's root ``conftest.py``):

- ``ros_env``: environment for child processes with a ROS_DOMAIN_ID that no other test on
  this machine holds (an exclusive file lock per domain), discovery limited to localhost.
- ``start_node``: start an entry script as a real process; every process is stopped at
  teardown (SIGINT, then SIGKILL of its whole process group), its log printed on failure.
- ``ros_node``: an rclpy node in the test process on the same domain, spun in a thread.

Helpers: ``wait_for(predicate, timeout)``, ``Collector`` (subscribe and keep messages);
for benches that start nodes without pytest: ``DomainLease``, ``node_env``, ``launch``,
``RosNode``.
Hosts on one machine (network namespaces with their own /dev/shm, for the DDS isolation and
two-host tests): ``glory_testing.netns``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
import contextlib
import os
from pathlib import Path
import queue
import signal
import subprocess
import sys
import threading
import time
from typing import Any

from glory_common.dds import apply_dds_profile
import pytest

from .lease import FileLease

REPO_ROOT = Path(__file__).resolve().parents[2]
SRC = REPO_ROOT / 'glory_ws' / 'src'
LOCK_DIR = Path(os.environ.get('GLORY_TEST_LOCK_DIR', '/tmp/glory_test_domains'))
# Fast DDS computes ports from the domain id; ids above 232 overflow the port range.
DOMAIN_RANGE = range(20, 230)

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('RCUTILS_COLORIZED_OUTPUT', '0')
# the test process's own participant as the nodes' (it is often there first: fast announcements
# on the older participant is what makes a newly started node match within ~0.1 s)
apply_dds_profile()


def script_path(package: str, name: str) -> Path:
    """Path of ``glory_ws/src/<package>/scripts/<name>``."""
    path = SRC / package / 'scripts' / name
    if not path.exists():
        raise FileNotFoundError(f'no entry script {path}')
    return path


def wait_for(predicate: Callable[[], Any], timeout: float = 10.0, period: float = 0.02) -> Any:
    """Poll ``predicate`` until it returns a truthy value; return it, or raise on timeout."""
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            raise TimeoutError(f'condition not met within {timeout} s: {predicate}')
        time.sleep(period)


class DomainLease(FileLease):
    """An exclusive ROS_DOMAIN_ID on this machine, held by a file lock until released."""

    def __init__(self) -> None:
        super().__init__(LOCK_DIR, DOMAIN_RANGE, 'ROS domain id')
        self.domain_id = self.number


def domain_for_bench() -> tuple[int, DomainLease | None]:
    """A bench's DDS domain: ROS_DOMAIN_ID from the environment when set (no lease), else one
    leased as the tests do; the caller releases the lease (None: nothing to release)."""
    if 'ROS_DOMAIN_ID' in os.environ:
        return int(os.environ['ROS_DOMAIN_ID']), None
    lease = DomainLease()
    return lease.domain_id, lease


class NodeProcess:
    """A node entry script running as a child process with its log in a file."""

    def __init__(self, name: str, popen: subprocess.Popen, log_path: Path) -> None:
        self.name = name
        self.popen = popen
        self.log_path = log_path

    @property
    def pid(self) -> int:
        return self.popen.pid

    def alive(self) -> bool:
        return self.popen.poll() is None

    def log(self) -> str:
        try:
            return self.log_path.read_text(errors='replace')
        except FileNotFoundError:
            return ''

    def wait_log(self, text: str, timeout: float = 15.0) -> None:
        """Wait until ``text`` appears in the process log."""
        try:
            wait_for(lambda: text in self.log() or not self.alive(), timeout)
        except TimeoutError:
            raise TimeoutError(f'{self.name}: {text!r} not logged within {timeout} s') from None
        if text not in self.log():
            raise AssertionError(f'{self.name} exited ({self.popen.returncode}) before {text!r}')

    def signal(self, sig: int) -> None:
        if self.alive():
            self.popen.send_signal(sig)

    def assert_clean_sigint(self, bad: tuple[str, ...], timeout: float = 30.0) -> None:
        """SIGINT, wait for the exit; assert exit code 0 and none of ``bad`` in the log."""
        self.signal(signal.SIGINT)
        wait_for(lambda: not self.alive(), timeout)
        log = self.log()
        assert self.popen.returncode == 0, f'{self.name}: exit {self.popen.returncode}\n{log}'
        assert not [b for b in bad if b in log], f'{self.name}:\n{log}'

    def stop(self, timeout: float = 5.0) -> int | None:
        """SIGINT, wait, then SIGKILL the process group. Returns the exit code."""
        if self.alive():
            self.popen.send_signal(signal.SIGINT)
            try:
                self.popen.wait(timeout)
            except subprocess.TimeoutExpired:
                pass
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(self.popen.pid, signal.SIGKILL)
        with contextlib.suppress(subprocess.TimeoutExpired):
            self.popen.wait(5.0)
        return self.popen.returncode


def _param_args(params: dict[str, Any] | None) -> list[str]:
    args: list[str] = []
    for key, value in (params or {}).items():
        if isinstance(value, bool):
            text = 'true' if value else 'false'
        elif isinstance(value, (list, tuple)):
            text = '[' + ','.join(_scalar(v) for v in value) + ']'
        else:
            text = _scalar(value)
        args += ['-p', f'{key}:={text}']
    return args


def _scalar(value: Any) -> str:
    if isinstance(value, str):
        return f"'{value}'" if value == '' else value
    return repr(value) if isinstance(value, float) else str(value)


@pytest.fixture
def ros_env(tmp_path: Path) -> Iterator[dict[str, str]]:
    """Environment for child processes, on an exclusive DDS domain, localhost only, with a
    HOME of their own: files the nodes keep under ``~`` (the simulated radio key, the
    bridge's counter file, the emulator's EEPROM, ROS logs) are per test, so that tests
    running at the same time (``make test`` runs them on several workers) share nothing."""
    lease = DomainLease()
    try:
        yield node_env(lease.domain_id, tmp_path / 'home')
    finally:
        lease.release()


def node_env(domain_id: int, home: Path) -> dict[str, str]:
    """The environment of a child node process: this one's, on ``domain_id``, localhost only,
    unbuffered, with ``home`` (created) as its HOME (see ``ros_env``)."""
    env = dict(os.environ)
    home.mkdir(parents=True, exist_ok=True)
    env.update(
        ROS_DOMAIN_ID=str(domain_id),
        ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
        PYTHONUNBUFFERED='1',
        RCUTILS_COLORIZED_OUTPUT='0',
        HOME=str(home),
    )
    # matplotlib's font cache takes seconds to build: keep the user's
    env.setdefault('MPLCONFIGDIR', str(Path(os.path.expanduser('~')) / '.config' / 'matplotlib'))
    for var in ('XDG_CACHE_HOME', 'XDG_CONFIG_HOME', 'XDG_DATA_HOME', 'ROS_HOME', 'ROS_LOG_DIR'):
        env.pop(var, None)
    return env


def launch(
    script: str | Path,
    *args: str,
    env: dict[str, str],
    log_path: Path,
    params: dict[str, Any] | None = None,
    ros_args: list[str] | None = None,
    name: str | None = None,
) -> NodeProcess:
    """Start an entry script as a process of its own session, its output in ``log_path``;
    ``ros_args`` (params files) before the ``params`` (-p), as in ROS. The caller stops it
    (``NodeProcess.stop``); the ``start_node`` fixture does so at teardown."""
    script = Path(script)
    cmd = [sys.executable, str(script), *args]
    extra = list(ros_args or []) + _param_args(params)
    if extra:
        cmd += ['--ros-args', *extra]
    with open(log_path, 'wb') as log:
        popen = subprocess.Popen(
            cmd,
            env=env,
            stdin=subprocess.DEVNULL,
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
    return NodeProcess(name or script.stem, popen, log_path)


@pytest.fixture
def start_node(
    ros_env: dict[str, str], tmp_path: Path, request: pytest.FixtureRequest
) -> Iterator[Callable[..., NodeProcess]]:
    """Factory: ``start_node(script, *args, params=None, name=None, ros_args=None)``."""
    procs: list[NodeProcess] = []

    def _start(
        script: str | Path,
        *args: str,
        params: dict[str, Any] | None = None,
        name: str | None = None,
        ros_args: list[str] | None = None,
        env: dict[str, str] | None = None,
    ) -> NodeProcess:
        label = name or Path(script).stem
        proc = launch(
            script,
            *args,
            env={**ros_env, **(env or {})},
            log_path=tmp_path / f'{label}-{len(procs)}.log',
            params=params,
            ros_args=ros_args,
            name=label,
        )
        procs.append(proc)
        return proc

    try:
        yield _start
    finally:
        failed = getattr(request.node, 'rep_call', None)
        for proc in reversed(procs):
            proc.stop()
        if failed is not None and failed.failed:
            for proc in procs:
                print(f'----- log of {proc.name} (exit {proc.popen.returncode}) -----')
                print(proc.log()[-6000:])


class RosNode:
    """An rclpy node of the test process, in its own context, spun in a thread."""

    def __init__(self, domain_id: int, name: str = 'glory_test') -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._stop = threading.Event()
        self._calls: queue.SimpleQueue = queue.SimpleQueue()
        self._wake = self.node.create_guard_condition(lambda: None)
        self.spin_errors: list[BaseException] = []
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        from rclpy.exceptions import InvalidHandle

        while not self._stop.is_set() and self.context.ok():
            self._run_calls()
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except InvalidHandle as exc:
                # An entity of this node destroyed by another thread while the executor puts
                # it in its wait set (rclpy issue 1284, e.g. send_goal's publisher): the
                # node's lists no longer hold it, so the next turn waits without it.
                self.spin_errors.append(exc)

    def _run_calls(self) -> None:
        while True:
            try:
                fn, done, out = self._calls.get_nowait()
            except queue.Empty:
                return
            try:
                out['value'] = fn()
            except BaseException as exc:  # re-raised in the calling thread
                out['error'] = exc
            done.set()

    def call(self, fn: Callable[[], Any], timeout: float = 10.0) -> Any:
        """Run ``fn`` in the spin thread, between two turns of the executor; return its result.

        For rclpy calls that are not safe against a concurrent executor: Jazzy's
        ``ActionClient.send_goal_async`` (and ``get_result_async``, ``cancel_goal_async``)
        register the request only after sending it, so a response taken by the spin thread in
        between is dropped as 'unexpected' and the future never completes.
        """
        if threading.current_thread() is self._thread:
            return fn()
        done, out = threading.Event(), {}
        self._calls.put((fn, done, out))
        self._wake.trigger()
        if not done.wait(timeout):
            raise TimeoutError(f'the spin thread did not run {fn} within {timeout} s')
        if 'error' in out:
            raise out['error']
        return out['value']

    def collect(self, msg_type: type, topic: str, qos: Any = 10, raw: bool = False) -> Collector:
        """Subscribe to ``topic`` and keep every message."""
        return Collector(self.node, msg_type, topic, qos, raw)

    def close(self) -> None:
        import rclpy

        self._stop.set()
        self._thread.join(5.0)
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


class Collector:
    """Keeps every message received on a topic, thread-safe, with when it arrived (monotonic s,
    ``_stamps``) and when its publisher wrote it (``source_stamps``: the DDS sample's source
    timestamp, system clock s; a publisher's own schedule, whatever delays the delivery)."""

    def __init__(self, node: Any, msg_type: type, topic: str, qos: Any, raw: bool) -> None:
        self._lock = threading.Lock()
        self._messages: list[Any] = []
        self._stamps: list[float] = []
        self._source: list[float] = []
        self.subscription = node.create_subscription(msg_type, topic, self._cb, qos, raw=raw)

    def _cb(self, msg: Any, info: Any) -> None:
        with self._lock:
            self._messages.append(msg)
            self._stamps.append(time.monotonic())
            self._source.append(info['source_timestamp'] * 1e-9)

    @property
    def source_stamps(self) -> list[float]:
        """When each message was written by its publisher (s, system clock)."""
        with self._lock:
            return list(self._source)

    @property
    def messages(self) -> list[Any]:
        with self._lock:
            return list(self._messages)

    def __len__(self) -> int:
        with self._lock:
            return len(self._messages)

    def wait(self, count: int = 1, timeout: float = 15.0) -> list[Any]:
        """Wait until at least ``count`` messages arrived; return them all."""
        try:
            wait_for(lambda: len(self) >= count, timeout)
        except TimeoutError:
            raise TimeoutError(
                f'{len(self)} of {count} messages on {self.subscription.topic_name} '
                f'within {timeout} s'
            ) from None
        return self.messages

    def clear(self) -> None:
        with self._lock:
            self._messages.clear()
            self._stamps.clear()
            self._source.clear()


@pytest.fixture
def ros_node(ros_env: dict[str, str]) -> Iterator[RosNode]:
    """An rclpy node in the test process, on the same DDS domain as ``start_node``."""
    node = RosNode(int(ros_env['ROS_DOMAIN_ID']))
    try:
        yield node
    finally:
        node.close()


@pytest.hookimpl(tryfirst=True, hookwrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo) -> Iterator[None]:
    outcome = yield
    rep = outcome.get_result()
    setattr(item, 'rep_' + rep.when, rep)
