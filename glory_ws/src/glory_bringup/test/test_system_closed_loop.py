"""System test: the paper's Sec. 6.2 mission closed loop through real processes.

simulator (physics + rendered 800x600 camera) -> tracker -> planner -> simulator, in lockstep
on simulated time, and the same through the radio path (planner -> radio bridge -> real
pseudo-terminal -> microcontroller emulator -> simulator). Ground truth comes from
/glory/sim/odom, which only this test reads.

Targets (issue 5): final error <= 1 cm after settling, cross-track <= 3 cm, within 2 cm of the
goal in <= 16 s of simulated time after the goal was sent.
"""

from __future__ import annotations

from pathlib import Path

from geometry_msgs.msg import PoseStamped
from glory_msgs.msg import PlannerStatus
from glory_testing import script_path, wait_for
from nav_msgs.msg import Odometry
import numpy as np
import pytest

GOAL = (1.6, 2.4)
SIM = script_path('glory_sim', 'sim_node.py')
TRACKER = script_path('glory_vision', 'tracker_node.py')
PLANNER = script_path('glory_planner', 'planner_node.py')
BRIDGE = script_path('glory_radio', 'radio_bridge_node.py')
MCU = script_path('glory_radio', 'mcu_emulator.py')

SIM_PARAMS = {
    'lockstep': True,
    'expect_tracker': True,
    'expect_planner': True,
    'image_reliability': 'reliable',
    'consumer_timeout': 5.0,
}
SIM_TIME = {'use_sim_time': True}


def _t(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def _run_mission(start_node, ros_node, radio_link: Path | None) -> dict[str, float]:
    odom = ros_node.collect(Odometry, '/glory/sim/odom', 100)
    status = ros_node.collect(PlannerStatus, '/glory/planner/status', 10)
    goal_pub = ros_node.node.create_publisher(PoseStamped, '/goal_pose', 10)
    nodes = []
    sim_params = dict(SIM_PARAMS)
    if radio_link is not None:
        # The emulator owns a real pseudo-terminal; the bridge writes to its slave end.
        sim_params['motor_topic'] = '/glory/mcu/applied'
        # Protocol v2 (authenticated) with a throwaway key, as the sim-radio profile.
        key = {'key_file': str(radio_link.with_name('radio.key')), 'create_key': True}
        mcu = start_node(
            MCU, params={**SIM_TIME, 'create_pty': True, 'pty_link': str(radio_link), **key}
        )
        mcu.wait_log('pty ready')
        nodes.append(mcu)
        nodes.append(start_node(BRIDGE, params={**SIM_TIME, 'port': str(radio_link), **key}))
    nodes.append(start_node(SIM, params=sim_params))
    nodes.append(start_node(TRACKER, params={**SIM_TIME, 'image_reliability': 'reliable'}))
    nodes.append(start_node(PLANNER, params=SIM_TIME))
    wait_for(lambda: goal_pub.get_subscription_count() > 0, 60)
    # The planner holds until it has a pose; wait until the tracker feeds it.
    wait_for(lambda: len(odom) > 0 and status.messages, 120)
    wait_for(lambda: _t(odom.messages[-1].header.stamp) > 1.0, 120)
    goal = PoseStamped()
    goal.header.frame_id = 'map'
    goal.pose.position.x, goal.pose.position.y = GOAL
    goal.pose.orientation.w = 1.0
    goal_pub.publish(goal)
    wait_for(lambda: any(m.phase == PlannerStatus.REACHED for m in status.messages), 300, 0.2)
    t_reached = min(
        _t(m.header.stamp) for m in status.messages if m.phase == PlannerStatus.REACHED
    )
    # Settle: keep holding for 3 s of simulated time.
    wait_for(lambda: _t(odom.messages[-1].header.stamp) > t_reached + 3.0, 120, 0.2)
    for n in nodes:
        assert n.alive(), f'{n.name} died:\n{n.log()[-3000:]}'
    t_goal = min(
        _t(m.header.stamp) for m in status.messages if m.phase not in (0, PlannerStatus.HOLDING)
    )
    msgs = odom.messages
    t = np.array([_t(m.header.stamp) for m in msgs])
    xy = np.array([[m.pose.pose.position.x, m.pose.pose.position.y] for m in msgs])
    start = xy[np.searchsorted(t, t_goal)]
    line = np.asarray(GOAL) - start
    line /= np.linalg.norm(line)
    rel = xy - start
    cross = np.abs(rel[:, 0] * line[1] - rel[:, 1] * line[0])
    dist = np.linalg.norm(xy - np.asarray(GOAL), axis=1)
    after = t >= t_goal
    within = np.nonzero(after & (dist <= 0.02))[0]
    return {
        'final_error': float(dist[-1]),
        'cross_track': float(cross[after].max()),
        'time_to_2cm': float(t[within[0]] - t_goal) if len(within) else float('inf'),
        'start_offset': float(np.linalg.norm(start)),
    }


@pytest.mark.slow
@pytest.mark.timeout(600)
@pytest.mark.parametrize('radio', [False, True], ids=['direct', 'radio'])
def test_sec62_mission_closed_loop_through_camera_and_tracker(
    start_node, ros_node, tmp_path, radio
):
    result = _run_mission(start_node, ros_node, tmp_path / 'radio' if radio else None)
    print(f'Sec. 6.2 mission ({"radio" if radio else "direct"}): {result}')
    assert result['start_offset'] < 0.02, 'the robot must be at rest at the start'
    assert result['final_error'] <= 0.01, result
    assert result['cross_track'] <= 0.03, result
    assert result['time_to_2cm'] <= 16.0, result
