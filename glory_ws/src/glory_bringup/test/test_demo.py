"""`make demo` end to end: demo.py --mission exp62 reaches (1.6, 2.4) m within 2 cm.

Real processes: recorder, runner with the sim-lockstep graph (simulator, rendered camera,
tracker, planner, markers), goal, live progress, report from the bag. Lockstep wall time
depends on the machine's load (17 s idle, 2-4 min on a busy 2-core machine), so this runs only
with GLORY_TEST_DEMO=1 (`make demo` is the same check). The mission clock's start is tested
on its own (in-process watcher fed PlannerStatus messages).
"""

import os
from pathlib import Path
import re

from glory_testing import SRC
import pytest

DEMO = Path(__file__).parents[1] / 'scripts' / 'demo.py'
NEEDED = [
    SRC / p / 'scripts' / s
    for p, s in (
        ('glory_sim', 'sim_node.py'),
        ('glory_vision', 'tracker_node.py'),
        ('glory_planner', 'planner_node.py'),
    )
]


@pytest.mark.slow
@pytest.mark.skipif(not all(p.exists() for p in NEEDED), reason='graph nodes not there')
@pytest.mark.skipif(os.environ.get('GLORY_TEST_DEMO') != '1', reason='GLORY_TEST_DEMO=1')
def test_demo_exp62_reaches_the_goal_and_writes_the_report(start_node, tmp_path):
    out = tmp_path / 'demo'
    demo = start_node(DEMO, '--mission', 'exp62', '--out', str(out), name='demo')
    code = demo.popen.wait(600)
    log = demo.log()
    assert code == 0, log[-4000:]
    closing = re.search(
        r'demo: final error ([0-9.]+) cm \(last sample\), mission time ([0-9.]+) s \(goal to '
        r'within 2 cm\), planner REACHED after ([0-9.]+) s \(from the bag, as in report.png\)',
        log,
    )
    assert closing, log[-2000:]
    error = float(closing.group(1))
    assert error < 2.0
    # the console's figures are the report's (the PNG's title), under the same names (issue 27)
    from glory_bringup.report import load_mission, mission_metrics

    m = mission_metrics(load_mission(out / 'bag'))
    assert closing.group(1) == f'{m["final_error_m"] * 100:.2f}'
    assert closing.group(2) == f'{m["mission_time_s"]:.2f}'
    assert closing.group(3) == f'{m["planner_reached_s"]:.2f}'
    # The printed mission time agrees with the ground truth in the demo's own bag (issue 11).
    m = re.search(
        r"bag's ground truth entered .* ([0-9.]+) s after the goal; printed mission "
        r'time ([0-9.]+) s',
        log,
    )
    assert m, log[-2000:]
    assert abs(float(m.group(1)) - float(m.group(2))) < 0.5
    assert 'REACHED' in log and 'CRUISING' in log  # live phases were printed
    assert (out / 'report.png').stat().st_size > 50_000
    size = sum(f.stat().st_size for f in (out / 'bag').iterdir())
    assert size < 300e6
    print(f'demo: final error {error} cm, bag {size / 1e6:.1f} MB')


def _status(goal, stamp_s, goal_stamp_s=0.0, phase=1):
    from builtin_interfaces.msg import Time
    from glory_msgs.msg import PlannerStatus

    def t(s):
        return Time(sec=int(s), nanosec=round((s % 1) * 1e9))

    msg = PlannerStatus(phase=phase, goal_stamp=t(goal_stamp_s))
    msg.header.stamp = t(stamp_s)
    msg.goal.x, msg.goal.y = goal
    return msg


@pytest.fixture
def watcher(ros_env):
    from glory_bringup.mission_clock import Watcher
    import rclpy

    rclpy.init(domain_id=int(ros_env['ROS_DOMAIN_ID']))
    w = Watcher(rclpy)
    try:
        yield w
    finally:
        w.close()
        rclpy.try_shutdown()


def test_the_mission_clock_starts_at_the_goals_acceptance(watcher):
    """Not at the first status the watcher happens to receive (issue 11, item 6)."""
    watcher.expect_goal((1.6, 2.4))
    watcher.on_status(_status((float('nan'), float('nan')), 1.0, phase=0))  # no goal yet
    watcher.on_status(_status((0.5, 0.5), 1.5, 1.2))  # somebody else's goal
    assert watcher.goal_start is None
    watcher.on_status(_status((1.6, 2.4), 9.7, goal_stamp_s=3.25))  # matched late
    watcher.on_status(_status((1.6, 2.4), 9.8, goal_stamp_s=3.25))
    assert watcher.goal_start == pytest.approx(3.25)
    assert 'goal_stamp' in watcher.goal_start_source
    for t, x in ((3.0, 1.59), (3.5, 1.0), (17.8, 1.595), (17.9, 1.6)):
        watcher.truth.append((t, x, 2.4))
    assert watcher.truth_reached(0.02) == pytest.approx(17.8)  # not the sample before 3.25


def test_without_goal_stamp_the_clock_falls_back_and_says_so(watcher):
    watcher.expect_goal((1.6, 2.4))
    watcher.on_status(_status((1.6, 2.4), 0.3))
    assert watcher.goal_start == pytest.approx(0.3)
    assert 'leaves PlannerStatus.goal_stamp zero' in watcher.goal_start_source


def test_goal_follower_ends_on_rejection_settle_or_timeout():
    from glory_bringup.demo_watch import GoalFollower
    from glory_msgs.msg import PlannerStatus

    rejected = _status((5.0, 5.0), 1.0, phase=PlannerStatus.REJECTED)
    rejected.text = 'goal rejected: outside the arena'
    step = GoalFollower(60.0, 600.0, t0_wall=0.0).step(rejected, None, 1.0)
    assert step.done and step.failure == 'rejected: goal rejected: outside the arena'

    f = GoalFollower(60.0, 600.0, t0_wall=0.0)
    goal = (1.6, 2.4)
    assert f.step(_status(goal, 5.0, 0.5, PlannerStatus.CRUISING), 0.5, 4.0) == f.step(
        None, 0.5, 4.1
    )  # nothing happens
    step = f.step(_status(goal, 15.9, 0.5, PlannerStatus.REACHED), 0.5, 16.0)
    assert step.reached and not step.done and f.reached_stamp == pytest.approx(15.9)
    assert not f.step(_status(goal, 17.3, 0.5, PlannerStatus.REACHED), 0.5, 17.0).done
    step = f.step(_status(goal, 17.5, 0.5, PlannerStatus.REACHED), 0.5, 17.1)
    assert step.done and step.failure is None and not step.reached  # 1.5 s simulated settled

    late = GoalFollower(10.0, 600.0, t0_wall=0.0)
    step = late.step(_status(goal, 10.6, 0.5, PlannerStatus.CRUISING), 0.5, 30.0)
    assert step.done and step.failure == 'timeout 10 s simulated'
    wall = GoalFollower(60.0, 20.0, t0_wall=0.0)
    step = wall.step(_status(goal, 3.0, 0.5, PlannerStatus.CRUISING), 0.5, 20.5)
    assert step.failure == 'timeout 20 s wall' and 'not reached within 20 s wall' in step.say
