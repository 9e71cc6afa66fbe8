"""A base station of two hosts (issue 24 Sec. 3, issue 29's two-host profile), in simulation.

Three network namespaces on one link (glory_testing.netns: a bridge; each its own /dev/shm,
so no shared memory crosses; traffic only between the lab's addresses, removed at the end):

- ``base`` runs ``bringup.py sim-base-host`` (planner, radio bridge on a pty pair: the radio,
  markers, its own clock, peer_watch), ``camera`` runs ``bringup.py sim-camera-host``
  (simulator: ball and rendered camera, tracker, the robot's microcontroller emulator on the
  radio pty, peer_watch); both with the link's interface and the other's address, and the
  firewall of ``dds_firewall.py apply`` (nftables: the DDS ports of the link open to the peer);
- ``stranger`` is a third host on the same link: a stock participant that scans both hosts.

Asserted: the Sec. 6.2 mission across the link (the planner on one host, the world on the
other) within its figures while the stranger discovers nothing (and reaches the base host on
another port: it is on the link); only poses, statuses and commands cross (bytes on the
link); the link cut for 2 s at cruise (``ip link set ... down``) puts the planner in its
camera-loss stop (braking on dead reckoning, the ball slower when the link comes back), then
the mission resumes and ends within 2 cm; a cut on the commands side (the radio bridge
stopped until the ball is at rest) ends in the robot's own stop (the emulator's stop
sequence). The figures are printed, with the speed to give bench/bench_brake_bound.py for the
bound that issue 24 decided: what the planner achieves today is asserted (its stop distances
are the planner's work, docs/planner.md), not the bound. Durations of the world are in
simulated time: a loaded machine runs it slower than the wall clock.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
import json
import math
import os
from pathlib import Path
import re
import shutil
import signal
import subprocess
import time

from glory_planner.stop_schedule import renewal_periods
from glory_planner.stop_sequence import StopSequenceConfig
from glory_radio.mcu_v2_options import McuV2Options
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
FIREWALL = SCRIPTS / 'dds_firewall.py'
GOAL = (1.6, 2.4)  # paper Sec. 6.2
BACK = (0.2, 0.3)
# m/s: the cut comes near cruise (0.225-0.240 m/s idle, issue 24; on a loaded machine the
# world drops late steps and the ball rolls slower)
CRUISE_SPEED = 0.15
REST = 0.01  # m/s: the ball at rest
CUT = 2.0  # s: the link cut (issue 24 Sec. 3)
HAVE_NFT = shutil.which('nft') is not None
SCAN_PROFILE = """<?xml version="1.0" encoding="UTF-8" ?>
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors><transport_descriptor><transport_id>scan</transport_id>
    <type>UDPv4</type><maxInitialPeersRange>32</maxInitialPeersRange>
  </transport_descriptor></transport_descriptors>
  <participant profile_name="scan" is_default_profile="true"><rtps>
    <userTransports><transport_id>scan</transport_id></userTransports>
    <useBuiltinTransports>false</useBuiltinTransports>
  </rtps></participant>
