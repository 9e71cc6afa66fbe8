"""The arena simulator node as a real process, through real DDS: per-robot commands from each
robot's own planner, contact reported as ERROR on /diagnostics, bad arena_robots refused."""

from __future__ import annotations

import math

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from glory_msgs.msg import MotorCommand
from glory_testing import script_path, wait_for
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import Image
import yaml

pytestmark = pytest.mark.slow

SIM = script_path('glory_sim', 'arena_sim_node.py')
CMD_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)


def _planner(ros_node, robot: str):
    """A node named as robot's commander, /robotK/glory_planner, in the test's context."""
    import rclpy

    return rclpy.create_node('glory_planner', namespace=f'/{robot}', context=ros_node.context)


def _send(pub, direction, n: int) -> None:
    for seq in range(n):
        msg = MotorCommand(seq=seq)  # unstamped: never stale
        msg.direction = np.array(direction, dtype=np.int8)
        pub.publish(msg)


def _until_taken(pub, diags, robot: str) -> None:
    """Zero commands (no motion) until the simulator took one from this publisher: until
    then it may not know the publisher's node name yet and refuses (one commander)."""

    def taken():
        st = _statuses(diags).get(f'glory_arena_sim: {robot}')
        if st is not None and int(_values(st)['commander_taken']) > 0:
            return True
        _send(pub, [0, 0, 0, 0], 1)
        return False

    wait_for(taken, 60, period=0.3)


def _xy(msg: Odometry) -> tuple[float, float]:
    return msg.pose.pose.position.x, msg.pose.pose.position.y


def _statuses(diags) -> dict[str, DiagnosticStatus]:
    out: dict[str, DiagnosticStatus] = {}
    for arr in diags.messages:
        for st in arr.status:
            out[st.name] = st
    return out


def _values(st: DiagnosticStatus) -> dict[str, str]:
    return {kv.key: kv.value for kv in st.values}


def test_commands_on_robot2_move_robot2_only_and_another_publisher_is_refused(
    start_node, ros_node
):
    odom1 = ros_node.collect(Odometry, '/robot1/glory/sim/odom', 100)
    odom2 = ros_node.collect(Odometry, '/robot2/glory/sim/odom', 100)
    images = ros_node.collect(Image, '/camera/image_raw', qos_profile_sensor_data)
    diags = ros_node.collect(DiagnosticArray, '/diagnostics', 10)
    planner2 = _planner(ros_node, 'robot2')
    pub2 = planner2.create_publisher(MotorCommand, '/robot2/glory/motor_cmd', CMD_QOS)
    # the test's own node is not robot1's planner: its commands must be refused
    intruder = ros_node.node.create_publisher(MotorCommand, '/robot1/glory/motor_cmd', CMD_QOS)
    proc = start_node(SIM, params={'arena_robots': ['robot1', 'robot2'], 'camera_rate': 5.0})
    proc.wait_log('arena simulator ready', 60)
    wait_for(lambda: len(odom1) and len(odom2), 60)
    wait_for(lambda: pub2.get_subscription_count() and intruder.get_subscription_count(), 30)
    start1, start2 = _xy(odom1.messages[-1]), _xy(odom2.messages[-1])
    assert start1 == pytest.approx((0.2, 0.4)) and start2 == pytest.approx((1.4, 0.4))
    _until_taken(pub2, diags, 'robot2')
    _send(pub2, [0, 1, 0, 0], 100)
    _send(intruder, [0, 0, 1, -1], 100)
    # robot2 rolls (+y, as the model does with these steps) ...
    wait_for(lambda: _xy(odom2.messages[-1])[1] > start2[1] + 0.05, 60)
    # ... and robot1, whose commands came from a node that is not /robot1/glory_planner, holds
    assert _xy(odom1.messages[-1]) == pytest.approx(start1, abs=1e-9)

    def robot_status(name: str):
        st = _statuses(diags).get(f'glory_arena_sim: {name}')
        return st if st is not None and int(_values(st)['commands_received']) else None

    wait_for(lambda: robot_status('robot2'), 30)
    wait_for(
        lambda: (
            int(_values(_statuses(diags)['glory_arena_sim: robot1'])['commander_refused']) >= 100
        ),
        30,
    )
    st2 = robot_status('robot2')
    assert _values(st2)['commander_source'] == '/robot2/glory_planner'
    wait_for(lambda: int(_values(robot_status('robot2'))['commander_taken']) >= 101, 30)
    st1 = _statuses(diags)['glory_arena_sim: robot1']
    v1 = _values(st1)
    assert int(v1['commander_refused']) == 100 and int(v1['commands_received']) == 0, v1
    img = images.wait(1, 30)[-1]
    assert (img.width, img.height, img.encoding) == (800, 600, 'bgr8')
    assert proc.alive()
    planner2.destroy_node()
    # SIGINT while stepping and rendering: exit 0, nothing but the refusals logged
    proc.assert_clean_sigint(('Traceback', 'Failed to publish'))


