"""SIGINT stops the markers node and the planner cleanly, every time, while messages pour in
(issue 13 Sec. 4).

With rclpy's own SIGINT handling, the KeyboardInterrupt could land inside rclpy's conversion of
a message being taken, which rclpy turns into ``RuntimeError: Unable to convert call argument
'0' to Python object`` in ``take_message``: a traceback and exit code 1 (seen in graph logs of
the markers node and the planner). ``run_node`` (orderly_sigint, the default) only sets an event
there.
"""

from __future__ import annotations

import os
from pathlib import Path
import threading

from geometry_msgs.msg import PoseStamped
from glory_msgs.msg import MotorCommand
from glory_testing import wait_for
from nav_msgs.msg import Odometry
import pytest

pytestmark = pytest.mark.slow

SRC = Path(__file__).resolve().parents[2]
NODES = {  # script, its ready line, parameters
    'markers': (SRC / 'glory_bringup' / 'scripts' / 'markers_node.py', 'markers ready', {}),
    # the test's sink for the commands may be discovered more than the default 1 s after the
    # planner starts on a loaded machine (the planner would then rightly log an ERROR)
    'planner': (
        SRC / 'glory_planner' / 'scripts' / 'planner_node.py',
        'planner ready',
        {'sink_timeout': 60.0},
    ),
}
# 5 runs in the suite (the race it guards was seen 3 times in 14 runs before the fix), the
# many-run count with GLORY_SIGINT_RUNS=20 (docs/missions.md)
RUNS = int(os.environ.get('GLORY_SIGINT_RUNS', '5'))
BAD = ('Traceback', 'Unable to convert', 'context is invalid', '[ERROR]', 'Exception')


@pytest.mark.parametrize('which', sorted(NODES))
def test_sigint_many_times_in_a_row_is_clean(start_node, ros_node, which):
    script, ready, params = NODES[which]
    # a sink for the planner's commands: without one it reports (rightly) an ERROR after 1 s
    ros_node.collect(MotorCommand, 'glory/motor_cmd')
    pose_pub = ros_node.node.create_publisher(PoseStamped, 'glory/pose', 10)
    odom_pub = ros_node.node.create_publisher(Odometry, 'glory/sim/odom', 10)
    pose, odom = PoseStamped(), Odometry()
    pose.header.frame_id = odom.header.frame_id = 'map'
    pose.pose.orientation.w = odom.pose.pose.orientation.w = 1.0
    stop = threading.Event()

    def feed() -> None:  # ~1 kHz of each: the executor is taking a message most of the time
        k = 0
        while not stop.wait(0.001):
            k += 1
            pose.pose.position.x = odom.pose.pose.position.x = 0.001 * (k % 1000)
            pose_pub.publish(pose)
            odom_pub.publish(odom)

    feeder = threading.Thread(target=feed, daemon=True)
    feeder.start()
    try:
        for run in range(RUNS):
            proc = start_node(script, name=f'{which}{run}', params=params)
            proc.wait_log(ready, 60)
            wait_for(lambda: pose_pub.get_subscription_count() > 0, 30)
            if which == 'markers':
                wait_for(lambda: odom_pub.get_subscription_count() > 0, 30)
            proc.assert_clean_sigint(BAD)
    finally:
        stop.set()
        feeder.join(2.0)
