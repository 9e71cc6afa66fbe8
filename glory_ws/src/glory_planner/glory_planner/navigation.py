"""The navigation actions' side of the planner node: goal messages -> `GoalRequest`, the
running goals, their feedback and results (rclpy messages, no node).

`request_of` translates NavigateToPose / FollowWaypoints / FollowPath goals; `RunningGoal`
is one accepted action goal waiting for its end; `feedback_of` and `result_of` fill the
messages from the planner's state. The node (planner_node.py) owns the ActionServers.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math

from builtin_interfaces.msg import Duration
from glory_common.rotations import matrix_to_quat_wxyz
from glory_msgs.action import FollowPath, FollowWaypoints, NavigateToPose

from .goals import GoalKind, GoalRequest
from .outcomes import GoalError
from .planner import Planner

#: (action type, relative action name)
ACTIONS = (
    (NavigateToPose, 'navigate_to_pose'),
    (FollowWaypoints, 'follow_waypoints'),
    (FollowPath, 'follow_path'),
)


def duration_msg(seconds: float) -> Duration:
    """builtin_interfaces/Duration of ``seconds`` (non-finite or negative -> 0)."""
    s = seconds if math.isfinite(seconds) and seconds > 0 else 0.0
    sec = int(s)
    return Duration(sec=sec, nanosec=int((s - sec) * 1e9))


def request_of(action, goal) -> GoalRequest:
    """The planner's request for an action goal message."""
    if action is NavigateToPose:
        p = goal.pose.pose.position
        return GoalRequest.pose(
            float(p.x),
            float(p.y),
            goal.pose.header.frame_id,
            tolerance=float(goal.tolerance),
            max_speed=float(goal.max_speed),
        )
    if action is FollowWaypoints:
        poses = list(goal.poses)
        return GoalRequest(
            GoalKind.WAYPOINTS,
            tuple((float(q.pose.position.x), float(q.pose.position.y)) for q in poses),
            tuple(q.header.frame_id for q in poses),
            tolerance=float(goal.tolerance),
            max_speed=float(goal.max_speed),
            stop_at_waypoints=bool(goal.stop_at_waypoints),
        )
    poses = list(goal.path.poses)
    return GoalRequest(
        GoalKind.PATH,
        tuple((float(q.pose.position.x), float(q.pose.position.y)) for q in poses),
        tuple(q.header.frame_id for q in poses),
        tolerance=float(goal.tolerance),
        max_speed=float(goal.max_speed),
        path_frame=goal.path.header.frame_id,
    )


@dataclass
class RunningGoal:
    """An accepted action goal until it ends (reached, canceled, preempted, stopped)."""

    action: type
    handle: object
    goal_id: int
    t_start: float  # s, node clock
    done: object  # rclpy.task.Future, set to (GoalError, text) at the end
    cancel_requested: bool = False
    reached: list[int] = field(default_factory=list)
    missed: list[int] = field(default_factory=list)
    final_error: float = math.nan
    t_end: float = math.nan

    def snapshot(self, planner: Planner, now: float, finished: bool) -> None:
        """Keep the goal's figures while it is the planner's goal."""
        goals = planner.goals
        pr = goals.progress
        if pr is not None and not planner.phases.stopping:
            self.reached = pr.reached
            self.missed = pr.missed(finished)
        if goals.goal is not None and planner.est.initialised:
            g = goals.request.points[-1] if goals.request else goals.goal
            p = planner.est.position
            self.final_error = math.hypot(g[0] - p[0], g[1] - p[1])
        self.t_end = now


def feedback_of(run: RunningGoal, planner: Planner, now: float, stamp, frame_id: str):
    """The action's feedback from the planner's state."""
    fb = run.action.Feedback()
    est = planner.est
    fb.current_pose.header.stamp = stamp
    fb.current_pose.header.frame_id = frame_id
    if est.initialised:
        fb.current_pose.pose.position.x = float(est.position[0])
        fb.current_pose.pose.position.y = float(est.position[1])
        fb.current_pose.pose.position.z = float(planner.robot.R)
        w, x, y, z = matrix_to_quat_wxyz(est.R)
        o = fb.current_pose.pose.orientation
        o.w, o.x, o.y, o.z = w, x, y, z
    st = planner.status(now)
    pr = planner.goals.progress
    fb.distance_remaining = float(
        pr.distance_remaining if pr is not None else st.distance_remaining
    )
    fb.speed = float(st.speed)
    fb.cross_track = float(st.cross_track)
    fb.navigation_time = duration_msg(now - run.t_start)
    fb.estimated_time_remaining = duration_msg(planner.eta())
    fb.phase = int(st.phase)
    if run.action is FollowWaypoints and pr is not None:
        fb.current_waypoint = pr.current_waypoint
    if run.action is FollowPath and pr is not None:
        fb.distance_along_path = float(pr.s)
    return fb


def result_of(action, error: GoalError, text: str, run: RunningGoal | None = None):
    """The action's result: error code and message, and the goal's figures when it ran."""
    res = action.Result()
    res.error_code = int(error)
    res.error_msg = text
    if run is not None:
        res.final_error = float(run.final_error)
        res.total_elapsed_time = duration_msg(run.t_end - run.t_start)
        if action is FollowWaypoints:
            res.reached_waypoints = run.reached
            res.missed_waypoints = run.missed
    else:
        res.final_error = math.nan
    return res


def serve_actions(node, execute_for, cancel) -> list:
    """One rclpy ActionServer per entry of `ACTIONS` on ``node``: ``execute_for(action)`` is
    its execute coroutine function, ``cancel(handle)`` its cancel callback; every goal is
    taken (the planner judges it), in a reentrant group (an execute coroutine waits while the
    step timer runs)."""
    from rclpy.action import ActionServer, GoalResponse
    from rclpy.callback_groups import ReentrantCallbackGroup

    group = ReentrantCallbackGroup()
    return [
        ActionServer(
            node,
            action,
            name,
            execute_callback=execute_for(action),
            goal_callback=lambda _goal: GoalResponse.ACCEPT,
            cancel_callback=cancel,
            callback_group=group,
        )
        for action, name in ACTIONS
    ]
