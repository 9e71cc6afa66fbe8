"""``mission.py goal`` against a real planner: every goal arrives, the exit code is the verdict.

Proves (issue 12, "A goal sent is a goal received"): 20 goals in a row, each from a fresh
``mission.py goal`` process, while a recorder and the markers node also subscribe to
``/goal_pose``: the planner received every one (its log names each), the recorder recorded
each, and each exit code says what the planner did (0 accepted, 1 rejected with the
planner's reason on stderr). Negative and exponent coordinates parse. A goal sent again right
after the same goal was rejected (a natural retry) is reported rejected, both while nothing
runs (every status since says REJECTED with that text) and while another goal runs (issue 27).
Without a planner (only another subscriber on ``/goal_pose``) the goal is not sent and the exit
code is 1.
"""

from pathlib import Path
import re
import signal
import subprocess
import sys

from geometry_msgs.msg import PoseStamped
from glory_bag import BagReader
from glory_testing import script_path, wait_for
import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy

pytestmark = pytest.mark.slow

MISSION = Path(__file__).parents[1] / 'scripts' / 'mission.py'
PLANNER = script_path('glory_planner', 'planner_node.py')
MARKERS = Path(__file__).parents[1] / 'scripts' / 'markers_node.py'
# inside the arena (the floor the camera sees minus the ball and a margin: about
# [-0.67, 2.27] x [-0.88, 3.28] m), outside it, not finite; exponent and negative; (5, 5)
# twice in a row: first while nothing runs, in the second half while a goal runs
GOALS = [
    ('5', '5', 1),
    ('5', '5', 1),
    ('1.6', '2.4', 0),
    ('-0.3', '-2.5e-1', 0),
    ('1e3', '-1e3', 1),
    ('0.5', '0.5', 0),
    ('nan', '1', 1),
    ('1.5e0', '2', 0),
    ('-0.4', '2.8', 0),
    ('2.35', '0', 1),
] * 2


def goal(env, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(MISSION), 'goal', *args, '--timeout', '30'],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )


@pytest.mark.slow
def test_twenty_goals_from_fresh_processes_each_received_each_exit_code_the_verdict(
    start_node, ros_env, tmp_path
):
    bag = tmp_path / 'goals'
    rec = start_node(MISSION, 'record', str(bag), '--topics', '/goal_pose')
    planner = start_node(PLANNER, name='planner')
    markers = start_node(MARKERS, name='markers')
    rec.wait_log('mission record: ready', 60)
    planner.wait_log('planner ready', 60)
    for i, (x, y, expected) in enumerate(GOALS):
        # the planner, the markers node and the recorder: a fresh process may discover the
        # third later than the other two on a loaded machine
        res = goal(ros_env, x, y, '--subscribers', '3')
        assert res.returncode == expected, (i, x, y, res.stdout, res.stderr)
        assert 'Traceback' not in res.stdout + res.stderr
        if expected == 0:
            assert 'accepted by glory_planner' in res.stdout, res.stdout
        else:
            assert 'rejected by glory_planner: goal rejected:' in res.stderr, res.stderr
            assert ('outside the arena' in res.stderr) or ('not finite' in res.stderr)
        # the planner logged this very goal (accepted or rejected) before the tool returned
        verdicts = re.findall(r'goal (accepted|rejected)', planner.log())
        assert len(verdicts) == i + 1, (i, verdicts, planner.log()[-2000:])
    assert markers.alive() and planner.alive()
    rec.signal(signal.SIGINT)
    assert rec.popen.wait(30) == 0, rec.log()
    with BagReader(bag) as reader:
        sent = [(m.pose.position.x, m.pose.position.y) for _t, _s, m in reader.decoded()]
    assert len(sent) == len(GOALS)
    for (x, y, _), (gx, gy) in zip(GOALS, sent, strict=True):
        assert (str(gx), str(gy)) == (str(float(x)), str(float(y)))