def test_two_balls_pushed_together_are_a_contact_error_on_diagnostics(
    start_node, ros_node, tmp_path
):
    arena = tmp_path / 'arena.yaml'
    # 0.8 m apart (the closest starts the arena file allows); robot1 is rolled towards robot2
    arena.write_text(
        yaml.safe_dump(
            {'robots': {'robot1': {'x': 1.0, 'y': 1.0}, 'robot2': {'x': 0.2, 'y': 1.0}}}
        )
    )
    odom1 = ros_node.collect(Odometry, '/robot1/glory/sim/odom', 100)
    diags = ros_node.collect(DiagnosticArray, '/diagnostics', 10)
    planner1 = _planner(ros_node, 'robot1')
    pub1 = planner1.create_publisher(MotorCommand, '/robot1/glory/motor_cmd', CMD_QOS)
    params = {
        'arena_robots': ['robot1', 'robot2'],
        'arena_file': str(arena),
        'camera_rate': 0.0,
        'real_time_factor': 2.0,
    }
    proc = start_node(SIM, params=params)
    proc.wait_log('arena simulator ready', 60)
    wait_for(lambda: pub1.get_subscription_count() and len(odom1), 60)
    _until_taken(pub1, diags, 'robot1')
    _send(pub1, [0, 0, 1, -1], 100)  # rolls it along -x, towards robot2

    def contact():
        for name, st in _statuses(diags).items():
            if name.startswith('glory_arena_sim: contact robot1-robot2'):
                return st
        return None

    st = wait_for(contact, 120)
    assert st.level == DiagnosticStatus.ERROR
    v = _values(st)
    assert float(v['distance_m']) < 0.58 and float(v['distance_m']) > 0.55, v
    assert 'robot1 and robot2 in contact at t = ' in st.message and 'both held' in st.message
    # the pair is held: robot1 stays where the contact was found
    arena_st = _statuses(diags)['glory_arena_sim: arena']
    assert arena_st.level == DiagnosticStatus.ERROR and _values(arena_st)['contacts'] == '1'
    assert float(_values(arena_st)['closest_m']) < 0.58
    held = _xy(odom1.messages[-1])
    n = len(odom1)
    wait_for(lambda: len(odom1) > n + 50, 30)
    assert _xy(odom1.messages[-1]) == pytest.approx(held, abs=1e-12)
    assert math.dist(held, (0.2, 1.0)) < 0.58
    assert _statuses(diags)['glory_arena_sim: robot1'].level == DiagnosticStatus.ERROR
    wait_for(lambda: 'contact: robot1 and robot2 at t = ' in proc.log(), 10)
    assert proc.alive()
    planner1.destroy_node()


def test_a_bad_arena_robots_exits_2_with_one_line(start_node):
    proc = start_node(SIM, params={'arena_robots': ['robot1', 'robot1']})
    wait_for(lambda: not proc.alive(), 60)
    assert proc.popen.returncode == 2
    lines = proc.log().strip().splitlines()
    assert len(lines) == 1, lines
    assert "arena_robots: 'robot1' given twice" in lines[0] and 'Traceback' not in proc.log()
