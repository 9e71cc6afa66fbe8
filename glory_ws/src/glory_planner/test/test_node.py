"""The planner node as a real process, driven in lockstep over /clock (use_sim_time)."""

import math

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from glory_msgs.msg import MotorCommand, PlannerStatus, TrackerStatus
from glory_sim.model import preset_quaternion
from glory_testing import script_path, wait_for
import numpy as np
import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger

pytestmark = pytest.mark.slow

NODE = script_path('glory_planner', 'planner_node.py')
COMMANDS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)


def stamp(t):
    sec = math.floor(t)
    return Time(sec=int(sec), nanosec=int(round((t - sec) * 1e9)))


class Driver:
    """Plays the lockstep simulator: publishes /clock, one step at a time, plus poses."""

    def __init__(self, ros_node):
        n = ros_node.node
        self.cmds = ros_node.collect(MotorCommand, '/glory/motor_cmd', COMMANDS)
        self.status = ros_node.collect(PlannerStatus, '/glory/planner/status')
        self.clock = n.create_publisher(Clock, '/clock', 10)
        self.pose = n.create_publisher(PoseStamped, '/glory/pose', 10)
        self.goal = n.create_publisher(PoseStamped, '/goal_pose', 10)
        self.tracker = n.create_publisher(TrackerStatus, '/glory/tracker/status', 10)
        self.diag = ros_node.collect(DiagnosticArray, '/diagnostics')
        self.quat = preset_quaternion('paper_6_1')  # the planner's default start orientation
        self.node = n
        self.k = 0
        self.pos = (0.0, 0.0)

    def matched(self):
        return (
            self.clock.get_subscription_count() > 0
            and self.goal.get_subscription_count() > 0
            and self.pose.get_subscription_count() > 0
            and self.cmds.subscription.get_publisher_count() > 0
        )

    def send_goal(self, x, y, frame='map'):
        msg = PoseStamped()
        msg.header.frame_id = frame
        msg.header.stamp = stamp(self.k * 0.01)
        msg.pose.position.x = x
        msg.pose.position.y = y
        self.goal.publish(msg)

    def start(self):
        """The node's timers start on the first /clock message: step until a command."""
        for _ in range(50):
            self.k += 1
            self.clock.publish(Clock(clock=stamp(self.k * 0.01)))
            try:
                self.cmds.wait(1, timeout=0.5)
                return
            except TimeoutError:
                pass

    def tick(self, n=1, poses=True, confidence=1.0):
        """Advance n steps; wait for each step's command (lockstep). A pose every third step
        at ``self.pos`` with a TrackerStatus of that position ``confidence``."""
        for _ in range(n):
            self.k += 1
            t = self.k * 0.01
            if poses and self.k % 3 == 0:
                p = PoseStamped()
                p.header.frame_id = 'map'
                p.header.stamp = stamp(t - 0.01)
                p.pose.position.x, p.pose.position.y = self.pos
                p.pose.position.z = 0.29
                o = p.pose.orientation
                o.w, o.x, o.y, o.z = self.quat
                self.pose.publish(p)
                # the tracker's status of the same image: a confident stripe orientation
                self.tracker.publish(
                    TrackerStatus(
                        header=p.header, orientation_confidence=0.9, confidence=confidence
                    )
                )
            want = len(self.cmds) + 1
            self.clock.publish(Clock(clock=stamp(t)))
            self.cmds.wait(want, timeout=10.0)