@pytest.mark.slow
def test_goal_without_planner_is_not_sent(start_node, ros_node, ros_env):
    # a subscriber that is not the planner (e.g. the markers node) must not count
    col = ros_node.collect(
        PoseStamped, '/goal_pose', QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    )
    wait_for(lambda: ros_node.node.get_subscriptions_info_by_topic('/goal_pose'), 10)
    res = subprocess.run(
        [sys.executable, str(MISSION), 'goal', '1', '2', '--timeout', '2'],
        env=ros_env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert res.returncode == 1, (res.stdout, res.stderr)
    assert "no planner: node 'glory_planner'" in res.stderr and 'Goal NOT sent' in res.stderr
    assert len(col) == 0


@pytest.mark.slow
def test_goal_to_any_subscriber_like_topic_pub(start_node, ros_node):
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    col = ros_node.collect(PoseStamped, '/goal_pose', qos)
    g = start_node(
        MISSION, 'goal', '1.6', '-2.4e0', '--yaw', '-0.5', '--planner', '', '--timeout', '15'
    )
    assert g.popen.wait(30) == 0, g.log()
    (msg,) = col.wait(1, 5)
    assert (msg.pose.position.x, msg.pose.position.y) == (1.6, -2.4)
    assert msg.pose.orientation.z == pytest.approx(-0.2474039592545229)
    assert 'acknowledged by 1 subscriber' in g.log()


class StandInPlanner:
    """A node named glory_planner (in this test process) that stamps accepted goals.

    The real planner fills ``goal_stamp`` once its engineer's change is in; this one does, so
    ``--wait`` (REACHED for this goal's stamp) and a superseding goal are tested on it.
    """

    def __init__(self, ros_node, reach_after: int = 5):
        from glory_msgs.msg import PlannerStatus
        import rclpy

        self.Status = PlannerStatus
        self.node = rclpy.create_node('glory_planner', context=ros_node.context)
        ros_node.executor.add_node(self.node)
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.pub = self.node.create_publisher(PlannerStatus, '/glory/planner/status', qos)
        self.node.create_subscription(PoseStamped, '/goal_pose', self.on_goal, qos)
        self.goal = None
        self.stamp = None
        self.ticks = 0
        self.reach_after = reach_after
        self.node.create_timer(0.1, self.tick)

    def on_goal(self, msg):
        self.goal = (msg.pose.position.x, msg.pose.position.y)
        self.stamp = self.node.get_clock().now().to_msg()
        self.ticks = 0
        self.publish(self.Status.ACCELERATING, 'goal accepted')

    def tick(self):
        if self.goal is None:
            self.publish(self.Status.IDLE, '')
            return
        self.ticks += 1
        done = self.ticks >= self.reach_after
        self.publish(self.Status.REACHED if done else self.Status.CRUISING, '')

    def publish(self, phase, text):
        s = self.Status(phase=phase, text=text, strategy='stand-in')
        if self.goal is not None:
            s.goal.x, s.goal.y = self.goal
            s.goal_stamp = self.stamp
        else:
            s.goal.x = s.goal.y = float('nan')
        self.pub.publish(s)


@pytest.mark.slow
def test_wait_until_reached_and_superseded(start_node, ros_node, ros_env):
    planner = StandInPlanner(ros_node, reach_after=20)
    res = subprocess.run(
        [
            sys.executable,
            str(MISSION),
            'goal',
            '0.5',
            '-0.25',
            '--wait',
            '--timeout',
            '30',
            '--wait-timeout',
            '60',
        ],
        env=ros_env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 0, (res.stdout, res.stderr)
    assert 'waiting until REACHED' in res.stdout and 'reached' in res.stdout.splitlines()[-1]
    # a second goal while the first waits: the first's --wait ends with exit 1
    planner.reach_after = 10**9
    waiting = start_node(MISSION, 'goal', '1', '1', '--wait', '--timeout', '30')
    waiting.wait_log('waiting until REACHED', 60)
    other = subprocess.run(
        [sys.executable, str(MISSION), 'goal', '1.5', '1.5', '--timeout', '30'],
        env=ros_env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert other.returncode == 0, (other.stdout, other.stderr)
    assert waiting.popen.wait(60) == 1, waiting.log()
    assert 'superseded by goal (1.5, 1.5) m' in waiting.log()
