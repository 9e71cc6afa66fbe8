"""Nobody on the network moves the robot (issue 29): the graph listens on loopback only.

A base station and a laptop on the lab network, as two network namespaces joined by a veth
pair (glory_testing.netns: each with its own /dev/shm; traffic only between their two
addresses; removed at the end). The base station runs ``bringup.py sim --set viewer=on`` as
the README does (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, nothing else); the laptop runs
a stock rclpy participant (testing/nodes/dds_intruder.py: Fast DDS's defaults plus a profile
of its own that scans 32 participants at the base station's address, ``ROS_STATIC_PEERS``):

- ``ss -lun`` in the base station: every UDP socket of every process is on loopback (the
  default profiles ``sim`` with the viewer and ``sim-radio``: every kind of node);
- the intruder discovers no node of the graph, reads no pose and no status, and its goals and
  motor commands match no subscriber: the ball stays where it is, the planner stays IDLE. The
  control: a participant with the stock settings started in the base station (as every Glory
  process was before: it binds 0.0.0.0) is discovered by the same intruder in the same run;
- the graph's own goal, from ``mission.py goal`` on the base station, is reached.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
import ipaddress
import json
import math
from pathlib import Path
import subprocess
import sys

from glory_testing import DomainLease, wait_for
from glory_testing.netns import (
    INTRUDER,
    PROBE,
    JsonLines,
    NetLab,
    host_env,
    python_argv,
    unavailable,
)
import pytest

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(unavailable() is not None, reason=str(unavailable())),
]

SCRIPTS = Path(__file__).resolve().parents[1] / 'scripts'
BRINGUP = SCRIPTS / 'bringup.py'
MISSION = SCRIPTS / 'mission.py'
GOAL = (0.6, -0.4)  # the README's
INTRUDER_GOAL = (1.0, 0.5)
SIM_NODES = ('glory_sim', 'glory_tracker', 'glory_planner', 'glory_markers', 'glory_viewer')
# ss shows a process's name cut to 15 characters
RADIO_NODES = ('glory_radio_bri', 'glory_mcu_emula')
INTRUDER_PROFILE = """<?xml version="1.0" encoding="UTF-8" ?>
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>scan</transport_id>
      <type>UDPv4</type>
      <maxInitialPeersRange>32</maxInitialPeersRange>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="intruder" is_default_profile="true">
    <rtps>
      <userTransports><transport_id>scan</transport_id></userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
