"""The user's ROS way end to end: `ros2 topic pub --once /goal_pose ...` drives the simulated
ball there (ground truth within 2 cm) and `ros2 topic echo --once /glory/planner/status` prints
the planner's phase. Real processes: simulator + rendered camera + tracker + planner in
lockstep (the sim-lockstep graph), our `ros2` through .venv/bin/ros2."""

from __future__ import annotations

from pathlib import Path
import shlex
import subprocess
import sys

from glory_msgs.msg import PlannerStatus
from glory_testing import script_path, wait_for
from nav_msgs.msg import Odometry
import numpy as np
import pytest
import yaml

GOAL_LINE = (
    'ros2 topic pub --once /goal_pose geometry_msgs/msg/PoseStamped '
    '"{header: {frame_id: map}, pose: {position: {x: 0.6, y: -0.4}}}"'
)
STATUS_LINE = 'ros2 topic echo --once /glory/planner/status'
GOAL = (0.6, -0.4)
SIM_TIME = {'use_sim_time': True}


def _ros2(line: str, env: dict[str, str]) -> subprocess.CompletedProcess:
    argv = shlex.split(line)
    assert argv[0] == 'ros2'
    launcher = Path(sys.executable).parent / 'ros2'
    return subprocess.run(
        [str(launcher), *argv[1:]], env=env, capture_output=True, text=True, timeout=300
    )


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_ros2_topic_pub_goal_drives_the_ball_there(start_node, ros_node, ros_env):
    odom = ros_node.collect(Odometry, '/glory/sim/odom', 100)
    status = ros_node.collect(PlannerStatus, '/glory/planner/status', 10)
    sim = start_node(
        script_path('glory_sim', 'sim_node.py'),
        params={
            'lockstep': True,
            'expect_tracker': True,
            'expect_planner': True,
            'image_reliability': 'reliable',
            'consumer_timeout': 5.0,
        },
    )
    tracker = start_node(
        script_path('glory_vision', 'tracker_node.py'),
        params={**SIM_TIME, 'image_reliability': 'reliable'},
    )
    planner = start_node(script_path('glory_planner', 'planner_node.py'), params=SIM_TIME)
    wait_for(lambda: len(odom) > 0 and status.messages, 180)
    res = _ros2(STATUS_LINE, ros_env)
    assert res.returncode == 0, res.stderr
    printed = yaml.safe_load(res.stdout.split('\n---\n')[0])
    assert printed['phase'] in range(7) and 'goal' in printed and 'strategy' in printed
    res = _ros2(GOAL_LINE, ros_env)
    assert res.returncode == 0, res.stderr
    assert 'publisher: beginning loop' in res.stdout
    graph = (sim, tracker, planner)
    wait_for(
        lambda: (
            any(m.phase == PlannerStatus.REACHED for m in status.messages)
            or not all(p.alive() for p in graph)
        ),
        600,
        0.2,
    )
    assert all(p.alive() for p in graph), [p.log()[-2000:] for p in graph if not p.alive()]
    wait_for(
        lambda: (
            np.hypot(
                odom.messages[-1].pose.pose.position.x - GOAL[0],
                odom.messages[-1].pose.pose.position.y - GOAL[1],
            )
            <= 0.02
        ),
        120,
        0.2,
    )
    for node in (sim, tracker, planner):
        assert node.alive(), node.log()[-3000:]
