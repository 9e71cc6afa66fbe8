"""The `slow` mark, enforced: a test that starts processes and is not marked slow fails.

`make test-fast` (``pytest -m 'not slow'``) is the inner loop; it stays fast only if every test
that starts a process carries ``@pytest.mark.slow``. This plugin (registered by the root
``conftest.py``) makes that a rule the suite checks on itself:

- a test that asks for the ``start_node`` fixture (directly or through another fixture) and is
  not marked slow fails at setup, before anything starts;
- any other process start during a test that is not marked slow (``subprocess``, ``os.fork``,
  ``os.posix_spawn``, ``os.system``, ``os.exec*``; seen through Python's audit hooks, so
  multiprocessing and library code count too) fails that test at teardown, naming the first
  command.

The check covers the test's setup, call and teardown, so a module-scoped fixture that starts a
graph for unmarked tests is caught by the first of them.
"""

from __future__ import annotations

from collections.abc import Generator
import sys
import threading
from typing import Any

import pytest

SPAWN_EVENTS = frozenset(
    {
        'subprocess.Popen',
        'os.fork',
        'os.forkpty',
        'os.posix_spawn',
        'os.spawn',
        'os.system',
        'os.exec',
    }
)
PROCESS_FIXTURES = ('start_node',)
HINT = 'mark it @pytest.mark.slow (`make test-fast` runs only tests that start no process)'


class SpawnWatch:
    """Records the process starts made while a test that is not marked slow runs."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.armed = False
        self.spawns: list[str] = []

    def audit(self, event: str, args: tuple[Any, ...]) -> None:
        """The audit hook: keep ``event`` (with its command) while armed."""
        if not self.armed or event not in SPAWN_EVENTS:
            return
        with self._lock:
            self.spawns.append(f'{event} {_command(event, args)}')

    def arm(self) -> None:
        with self._lock:
            self.armed = True
            self.spawns = []

    def disarm(self) -> list[str]:
        """Stop recording; return what was recorded since ``arm``."""
        with self._lock:
            self.armed = False
            spawns, self.spawns = self.spawns, []
            return spawns


def _command(event: str, args: tuple[Any, ...]) -> str:
    if event in ('subprocess.Popen', 'os.posix_spawn', 'os.spawn', 'os.exec') and len(args) > 1:
        argv = args[1]
        if isinstance(argv, (list, tuple)):
            return ' '.join(str(a) for a in argv)[:200]
        return str(argv)[:200]
    if event == 'os.system' and args:
        command = args[0]
        return (command.decode() if isinstance(command, bytes) else str(command))[:200]
    return ''


WATCH = SpawnWatch()
sys.addaudithook(WATCH.audit)


def is_slow(item: pytest.Item) -> bool:
    """True when ``item`` carries the `slow` mark (on the function, class or module)."""
    return item.get_closest_marker('slow') is not None


@pytest.hookimpl(tryfirst=True)
def pytest_runtest_setup(item: pytest.Item) -> None:
    if is_slow(item):
        WATCH.disarm()
        return
    used = [f for f in PROCESS_FIXTURES if f in getattr(item, 'fixturenames', ())]
    if used:
        pytest.fail(f'{item.nodeid}: uses the {used[0]} fixture but is not marked slow: {HINT}')
    WATCH.arm()


@pytest.hookimpl(wrapper=True, trylast=True)
def pytest_runtest_teardown(item: pytest.Item) -> Generator[None, None, None]:
    try:
        result = yield
    finally:
        spawns = WATCH.disarm()
    if spawns and not is_slow(item):
        more = f' (and {len(spawns) - 1} more)' if len(spawns) > 1 else ''
        pytest.fail(
            f'{item.nodeid}: started a process ({spawns[0]}){more} but is not marked slow: {HINT}',
            pytrace=False,
        )
    return result