</profiles>
"""
ECHO = (
    'import socket, sys\n'
    's = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)\n'
    's.bind((sys.argv[1], 47999)); print("bound", flush=True)\n'
    'data, peer = s.recvfrom(100); s.sendto(data.upper(), peer)\n'
)
ASK = (
    'import socket, sys\n'
    's = socket.socket(socket.AF_INET, socket.SOCK_DGRAM); s.settimeout(3)\n'
    's.sendto(b"ping", (sys.argv[1], 47999)); print(s.recvfrom(100)[0].decode())\n'
)


@dataclass
class BaseStation:
    lab: NetLab
    env: dict[str, str]
    base_log: Path
    camera_log: Path
    base: JsonLines  # the probe on the base host: planner status
    camera: JsonLines  # the probe on the camera host: ground truth, the emulator's diagnostics
    home: Path


def _bringup(lab: NetLab, host: str, env: dict, log: Path, *args: str) -> subprocess.Popen:
    with open(log, 'wb') as out:
        argv = python_argv(BRINGUP, *args)
        return lab.popen(host, argv, env=env, stdout=out, stderr=subprocess.STDOUT)


def _firewall(lab: NetLab, host: str, peer: str, domain: int) -> None:
    h = lab.host(host)
    argv = python_argv(FIREWALL, 'apply', '--link', h.iface, '--peer', peer)
    res = lab.run(host, [*argv, '--domain', str(domain)])
    assert res.returncode == 0, res.stderr
    listed = lab.run(host, ['nft', 'list', 'table', 'inet', 'glory_dds']).stdout
    assert f'ip saddr != {peer}' in listed, listed


@pytest.fixture(scope='module')
def station(tmp_path_factory: pytest.TempPathFactory) -> Iterator[BaseStation]:
    tmp = tmp_path_factory.mktemp('two_hosts')
    lease = DomainLease()
    lab = NetLab(['base', 'camera', 'stranger'])
    try:
        env = host_env(lease.domain_id, tmp)
        base, camera = lab.host('base'), lab.host('camera')
        if HAVE_NFT:
            _firewall(lab, 'base', camera.address, lease.domain_id)
            _firewall(lab, 'camera', base.address, lease.domain_id)
        base_log, camera_log = tmp / 'base.log', tmp / 'camera.log'
        link = ['--set', f'link={base.iface}', '--set', f'peer={camera.address}']
        _bringup(lab, 'base', env, base_log, 'sim-base-host', *link)
        found = wait_for(lambda: re.search(r"'radio\.mcu': '([^']+)'", base_log.read_text()), 60)
        key = tmp / '.cache' / 'glory' / 'sim_radio.key'
        wait_for(lambda: key.is_file() or 'died' in base_log.read_text(), 90)
        # the camera host's nodes are expected, and their absence is said by name
        missing = 'expected on the camera host and not on the graph for'
        line = wait_for(
            lambda: next((ln for ln in base_log.read_text().splitlines() if missing in ln), None),
            60,
        )
        assert line.endswith('glory_sim, glory_tracker, mcu_emulator'), line
        link = ['--set', f'link={camera.iface}', '--set', f'peer={base.address}']
        radio = ['--set', f'radio={found.group(1)}']
        _bringup(lab, 'camera', env, camera_log, 'sim-camera-host', *link, *radio)
        probes = {}
        for host in ('base', 'camera'):
            proc = lab.popen(host, python_argv(PROBE), env=env, stdout=subprocess.PIPE)
            probes[host] = JsonLines(proc.stdout)
        station = BaseStation(
            lab, env, base_log, camera_log, probes['base'], probes['camera'], tmp
        )
        probes['camera'].wait(lambda: probes['camera'].last('odom'), 120, 'the world up')
        probes['base'].wait(
            lambda: any('pose' not in r['text'] for r in probes['base'].records('status')),
            120,
            'the planner fed with poses across the link',
        )
        yield station
    finally:
        for name in ('base', 'camera'):
            log = tmp / f'{name}.log'
            if log.is_file():
                print(f'----- {name} host (tail) -----\n{log.read_text()[-4000:]}')
        lab.close()
        lease.release()


def _rx_bytes(lab: NetLab, host: str) -> int:
    out = lab.run(host, ['cat', f'/sys/class/net/{lab.host(host).iface}/statistics/rx_bytes'])
    return int(out.stdout)


def _goal(station: BaseStation, goal: tuple[float, float], *extra: str) -> subprocess.Popen:
    argv = python_argv(MISSION, 'goal', *map(str, goal), *extra)
    return station.lab.popen('base', argv, env=station.env, stdout=subprocess.PIPE, text=True)


def _at_rest_after(camera: JsonLines, since: float, timeout: float) -> dict:
    """The first ground truth slower than REST received after wall time ``since``."""
    return camera.wait(
        lambda: next((r for r in camera.records('odom', since) if r['speed'] < REST), None),
        timeout,
        'the ball at rest',
    )


def _cruise(station: BaseStation) -> tuple[subprocess.Popen, tuple[float, float], float]:
    """Send the one of GOAL and BACK farther from the ball; return the goal process, the goal
    and the wall time once the ball rolls at cruise speed (ground truth: the planner does not
    always report CRUISING between ACCELERATING and DECELERATING)."""
    camera = station.camera
    here = camera.last('odom')
    goal = max((GOAL, BACK), key=lambda g: math.hypot(g[0] - here['x'], g[1] - here['y']))
    t0 = time.monotonic()
    proc = _goal(station, goal, '--wait', '--wait-timeout', '150')
    base = station.base

    def cruising() -> bool:
        fast = any(r['speed'] >= CRUISE_SPEED for r in camera.records('odom', t0))
        return fast or any(r['phase'] == 2 for r in base.records('status', t0))

    try:
        camera.wait(cruising, 60, 'the cruise speed')
    except TimeoutError:
        top = max((r['speed'] for r in camera.records('odom', t0)), default=0.0)
        raise AssertionError(f'to {goal}: the ball rolled at {top:.3f} m/s at most') from None
    return proc, goal, time.monotonic()


def test_the_mission_runs_across_the_link_and_a_stranger_gets_nothing(station: BaseStation):
    lab = station.lab
    text = station.base_log.read_text()
    base, camera = lab.host('base'), lab.host('camera')
    assert f'{base.iface} ({base.address}) only; static peers: {camera.address}' in text, text
    wait_for(lambda: 'camera host: glory_sim' in station.base_log.read_text(), 30)
    # the stranger: a stock participant of a third host on the link, scanning both hosts
    profile = station.home / 'scan.xml'
    profile.write_text(SCAN_PROFILE)
    stranger_env = {
        k: v for k, v in station.env.items() if not k.startswith(('GLORY_', 'FASTRTPS_'))
    }
    stranger_env.update(
        ROS_AUTOMATIC_DISCOVERY_RANGE='SUBNET',
        ROS_STATIC_PEERS=f'{base.address};{camera.address}',
        FASTRTPS_DEFAULT_PROFILES_FILE=str(profile),
    )
    stranger = lab.popen(
        'stranger',
        python_argv(INTRUDER, '--seconds', '15', '--goal', '0.3', '0.3'),
        env=stranger_env,
        stdout=subprocess.PIPE,
        text=True,
    )
    rx0, t0 = _rx_bytes(lab, 'base'), time.monotonic()
    argv = python_argv(MISSION, 'goal', *map(str, GOAL), '--wait', '--wait-timeout', '120')
    res = lab.run('base', argv, env=station.env, timeout=180)
    assert res.returncode == 0, res.stdout + res.stderr
    rx, seconds = _rx_bytes(lab, 'base') - rx0, time.monotonic() - t0
    settle = time.monotonic()
    wait_for(lambda: time.monotonic() > settle + 3.0, 5)
    end = station.camera.last('odom')
    error = math.hypot(end['x'] - GOAL[0], end['y'] - GOAL[1])
    out, _ = stranger.communicate(timeout=60)
    seen = json.loads(out.strip().splitlines()[-1])
    print(
        f'two hosts: goal {GOAL} reached in {seconds:.1f} s (wall), final error '
        f'{error * 100:.2f} cm; base host received {rx / 1e3:.0f} kB over the link '
        f'({rx / seconds / 1e3:.0f} kB/s; one 800x600 frame is 1440 kB); stranger: {seen}'
    )
    assert error < 0.01
    assert rx / seconds < 1440e3, 'camera frames cross the link'
    for log in (station.base_log, station.camera_log):
        assert 'bringup: peer_watch (pid' not in log.read_text(), log.read_text()[-3000:]
    if not HAVE_NFT:
        pytest.skip('the stranger is refused by nftables: apt-get install nftables')
    assert seen['nodes'] == [] and seen['poses'] == 0 and seen['statuses'] == 0, seen
    assert seen['goal_subscribers'] == 0 and seen['motor_subscribers'] == 0, seen
    # the control: the stranger is on the link (another port of the base host answers it)
    echo = lab.popen('base', python_argv('-c', ECHO, base.address), stdout=subprocess.PIPE)
    assert echo.stdout.readline().strip() == b'bound'
    assert lab.run('stranger', python_argv('-c', ASK, base.address)).stdout.strip() == 'PING'


def test_a_link_cut_at_cruise_ends_in_the_camera_loss_stop_then_the_mission_resumes(
    station: BaseStation,
):
    lab, base, camera = station.lab, station.base, station.camera
    goal_proc, goal, t_cut = _cruise(station)
    before = camera.last('odom')
    lab.cut('camera')
    try:
        loss = base.wait(
            lambda: next(
                (r for r in base.records('status', t_cut) if 'dead reckoning' in r['text']), None
            ),
            5,
            'the camera-loss stop',
        )
        wait_for(lambda: time.monotonic() > t_cut + CUT, CUT + 5)
    finally:
        lab.restore('camera')
    at_restore = camera.last('odom')
    rolled = math.hypot(at_restore['x'] - before['x'], at_restore['y'] - before['y'])
    out, _ = goal_proc.communicate(timeout=180)
    assert goal_proc.returncode == 0, out
    settle = time.monotonic()
    wait_for(lambda: time.monotonic() > settle + 3.0, 5)
    end = camera.last('odom')
    error = math.hypot(end['x'] - goal[0], end['y'] - goal[1])
    print(
        f'link cut {CUT:g} s at {before["speed"]:.3f} m/s: "{loss["text"]}" after '
        f'{loss["wall"] - t_cut:.2f} s; {at_restore["speed"]:.3f} m/s and {rolled:.3f} m '
        f'rolled when the link came back ({at_restore["t"] - before["t"]:.2f} s simulated); '
        f'final error {error * 100:.2f} cm (bound of a full stop: bench/bench_brake_bound.py '
        f'--speed {before["speed"]:.3f})'
    )
    assert loss['wall'] - t_cut < 1.0  # the pose timeout (0.15 s) and a loaded graph
    assert at_restore['speed'] < before['speed']  # braking, not cruising on
    assert error < 0.02


def test_a_cut_on_the_commands_side_ends_in_the_robot_s_own_stop(station: BaseStation):
    camera = station.camera
    found = re.findall(r'started radio_bridge \(pid (\d+)', station.base_log.read_text())
    bridge = int(found[-1])

    def stop_runs() -> int:
        diags = [r for r in camera.records('diag') if r['name'] == 'glory_radio: mcu_emulator']
        return int(diags[-1]['values'].get('stop_runs', 0)) if diags else -1

    runs_before = camera.wait(lambda: stop_runs() >= 0 and stop_runs() + 1, 10, 'mcu diag') - 1
    goal_proc, _goal_xy, t_cut = _cruise(station)
    before = camera.last('odom')
    os.kill(bridge, signal.SIGSTOP)  # the radio falls silent: nothing reaches the robot
    try:
        rest = _at_rest_after(camera, t_cut, 20)
        try:
            camera.wait(lambda: stop_runs() > runs_before, 5, "the robot's own stop sequence")
            ran = True
        except TimeoutError:
            ran = False
    finally:
        os.kill(bridge, signal.SIGCONT)
    # The robot runs a sequence computed at most stop_max_age + watchdog_timeout before its
    # watchdog trips (watchdog_timeout after the cut), else it holds. The newest sequence on
    # the robot at the cut is at most c + renewal_periods(c) x stop_sequence_period old (c: a
    # computation's wall time; while one runs the planner's ticks are skipped): a planner
    # starved of CPU (the suite beside a second graph and other jobs: load 10 and more) can
    # exceed stop_max_age so (stop_sequence_compute_ms on its /diagnostics). Then the hold is
    # the designed answer, and the distance bound below still holds.
    walls = [
        float(r['values']['stop_sequence_compute_ms'])
        for r in station.base.records('diag', t_cut - 3)
        if r['name'] == 'glory_planner' and r['wall'] <= t_cut
    ]
    if not ran:
        robot = [r for r in camera.records('diag') if r['name'] == 'glory_radio: mcu_emulator']
        config = StopSequenceConfig()
        oldest = [
            c / 1000.0 + renewal_periods(config, c / 1000.0) * config.stop_sequence_period
            for c in walls[-2:]
        ]
        max_age = McuV2Options().stop_max_age
        assert oldest and max(oldest) > max_age, (
            f"no stop run, though the planner's last refreshes before the cut took {walls} ms "
            f'(the newest sequence at most {max(oldest, default=0.0):.2f} s old, within the '
            f"robot's stop_max_age {max_age} s); the robot: {robot[-1]['values']}"
        )
    stop = math.hypot(rest['x'] - before['x'], rest['y'] - before['y'])
    took = rest['t'] - before['t']
    how = f'ran its stop sequence ({stop_runs() - runs_before} run)' if ran else 'held'
    print(
        f'commands cut at {before["speed"]:.3f} m/s: the robot {how}, at rest {stop:.3f} m from '
        f'the cut, {took:.2f} s (simulated) after it; refreshes before it {walls} ms'
    )
    assert stop < 0.55  # the planner/bridge loss today (test_stop_sequence_graph)
    goal_proc.send_signal(signal.SIGINT)
    goal_proc.communicate(timeout=30)
