"""Issue 26's `arena-radio`, through the graph a user starts: `bringup.py arena-radio` (2
robots, real time), goals by `ros2 topic pub --once /robotK/goal_pose ...`.

Per robot its planner, its radio bridge, its pseudo-terminal and its microcontroller emulator
under /robotK, with its own throwaway key and freshness counter file; the arena simulator
executes each robot's steps as that robot's emulator applied them. The two robots swap their
places: each within 2 cm of its goal, the centres never closer than 2R + 2 cm (odometry,
the truth), every step a robot made came through its own radio (each emulator's applied
steps grow, each bridge's frames go out, no frame refused, the simulator refused none of the
applied steps), and two keys, two counter files, two pseudo-terminals.
"""

from __future__ import annotations

from pathlib import Path
import re
import shlex
import subprocess
import sys

from diagnostic_msgs.msg import DiagnosticArray
from glory_msgs.msg import PlannerStatus
from glory_testing import script_path, wait_for
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.serialization import deserialize_message

ROBOTS = ('robot1', 'robot2')
KEPT = 0.60  # m between centres: 2R + 2 cm (the issue)
AT_REST = (PlannerStatus.HOLDING, PlannerStatus.REACHED)  # no goal: a robot holds its place


def _ros2(line: str, env: dict[str, str]) -> subprocess.CompletedProcess:
    argv = shlex.split(line)
    launcher = Path(sys.executable).parent / 'ros2'
    return subprocess.run(
        [str(launcher), *argv[1:]], env=env, capture_output=True, text=True, timeout=120
    )


def _odom(raw: bytes) -> Odometry:
    return deserialize_message(raw, Odometry)


def _xy(msg: Odometry) -> np.ndarray:
    p = msg.pose.pose.position
    return np.array([p.x, p.y])