"""
DECOY = (
    'import time, rclpy\n'
    'rclpy.init(); n = rclpy.create_node("glory_decoy"); print("up", flush=True)\n'
    'while True: rclpy.spin_once(n, timeout_sec=0.1)\n'
)


@dataclass
class Station:
    lab: NetLab
    env: dict[str, str]
    graph: subprocess.Popen
    log: Path
    probe: JsonLines
    home: Path


def _start_graph(lab: NetLab, env: dict[str, str], log: Path, *args: str) -> subprocess.Popen:
    with open(log, 'wb') as out:
        return lab.popen(
            'base', python_argv(BRINGUP, *args), env=env, stdout=out, stderr=subprocess.STDOUT
        )


@pytest.fixture(scope='module')
def station(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Station]:
    tmp = tmp_path_factory.mktemp('isolation')
    lease = DomainLease()
    lab = NetLab(['base', 'laptop'])
    try:
        env = host_env(lease.domain_id, tmp)
        log = tmp / 'bringup-sim.log'
        graph = _start_graph(lab, env, log, 'sim', '--set', 'viewer=on')
        probe_proc = lab.popen('base', python_argv(PROBE), env=env, stdout=subprocess.PIPE)
        probe = JsonLines(probe_proc.stdout)
        station = Station(lab, env, graph, log, probe, tmp)
        probe.wait(lambda: probe.last('odom') and probe.last('status'), 120, 'the graph up')
        yield station
    finally:
        lab.close()
        lease.release()


def _addr(local: str) -> str:
    return local.rsplit(':', 1)[0].strip('[]').split('%')[0]


def _not_loopback(rows: list[tuple[str, str]]) -> list[tuple[str, str]]:
    return [(a, p) for a, p in rows if not ipaddress.ip_address(_addr(a)).is_loopback]


def test_every_dds_socket_of_the_graph_is_on_loopback(station: Station):
    lab = station.lab
    rows = wait_for(
        lambda: (r := lab.listening_udp('base')) and all(n in str(r) for n in SIM_NODES) and r,
        30,
    )
    assert not _not_loopback(rows), f'{_not_loopback(rows)}\n{station.log.read_text()[-3000:]}'
    # the viewer's WebSocket server starts after its DDS participants
    viewer = wait_for(
        lambda: [
            line
            for line in lab.run('base', ['ss', '-H', '-l', '-t', '-n', '-p']).stdout.split('\n')
            if 'glory_viewer' in line
        ],
        60,
    )
    assert all(line.split()[3].startswith('127.0.0.1:') for line in viewer), viewer
    assert 'DDS listens on loopback only (127.0.0.1)' in station.log.read_text()


def test_the_sim_radio_profile_too(station: Station):
    """The radio bridge and the microcontroller emulator (a second graph on its own domain)."""
    lease = DomainLease()
    try:
        env = host_env(lease.domain_id, station.home)
        log = station.home / 'bringup-sim-radio.log'
        graph = _start_graph(station.lab, env, log, 'sim-radio')
        lab = station.lab
        rows = wait_for(
            lambda: (
                (r := lab.listening_udp('base')) and all(n in str(r) for n in RADIO_NODES) and r
            ),
            90,
        )
        assert not _not_loopback(rows), f'{_not_loopback(rows)}\n{log.read_text()[-3000:]}'
        assert lab.stop(graph, 15) == 0, log.read_text()[-3000:]
    finally:
        lease.release()


def test_a_participant_on_the_lab_network_sees_nothing_and_moves_nothing(station: Station):
    lab, probe = station.lab, station.probe
    laptop_env = {
        k: v for k, v in station.env.items() if not k.startswith(('GLORY_', 'FASTRTPS_'))
    }
    profile = station.home / 'intruder.xml'
    profile.write_text(INTRUDER_PROFILE)
    laptop_env.update(
        ROS_AUTOMATIC_DISCOVERY_RANGE='SUBNET',
        ROS_STATIC_PEERS=lab.host('base').address,
        FASTRTPS_DEFAULT_PROFILES_FILE=str(profile),
    )
    # the control: a stock participant on the base station (no Glory profile: 0.0.0.0)
    decoy_env = dict(station.env, GLORY_DDS_PROFILE='0')
    decoy = lab.popen(
        'base', python_argv('-c', DECOY), env=decoy_env, stdout=subprocess.PIPE, text=True
    )
    assert decoy.stdout.readline().strip() == 'up'
    start = probe.last('odom')
    t0 = probe.last('odom')['wall']
    seconds = 12.0
    res = lab.run(
        'laptop',
        python_argv(INTRUDER, '--seconds', str(seconds), '--goal', *map(str, INTRUDER_GOAL)),
        env=laptop_env,
        timeout=90,
    )
    lab.stop(decoy, 3)
    assert res.returncode == 0, res.stderr[-3000:]
    seen = json.loads(res.stdout.strip().splitlines()[-1])
    print('intruder:', seen)
    assert seen['nodes'] == ['glory_decoy'], seen  # it discovers, but none of the graph
    assert seen['poses'] == 0 and seen['statuses'] == 0, seen
    assert seen['goal_subscribers'] == 0 and seen['motor_subscribers'] == 0, seen
    during = probe.records('odom', since=t0)
    assert len(during) > 10 * seconds, 'the probe lost the graph'
    moved = max(math.hypot(r['x'] - start['x'], r['y'] - start['y']) for r in during)
    assert moved < 1e-3, f'the ball moved {moved:.4f} m during the intrusion'
    phases = {r['phase'] for r in probe.records('status', since=t0)}
    # IDLE, or HOLDING when the pose stream paused over 0.15 s on a loaded machine (CI): never
    # a phase of a goal (ACCELERATING and after), so the intruder's goal never came
    assert phases <= {0, 5} and 0 in phases, f'planner phases during the intrusion: {phases}'


def test_the_graph_s_own_goal_still_works(station: Station):
    """mission.py and our ``ros2`` on the base station reach the graph, on loopback too."""
    lab, probe = station.lab, station.probe
    ros2 = Path(sys.executable).with_name('ros2')
    echo = lab.popen(
        'base',
        [str(ros2), 'topic', 'echo', '/glory/planner/status'],
        env=station.env,
        stdout=subprocess.PIPE,
        text=True,
    )
    assert echo.stdout.readline().startswith('header:')  # it reads the graph
    goal = lab.popen(
        'base',
        python_argv(MISSION, 'goal', *map(str, GOAL), '--wait', '--wait-timeout', '90'),
        env=station.env,
        stdout=subprocess.PIPE,
        text=True,
    )
    tools = (f'pid={echo.pid},', f'pid={goal.pid},')
    rows = wait_for(
        lambda: (r := lab.listening_udp('base')) and all(t in str(r) for t in tools) and r, 60
    )
    assert not _not_loopback(rows), _not_loopback(rows)
    out, _ = goal.communicate(timeout=150)
    lab.stop(echo, 3)
    assert goal.returncode == 0, out
    end = probe.last('odom')
    error = math.hypot(end['x'] - GOAL[0], end['y'] - GOAL[1])
    print(f'own goal {GOAL}: reached, final error {error * 100:.2f} cm')
    assert error < 0.02