def test_lockstep_commands_goal_rejection_hold_and_stop(start_node, ros_node):
    proc = start_node(NODE, params={'use_sim_time': True, 'stop_answer_timeout': 3.0})
    proc.wait_log('planner ready')
    d = Driver(ros_node)
    wait_for(d.matched, 20)
    d.start()
    d.tick(30)
    cmds = d.cmds.messages
    seqs = [m.seq for m in cmds]
    # one command per clock step, consecutive seq from 0, stamped with the step's sim time
    assert seqs == list(range(len(cmds)))
    stamps = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in cmds]
    assert np.allclose(np.diff(stamps), 0.01, atol=1e-6)
    assert not any(np.any(m.direction) for m in cmds)  # no goal: hold

    # bad goals: rejected with the reason, the robot keeps holding
    for x, y, frame, words in [
        (math.nan, 1.0, 'map', 'not finite'),
        (9.0, 1.0, 'map', 'outside the arena'),
        (1.0, 1.0, 'odom', 'unknown'),
    ]:
        d.status.clear()
        d.send_goal(x, y, frame)
        wait_for(lambda w=words: any(w in s.text for s in d.status.messages), 10)
        rej = [s for s in d.status.messages if words in s.text]
        assert rej[0].phase == PlannerStatus.REJECTED
    n0 = len(d.cmds)
    d.tick(20)
    assert not any(np.any(m.direction) for m in d.cmds.messages[n0:])
    assert 'goal rejected' in proc.log()

    # a valid goal: the weights start moving
    d.send_goal(1.6, 2.4)
    wait_for(lambda: any('accepted' in s.text for s in d.status.messages), 10)
    n0 = len(d.cmds)
    d.tick(60)
    moving = d.cmds.messages[n0:]
    assert any(np.any(m.direction) for m in moving)
    # the goal's acceptance stamp (node clock = sim time) is in every status from now on
    acc = [s for s in d.status.messages if 'accepted' in s.text][0]
    t_acc = acc.goal_stamp.sec + acc.goal_stamp.nanosec * 1e-9
    assert 0.0 < t_acc <= d.k * 0.01
    # a bad goal while this one runs: reported once, the running goal keeps its phase
    d.status.clear()
    d.send_goal(9.0, 1.0)
    wait_for(lambda: any('rejected' in s.text for s in d.status.messages), 10)
    d.tick(30)
    rej = [s for s in d.status.messages if 'rejected' in s.text]
    assert len(rej) == 1 and rej[0].phase != PlannerStatus.REJECTED, rej
    assert 'running goal continues' in rej[0].text
    after = d.status.messages[d.status.messages.index(rej[0]) + 1 :]
    assert after and all(s.phase != PlannerStatus.REJECTED for s in after)
    assert all(s.goal_stamp == acc.goal_stamp for s in after)
    prev = np.zeros(4, int)
    for m in d.cmds.messages:
        assert not np.any(prev * np.asarray(m.direction) < 0)  # never a reversal
        prev = np.asarray(m.direction)

    # the pose stream goes silent: HOLDING (braking on dead reckoning), then resumes
    d.tick(80, poses=False)
    wait_for(
        lambda: d.status.messages and d.status.messages[-1].phase == PlannerStatus.HOLDING, 10
    )
    assert 'silent' in d.status.messages[-1].text
    d.tick(40)
    assert d.status.messages[-1].phase != PlannerStatus.HOLDING

    # stop service: decelerate and hold; it answers once the ball is at rest (issue 24)
    cli = ros_node.node.create_client(Trigger, '/glory_planner/stop')
    assert cli.wait_for_service(timeout_sec=10.0)
    fut = cli.call_async(Trigger.Request())
    d.tick(20)
    assert not fut.done()  # braking: no answer yet
    assert d.status.messages[-1].phase in (PlannerStatus.DECELERATING, PlannerStatus.HOLDING)
    for _ in range(100):
        if fut.done():
            break
        d.tick(10)
    assert fut.done() and fut.result().success, fut.result()
    assert fut.result().message.startswith('at rest: speed'), fut.result()
    assert d.status.messages[-1].phase == PlannerStatus.HOLDING
    # a stop while the poses are silent: the ball's state is unknown, a failure in 3 s
    d.tick(30, poses=False)
    fut = cli.call_async(Trigger.Request())
    for _ in range(300):
        if fut.done():
            break
        d.tick(10, poses=False)
    assert fut.done() and not fut.result().success, fut.result()
    assert 'not at rest 3 s after the stop' in fut.result().message, fut.result()
    assert 'state is unknown (pose stream silent' in fut.result().message, fut.result()
    d.tick(30)
    seqs = [m.seq for m in d.cmds.messages]
    assert seqs == list(range(len(seqs)))

    # the stripe orientations, paired with their TrackerStatus by stamp, were used
    vals = _diag(d)
    assert int(vals['orientation_fixes_used']) > 0 and int(vals['poses_unpaired']) == 0


