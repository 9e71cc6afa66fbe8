"""System test of the navigation actions through the real graph (issue 15).

simulator (physics + rendered camera, lockstep) -> tracker -> planner -> simulator, as the
`sim-lockstep` profile starts them (test_system_closed_loop.py does the same); a test
rclpy ActionClient sends NavigateToPose, FollowWaypoints (4 waypoints, rolling through),
FollowPath (a figure-eight lap) and a cancel. Ground truth from /glory/sim/odom.
"""

from __future__ import annotations

import math

from action_msgs.msg import GoalStatus
from geometry_msgs.msg import PoseStamped
from glory_bringup.command_lines import substitute
from glory_bringup.profiles import load_profiles
from glory_msgs.action import FollowPath, FollowWaypoints, NavigateToPose
from glory_msgs.msg import PlannerStatus
from glory_testing import script_path, wait_for
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.action import ActionClient

#: the nodes of the sim-lockstep profile the test needs (not the markers), with its params
PROFILE = load_profiles()['sim-lockstep']
GRAPH = [n for n in PROFILE.nodes if n.name in ('sim', 'tracker', 'planner')]


def _params(node) -> dict:
    """The node's params with the profile's variables at their defaults, as bringup.py does."""
    return {
        k: substitute(v, PROFILE.variables, node.name) if isinstance(v, str) else v
        for k, v in node.params.items()
    }


