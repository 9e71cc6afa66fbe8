"""Issue 26: ``bringup.py arena-real``, the `real` profile for N robots, without a camera.

Each robot K has its own radio bridge on its own port (``${ports}/robotK``) with its own key
(``~/.config/glory/radio_robotK.key``) and counter file. Asserted through the runner:

1. no key provisioned: the graph ends (exit 1) and its closing line names every robot's bridge
   with the key file it wants; the planners stop cleanly; no traceback;
2. a key per robot and a real pseudo-terminal per robot as its port (the test holds the master
   end, as a transmitter would be): every robot's port carries authenticated frames, each
   authenticated by its own robot's key and by no other's (a frame of robot 1's bridge does not
   move robot 2), and each bridge keeps its own counter file. The camera is missing throughout
   (the tracker is respawned and says why); Ctrl-C stops the graph.
"""

from __future__ import annotations

import os
from pathlib import Path
import pty
import secrets
import select
import signal
import time

from glory_radio.keys import load_key_file
from glory_radio.protocol_v2 import StreamDecoderV2, tag_ok
from glory_testing import wait_for
import pytest

pytestmark = pytest.mark.slow

BRINGUP = Path(__file__).parents[1] / 'scripts' / 'bringup.py'
ROBOTS = ('robot1', 'robot2')
BAD = ('Traceback', 'Fatal Python error', 'KeyboardInterrupt', 'Exception ignored')


def _key_path(home: Path, robot: str) -> Path:
    return home / '.config' / 'glory' / f'radio_{robot}.key'


@pytest.mark.skipif(Path('/dev/video0').exists(), reason='a camera is connected')
def test_without_keys_every_robot_s_bridge_is_named_with_its_key(start_node, ros_env):
    home = Path(ros_env['HOME'])
    runner = start_node(BRINGUP, 'arena-real', '--set', 'robots=2', name='arena-real')
    wait_for(lambda: not runner.alive(), 120, 0.1)
    log = runner.log()
    assert runner.popen.returncode == 1, log
    assert not [ln for ln in log.splitlines() if any(b in ln for b in BAD)], log
    last = log.strip().splitlines()[-1]
    for robot in ROBOTS:
        assert f'{robot}.radio_bridge: exit code 2 (radio_bridge_node.py: key_file ' in last, last
        assert str(_key_path(home, robot)) in last, last
        assert f'bringup: {robot}.planner: exit code 0' in log, log


@pytest.mark.skipif(Path('/dev/video0').exists(), reason='a camera is connected')
def test_each_robot_s_port_carries_frames_of_its_own_key_only(start_node, ros_env, tmp_path):
    home = Path(ros_env['HOME'])
    ports = tmp_path / 'ports'
    ports.mkdir()
    masters: dict[str, int] = {}
    keep: list[int] = []
    for robot in ROBOTS:
        path = _key_path(home, robot)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(secrets.token_hex(16) + '\n')
        path.chmod(0o600)
        master, slave = pty.openpty()
        (ports / robot).symlink_to(os.ttyname(slave))
        masters[robot] = master
        keep.append(slave)
    keys = {r: load_key_file(_key_path(home, r)) for r in ROBOTS}
    runner = start_node(
        BRINGUP,
        'arena-real',
        '--set',
        'robots=2',
        '--set',
        f'ports={ports}',
        name='arena-real-ports',
    )
    data = {r: b'' for r in ROBOTS}

    def read() -> None:
        ready, _, _ = select.select(list(masters.values()), [], [], 0.1)
        for robot, fd in masters.items():
            if fd in ready:
                data[robot] += os.read(fd, 65536)

    def long_frames(robot: str) -> list:
        return [f for f in StreamDecoderV2().feed(data[robot]) if f.counter is not None]

    try:
        # a transmitter's master end is read all along (a pty's buffer would block the bridge)
        wait_for(lambda: read() or all(len(long_frames(r)) >= 10 for r in ROBOTS), 120, 0.0)
        assert runner.alive(), runner.log()
        for robot in ROBOTS:
            frames = long_frames(robot)
            by_key = {k: sum(tag_ok(keys[k], f, f.counter) for f in frames) for k in ROBOTS}
            other = next(r for r in ROBOTS if r != robot)
            assert by_key[robot] == len(frames) and by_key[other] == 0, (robot, by_key)
            counter = _key_path(home, robot).with_name(f'radio_{robot}.key.counter')
            assert counter.exists(), counter
            print(f'{robot}: {len(frames)} long frames on its port, all of its own key')
        log = runner.log()
        for robot in ROBOTS:
            assert f'radio bridge: port {ports / robot}, protocol v2 (authenticated' in log, log
        assert 'arena_tracker_node.py: camera device 0 could not be opened' in log, log
        runner.signal(signal.SIGINT)
        t0 = time.monotonic()
        while runner.alive() and time.monotonic() - t0 < 60:
            read()
    finally:
        for fd in (*masters.values(), *keep):
            os.close(fd)
    log = runner.log()
    assert runner.popen.returncode == 0, log
    assert not [ln for ln in log.splitlines() if any(b in ln for b in BAD)], log
    for robot in ROBOTS:
        assert f'bringup: {robot}.radio_bridge: exit code 0' in log, log
        assert f'bringup: {robot}.planner: exit code 0' in log, log
