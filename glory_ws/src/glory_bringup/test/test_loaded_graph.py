"""A loaded base station (issue 24 Sec. 2): the mission completes with the load generator.

Four busy processes (glory_testing.load.BusyLoad: a browser, a compiler) run beside
``bringup.py sim`` on this 2-core machine for the whole test; ``mission.py goal --wait`` (the
user's path) ends REACHED and the ball (ground truth) is within 2 cm of the goal. The figures
under load (command period jitter, pose latency, the Sec. 6.2 final error) are
bench/bench_load.py's; this only proves that the graph keeps working.
"""

from __future__ import annotations

import math
from pathlib import Path
import signal

from glory_testing import wait_for
from glory_testing.load import BusyLoad
from nav_msgs.msg import Odometry
import pytest

HERE = Path(__file__).parent
BRINGUP = HERE.parent / 'scripts' / 'bringup.py'
MISSION = HERE.parent / 'scripts' / 'mission.py'
GOAL = (0.6, -0.4)


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_the_mission_completes_with_four_busy_processes_beside_the_graph(start_node, ros_node):
    with BusyLoad(4) as load:
        graph = start_node(BRINGUP, 'sim', name='graph')
        odom = ros_node.collect(Odometry, '/glory/sim/odom')
        goal = start_node(MISSION, 'goal', *map(str, GOAL), '--wait', '--wait-timeout', '200')
        wait_for(lambda: not goal.alive(), 400, 0.2)
        assert goal.popen.returncode == 0, goal.log()
        p = odom.messages[-1].pose.pose.position
        error = math.hypot(p.x - GOAL[0], p.y - GOAL[1])
        print(f'final error {error * 100:.2f} cm; the busy processes got {load.share():.2f} cores')
        assert error <= 0.02, error
        assert graph.alive(), graph.log()[-3000:]
        assert 'scheduling class command: nice' in graph.log()  # the planner got its class
        graph.signal(signal.SIGINT)
        wait_for(lambda: not graph.alive(), 30)
    assert graph.popen.returncode == 0, graph.log()[-3000:]
    assert 'Traceback' not in graph.log()
