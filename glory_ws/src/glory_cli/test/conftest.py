"""Fixtures of glory_cli's tests: run our `ros2` as a real process on the test's DDS domain."""

from __future__ import annotations

from collections.abc import Callable, Iterator
import contextlib
import os
from pathlib import Path
import signal
import subprocess
import sys

import pytest

FIXTURE_NODE = Path(__file__).parent / 'nodes' / 'cli_fixture_node.py'
ROS2 = [sys.executable, '-m', 'glory_cli']
TIMEOUT_S = 60.0


@pytest.fixture
def ros2(ros_env: dict[str, str]) -> Callable[..., subprocess.CompletedProcess]:
    """``ros2('topic', 'list', timeout=..., stdin=...)`` -> CompletedProcess (text, captured)."""

    def _run(
        *args: str,
        timeout: float = TIMEOUT_S,
        stdin: str | None = None,
        env: dict[str, str] | None = None,
    ) -> subprocess.CompletedProcess:
        return subprocess.run(
            [*ROS2, *args],
            env=env or ros_env,
            capture_output=True,
            text=True,
            timeout=timeout,
            input=stdin,
            stdin=None if stdin is not None else subprocess.DEVNULL,
        )

    return _run


@pytest.fixture
def spawn_ros2(ros_env: dict[str, str]) -> Iterator[Callable[..., subprocess.Popen]]:
    """``spawn_ros2('topic', 'echo', ...)`` -> Popen (text pipes); stopped at teardown."""
    procs: list[subprocess.Popen] = []

    def _spawn(*args: str) -> subprocess.Popen:
        proc = subprocess.Popen(
            [*ROS2, *args],
            env=ros_env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            stdin=subprocess.DEVNULL,
            text=True,
            start_new_session=True,
        )
        procs.append(proc)
        return proc

    try:
        yield _spawn
    finally:
        for proc in procs:
            if proc.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(proc.pid, signal.SIGKILL)
            with contextlib.suppress(subprocess.TimeoutExpired):
                proc.communicate(timeout=5)


@pytest.fixture
def fixture_node(start_node: Callable) -> object:
    """The cli_fixture node (topics, a Trigger service, an action, parameters), ready."""
    proc = start_node(FIXTURE_NODE, name='cli_fixture')
    proc.wait_log('cli_fixture ready', timeout=60)
    return proc