def _diag(d, **tick):
    n = len(d.diag)
    d.tick(120, **tick)  # >= 1 s of sim time: one /diagnostics message
    wait_for(lambda: len(d.diag) > n, 10)
    return {kv.key: kv.value for kv in d.diag.messages[-1].status[0].values}


def test_low_confidence_fixes_are_not_acted_on(start_node, ros_node):
    """Issue 13 Sec. 6: PoseStamped + TrackerStatus pairs of a stripeless decoy (confidence
    0.2 < min_pose_confidence 0.35) are not used as the ball: no motion toward it, HOLDING
    with the reason, counted on /diagnostics; a confident fix is used."""
    proc = start_node(NODE, params={'use_sim_time': True})
    proc.wait_log('planner ready')
    d = Driver(ros_node)
    wait_for(lambda: d.matched() and d.tracker.get_subscription_count() > 0, 20)
    d.start()
    goal = (1.6, 2.4)
    d.send_goal(*goal)
    wait_for(lambda: any('accepted' in s.text for s in d.status.messages), 10)
    # only decoy fixes, next to the goal: nothing moves, the reason is reported
    d.pos = (1.4, 2.2)
    n0 = len(d.cmds)
    d.tick(60, confidence=0.2)
    assert not any(np.any(m.direction) for m in d.cmds.messages[n0:])
    last = d.status.messages[-1]
    assert last.phase == PlannerStatus.HOLDING, last
    assert 'low-confidence' in last.text and '0.20 < min_pose_confidence 0.35' in last.text
    vals = _diag(d, confidence=0.2)
    assert not any(np.any(m.direction) for m in d.cmds.messages[n0:])
    assert int(vals['poses_used']) == 0 and int(vals['poses_low_confidence']) >= 20, vals
    # the ball's confident fixes: the mission starts
    d.pos = (0.0, 0.0)
    n0 = len(d.cmds)
    d.tick(60)
    assert any(np.any(m.direction) for m in d.cmds.messages[n0:])
    assert d.status.messages[-1].phase != PlannerStatus.HOLDING
    # the decoy again: braking and holding on the estimate, which never jumps to the decoy
    d.pos = (1.4, 2.2)
    d.tick(60, confidence=0.2)
    wait_for(lambda: d.status.messages[-1].phase == PlannerStatus.HOLDING, 10)
    assert 'low-confidence' in d.status.messages[-1].text
    far = math.hypot(*goal) - 0.2
    known = [
        s.distance_remaining for s in d.status.messages if math.isfinite(s.distance_remaining)
    ]
    assert known and min(known) > far, min(known)
    assert 'low-confidence' in proc.log()


def test_help_and_bad_parameters(start_node):
    import subprocess
    import sys

    out = subprocess.run([sys.executable, str(NODE), '--help'], capture_output=True, text=True)
    assert out.returncode == 0 and 'strategy' in out.stdout
    for name, value in [
        ('strategy', 'warp'),
        ('brake_decel', -1.0),
        ('cruise_fraction', -3.0),
        ('status_rate', -1.0),
        ('diagnostics_period', 0.0),
    ]:
        proc = start_node(NODE, params={name: value})
        wait_for(lambda p=proc: not p.alive(), 30)
        assert proc.popen.returncode == 2, proc.log()
        lines = [ln for ln in proc.log().splitlines() if f"'{name}'" in ln]
        assert len(lines) == 1 and 'Traceback' not in proc.log(), proc.log()
    # an integer where a float is declared is accepted
    proc = start_node(NODE, params={'brake_decel': 1, 'step_rate': 50})
    proc.wait_log('planner ready', 30)
