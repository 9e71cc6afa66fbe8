"""The planner node's messages from the planner's state (rclpy messages, no node):
MotorCommand, PlannerStatus, the arena polygon, the accepted goal's route (nav_msgs/Path),
the orientation prior and the stop sequence (`StopPublisher`, which re-sends the last one);
and the stamp of a received message."""

from __future__ import annotations

import math

from geometry_msgs.msg import Point32, PolygonStamped, PoseStamped, QuaternionStamped
from glory_common.rotations import matrix_to_quat_wxyz
from glory_msgs.msg import MotorCommand, PlannerStatus, StopSequence
from nav_msgs.msg import Path
import numpy as np

from .outcomes import Phase
from .planner import Planner
from .stop_sequence import StopPlan


def status_message(
    pl: Planner,
    now: float,
    stamp,
    goal_stamp,
    rejected_text: str | None = None,
    request_stamp=None,
) -> PlannerStatus:
    """The planner's status; ``rejected_text``: a goal just refused, reported once. While
    another goal runs the status keeps that goal's phase (only the text tells).
    ``request_stamp``: the header stamp of the last /goal_pose answered (None: zero)."""
    s = pl.status(now)
    msg = PlannerStatus()
    msg.header.stamp = stamp
    msg.header.frame_id = pl.cfg.frame_id
    msg.phase = int(s.phase)
    msg.goal.x, msg.goal.y = s.goal
    msg.goal.z = pl.robot.R if math.isfinite(s.goal[0]) else math.nan
    msg.distance_remaining = s.distance_remaining
    msg.speed = s.speed
    msg.cross_track = s.cross_track
    msg.strategy = s.strategy
    msg.text = s.text
    if rejected_text is not None:
        if pl.running:
            msg.text = f'goal rejected: {rejected_text} (the running goal continues)'
        else:
            msg.phase = int(Phase.REJECTED)
            msg.text = f'goal rejected: {rejected_text}'
    if pl.goals.goal is not None:
        msg.goal_stamp = goal_stamp
    if request_stamp is not None:
        msg.request_stamp = request_stamp
    return msg


def arena_message(pl: Planner, stamp) -> PolygonStamped:
    """The arena polygon (map frame)."""
    msg = PolygonStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = pl.cfg.frame_id
    msg.polygon.points = [Point32(x=float(x), y=float(y), z=0.0) for x, y in pl.arena.vertices]
    return msg


def route_message(pl: Planner, stamp) -> Path:
    """The route of the goal the planner accepted last (it has accepted one), as it was asked
    (nav_msgs/Path, map frame): one pose per waypoint, path pose or goal, the ball's centre
    (z = R, orientation identity: the ball rolls any way), every header stamped ``stamp`` (the
    goal's acceptance, PlannerStatus.goal_stamp: a report matches route and goal by it)."""
    req = pl.goals.request
    msg = Path()
    msg.header.stamp = stamp
    msg.header.frame_id = pl.cfg.frame_id
    for x, y in req.points:
        p = PoseStamped()
        p.header = msg.header
        p.pose.position.x, p.pose.position.y, p.pose.position.z = x, y, float(pl.robot.R)
        p.pose.orientation.w = 1.0
        msg.poses.append(p)
    return msg


def prior_message(pl: Planner, stamp) -> QuaternionStamped | None:
    """The planner's orientation estimate (resolves the stripes' symmetry in the tracker);
    None before the first fix."""
    if not pl.est.initialised:
        return None
    w, x, y, z = matrix_to_quat_wxyz(pl.est.R)
    msg = QuaternionStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = pl.cfg.frame_id
    msg.quaternion.x, msg.quaternion.y, msg.quaternion.z, msg.quaternion.w = x, y, z, w
    return msg


def stop_message(plan: StopPlan | None, stamp, frame_id: str) -> StopSequence:
    """A stop sequence, or an empty one (clear: the robot holds on a loss)."""
    msg = StopSequence()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.direction = list(plan.direction) if plan is not None else []
    return msg


def motor_command(seq: int, stamp, direction: np.ndarray) -> MotorCommand:
    """One step's MotorCommand (``seq`` 0, 1, ... per tick)."""
    cmd = MotorCommand()
    cmd.header.stamp = stamp
    cmd.seq = seq
    cmd.direction = [int(d) for d in direction]
    return cmd


def stamp_seconds(msg) -> float:
    """Header stamp of a message, s."""
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


class StopPublisher:
    """Publishes stop sequences on ``pub`` (stop_worker.StopOutput), each stamped with the
    time of the snapshot it was computed from (``stamp_at(t)``: the node clock's message
    stamp of ``t`` s; the robot judges the sequence's age by it), keeps the last one to
    re-send (its stamp unchanged); nothing once ``closed`` (the node is shutting down)."""

    def __init__(self, pub, stamp_at, frame_id: str) -> None:
        self.pub, self.stamp_at, self.frame_id = pub, stamp_at, frame_id
        self.last: StopSequence | None = None
        self.closed = False

    def publish(self, plan: StopPlan | None, wall: float, t: float) -> None:
        if self.closed:
            return
        self.last = stop_message(plan, self.stamp_at(t), self.frame_id)
        self.pub.publish(self.last)

    def renew(self) -> None:
        if self.last is not None and not self.closed:
            self.pub.publish(self.last)