def _stamp(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def _status(diags, name: str) -> dict[str, str] | None:
    """The values of the last /diagnostics status called ``name``."""
    for arr in reversed(list(diags.messages)):
        for st in arr.status:
            if st.name == name:
                return {kv.key: kv.value for kv in st.values}
    return None


@pytest.mark.slow
@pytest.mark.realtime
@pytest.mark.timeout(600)
def test_two_robots_swap_each_through_its_own_radio(start_node, ros_node, ros_env):
    # raw: the 100 Hz odometry of both robots kept as bytes, read when needed (this test's own
    # CPU: the graph takes this 2-core machine's cores, docs/missions.md "Arena")
    odoms = {r: ros_node.collect(Odometry, f'/{r}/glory/sim/odom', 100, raw=True) for r in ROBOTS}
    status = {r: ros_node.collect(PlannerStatus, f'/{r}/glory/planner/status', 10) for r in ROBOTS}
    diags = ros_node.collect(DiagnosticArray, '/diagnostics', 100)
    graph = start_node(script_path('glory_bringup', 'bringup.py'), 'arena-radio', name='arena')

    def alive() -> None:
        assert graph.alive(), graph.log()[-4000:]

    wait_for(
        lambda: (
            not graph.alive()
            or all(odoms[r].messages and status[r].messages for r in ROBOTS)
            and all(status[r].messages[-1].phase in AT_REST for r in ROBOTS)
        ),
        240,
        0.2,
    )
    alive()
    log = graph.log()
    ptys = dict(
        re.findall(r"pty pair (robot\d)\.radio: \{'robot\d\.radio\.bridge': '([^']+)'", log)
    )
    assert sorted(ptys) == list(ROBOTS) and len(set(ptys.values())) == 2, log[-3000:]
    home = Path(ros_env['HOME']) / '.cache' / 'glory'
    keys = {r: home / f'sim_radio_{r}.key' for r in ROBOTS}
    wait_for(lambda: all(k.exists() and Path(f'{k}.counter').exists() for k in keys.values()), 30)
    assert keys['robot1'].read_text() != keys['robot2'].read_text()
    ids = dict(re.findall(r'\[(robot\d)\.radio_bridge\].*key id ([0-9a-f]{8})', log))
    assert sorted(ids) == list(ROBOTS) and ids['robot1'] != ids['robot2'], log[-3000:]

    start = {r: _xy(_odom(odoms[r].messages[-1])) for r in ROBOTS}
    goals = {'robot1': start['robot2'], 'robot2': start['robot1']}
    applied0 = {
        r: int((_status(diags, f'glory_radio: mcu_emulator: {r}') or {'applied': 0})['applied'])
        for r in ROBOTS
    }
    for r in ROBOTS:
        x, y = goals[r]
        res = _ros2(
            f'ros2 topic pub --once /{r}/goal_pose geometry_msgs/msg/PoseStamped '
            f'"{{header: {{frame_id: map}}, pose: {{position: {{x: {x:.3f}, y: {y:.3f}}}}}}}"',
            ros_env,
        )
        assert res.returncode == 0, res.stderr

    def there(r: str) -> bool:
        return bool(np.hypot(*(_xy(_odom(odoms[r].messages[-1])) - goals[r])) <= 0.02)

    def speed(r: str) -> float:
        v = _odom(odoms[r].messages[-1]).twist.twist.linear
        return float(np.hypot(v.x, v.y))

    wait_for(lambda: not graph.alive() or all(there(r) for r in ROBOTS), 300, 0.5)
    alive()
    wait_for(lambda: all(there(r) and speed(r) < 0.005 for r in ROBOTS), 60, 0.5)
    errors = {r: float(np.hypot(*(_xy(_odom(odoms[r].messages[-1])) - goals[r]))) for r in ROBOTS}
    a = {_stamp(m): _xy(m) for m in map(_odom, list(odoms['robot1'].messages))}
    b = {_stamp(m): _xy(m) for m in map(_odom, list(odoms['robot2'].messages))}
    both = sorted(set(a) & set(b))
    closest = float(min(np.hypot(*(a[t] - b[t])) for t in both))
    print(f'arena-radio swap: errors {errors} m, closest {closest:.3f} m over {len(both)} steps')
    assert len(both) > 100
    assert closest >= KEPT, closest

    # every robot's steps through its own radio: its emulator applied them, its bridge sent
    def radio_counts():
        emus = {r: _status(diags, f'glory_radio: mcu_emulator: {r}') for r in ROBOTS}
        bridges = {r: _status(diags, f'glory_radio: radio_bridge: {r}') for r in ROBOTS}
        ok = all(emus.values()) and all(bridges.values())
        return (
            (emus, bridges)
            if ok and all(int(emus[r]['applied']) > applied0[r] + 50 for r in ROBOTS)
            else None
        )

    emus, bridges = wait_for(radio_counts, 30, 0.5)
    keys_shown = (
        'applied',
        'frames_ok',
        'key_id',
        'watchdog_trips',
        'stop_runs',
        'refused_reversal',
    )
    for r in ROBOTS:
        e = emus[r]
        print(f'{r}: emulator { ({k: e[k] for k in keys_shown}) }')
        assert e['port_state'] == 'open' and int(e['frames_ok']) > 0, e
        # its own bridge's key: no frame of the other robot's radio authenticates here
        assert e['key_id'] == bridges[r]['key_id'] == ids[r], (e, bridges[r])
        assert int(e['mac_fail']) == 0 and int(e['stale_counter']) == 0, e
        # a reversal refused by the microcontroller's rule only where its own stop sequence
        # ran first (a link gap on the loaded machine: the planner cannot know where the
        # stop left the motors); never otherwise
        if int(e['watchdog_trips']) + int(e['stop_runs']) == 0:
            assert int(e['refused_reversal']) == 0, e
    sim = {r: _status(diags, f'glory_arena_sim: {r}') for r in ROBOTS}
    for r in ROBOTS:
        assert sim[r] is not None and int(sim[r]['commands_refused']) == 0, sim[r]