def _t(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def _pose(x: float, y: float) -> PoseStamped:
    p = PoseStamped()
    p.header.frame_id = 'map'
    p.pose.position.x, p.pose.position.y = float(x), float(y)
    p.pose.orientation.w = 1.0
    return p


class Graph:
    def __init__(self, start_node, ros_node):
        self.odom = ros_node.collect(Odometry, '/glory/sim/odom', 100)
        self.status = ros_node.collect(PlannerStatus, '/glory/planner/status', 10)
        self.procs = [
            start_node(script_path(n.package, n.script), params=_params(n)) for n in GRAPH
        ]
        n = ros_node.node
        self.call = ros_node.call  # action requests from the spin thread (see RosNode.call)
        self.clients = {
            a: ActionClient(n, a, name)
            for a, name in (
                (NavigateToPose, '/navigate_to_pose'),
                (FollowWaypoints, '/follow_waypoints'),
                (FollowPath, '/follow_path'),
            )
        }
        for c in self.clients.values():
            assert c.wait_for_server(timeout_sec=60.0)
        # the planner holds until the tracker feeds it
        wait_for(lambda: self.odom.messages and _t(self.odom.messages[-1].header.stamp) > 1.0, 120)

    def sim_time(self) -> float:
        return _t(self.odom.messages[-1].header.stamp)

    def xy(self) -> np.ndarray:
        p = self.odom.messages[-1].pose.pose.position
        return np.array([p.x, p.y])

    def send(self, action, goal, feedback: list | None = None):
        fut = self.call(
            lambda: self.clients[action].send_goal_async(
                goal, feedback_callback=(feedback.append if feedback is not None else None)
            )
        )
        wait_for(fut.done, 60)
        handle = fut.result()
        assert handle.accepted
        return handle

    def result(self, handle, timeout: float = 400.0):
        fut = self.call(handle.get_result_async)
        wait_for(fut.done, timeout, 0.2)
        return fut.result()

    def alive(self):
        for p in self.procs:
            assert p.alive(), f'{p.name} died:\n{p.log()[-3000:]}'


@pytest.mark.slow
@pytest.mark.timeout(1500)
def test_actions_through_the_real_graph(start_node, ros_node):
    g = Graph(start_node, ros_node)

    # NavigateToPose: feedback, and the result's final error <= 2 cm by ground truth
    fb: list = []
    goal = NavigateToPose.Goal(pose=_pose(0.9, 1.0))
    res = g.result(g.send(NavigateToPose, goal, fb))
    assert res.status == GoalStatus.STATUS_SUCCEEDED, res.result.error_msg
    assert res.result.error_code == NavigateToPose.Result.NONE
    wait_for(lambda: g.sim_time() > _t(g.odom.messages[-1].header.stamp) - 1, 10)
    err = float(np.hypot(*(g.xy() - (0.9, 1.0))))
    print(
        f'NavigateToPose: final error {err * 100:.2f} cm (ground truth), '
        f'{res.result.final_error * 100:.2f} cm (planner), feedback {len(fb)}'
    )
    assert err <= 0.02 and len(fb) > 5
    assert fb[-1].feedback.distance_remaining < fb[0].feedback.distance_remaining

    # FollowWaypoints through 4 waypoints without stopping
    wps = [(1.4, 1.0), (1.5, 1.6), (1.0, 1.9), (0.5, 1.5)]  # turns < sharp_turn: no stop
    t0 = g.sim_time()
    res = g.result(
        g.send(
            FollowWaypoints,
            FollowWaypoints.Goal(
                poses=[_pose(*w) for w in wps], stop_at_waypoints=False, tolerance=0.02
            ),
        )
    )
    assert res.status == GoalStatus.STATUS_SUCCEEDED, res.result.error_msg
    assert list(res.result.reached_waypoints) == [0, 1, 2, 3], res.result
    msgs = [m for m in g.odom.messages if _t(m.header.stamp) >= t0]
    xy = np.array([[m.pose.pose.position.x, m.pose.pose.position.y] for m in msgs])
    dmin = [float(np.min(np.hypot(*(xy - w).T))) for w in wps]
    v = np.array([math.hypot(m.twist.twist.linear.x, m.twist.twist.linear.y) for m in msgs])
    i0, i3 = (int(np.argmin(np.hypot(*(xy - w).T))) for w in (wps[0], wps[3]))
    print(
        f'FollowWaypoints: closest passes {np.round(np.array(dmin) * 100, 2)} cm, '
        f'slowest between the first and the last {v[i0:i3].min():.3f} m/s'
    )
    assert max(dmin) <= 0.03
    assert v[i0:i3].min() > 0.01  # rolled through: never at rest (slow at the corners)

    # FollowPath: one figure-eight lap (1.6 m x 0.8 m), cross-track RMS <= 2 cm on odom
    a, c = 0.8, np.array([0.8, 1.2])
    here = g.xy()
    t = np.linspace(0.0, 2.0 * math.pi, 401)
    lap = np.stack([c[0] + a * np.sin(t), c[1] + 0.5 * a * np.sin(2.0 * t)], axis=1)
    goal = FollowPath.Goal(max_speed=0.15)
    goal.path.header.frame_id = 'map'
    goal.path.poses = [_pose(*p) for p in lap]
    t0 = g.sim_time()
    handle = g.send(FollowPath, goal)
    res = g.result(handle)
    assert res.status == GoalStatus.STATUS_SUCCEEDED, res.result.error_msg
    msgs = [m for m in g.odom.messages if _t(m.header.stamp) >= t0]
    xy = np.array([[m.pose.pose.position.x, m.pose.pose.position.y] for m in msgs])
    # skip the approach from where the ball was to the path's start
    start = (
        int(np.argmax(np.hypot(*(xy - lap[0]).T) < 0.03))
        if np.hypot(*(here - lap[0])) > 0.03
        else 0
    )  # noqa: E501
    dense = np.concatenate([lap[:-1] + f * np.diff(lap, axis=0) for f in np.linspace(0, 1, 10)])
    d = np.min(
        np.hypot(xy[start:, None, 0] - dense[None, :, 0], xy[start:, None, 1] - dense[None, :, 1]),
        axis=1,
    )
    rms = float(np.sqrt(np.mean(d**2)))
    print(
        f'FollowPath figure-eight: cross-track RMS {rms * 100:.2f} cm, max {d.max() * 100:.2f} cm'
    )
    assert rms <= 0.02

    # cancel mid-way: brakes, holds, CANCELED once below the reached speed
    handle = g.send(NavigateToPose, NavigateToPose.Goal(pose=_pose(1.8, 2.6)))
    wait_for(lambda: g.status.messages[-1].speed > 0.15, 120, 0.1)
    cfut = g.call(handle.cancel_goal_async)
    wait_for(cfut.done, 60)
    res = g.result(handle)
    assert res.status == GoalStatus.STATUS_CANCELED, res.result.error_msg
    v = g.odom.messages[-1].twist.twist.linear
    assert math.hypot(v.x, v.y) < 0.02
    assert g.status.messages[-1].phase == PlannerStatus.HOLDING
    # cancel of a finished goal: refused by the server, nothing breaks
    cfut = g.call(handle.cancel_goal_async)
    wait_for(cfut.done, 60)
    assert len(cfut.result().goals_canceling) == 0
    g.alive()
