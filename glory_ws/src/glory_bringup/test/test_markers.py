"""Markers: geometry (pure) and the node as a process."""

from pathlib import Path as FilePath
import time

from geometry_msgs.msg import PoseStamped
from glory_bringup.view.markers import SPOKES, MarkerOptions, PathTrace, ball_geometry
from glory_common.qos import LATCHED
from glory_msgs.msg import WeightState
from glory_testing import wait_for
from nav_msgs.msg import Path
import numpy as np
import pytest
from visualization_msgs.msg import MarkerArray

NODE = FilePath(__file__).parents[1] / 'scripts' / 'markers_node.py'
CONFIG = FilePath(__file__).parents[1] / 'config' / 'markers.yaml'


def test_spokes_are_a_tetrahedron():
    dots = SPOKES @ SPOKES.T
    assert np.allclose(np.diag(dots), 1.0)
    assert np.allclose(dots[~np.eye(4, dtype=bool)], -1.0 / 3.0)  # 109.47 deg, Eq. (31)
    assert np.allclose(SPOKES.sum(axis=0), 0.0)


def test_geometry_follows_the_orientation():
    opts = MarkerOptions()
    c = np.array([1.0, 2.0, 0.29])
    yaw = np.pi / 2  # quaternion (x, y, z, w) of 90 deg about z: paper_6_1 preset
    q = (0.0, 0.0, np.sin(yaw / 2), np.cos(yaw / 2))
    geo = ball_geometry(c, q, [0.05, 0.1, 0.15, 0.2], opts)
    # stripe a: body normal (1,0,0) -> map (0,1,0): the circle lies in the plane y = 2
    a = geo.stripes[0]
    assert np.allclose(np.linalg.norm(a - c, axis=1), 0.29)
    assert np.allclose(a[:, 1], 2.0)
    # spoke 2 (2*sqrt(2)/3, 0, -1/3) -> (0, 2*sqrt(2)/3, -1/3) in map (shared convention)
    s2 = (geo.spokes[1, 1] - c) / opts.spoke_length
    assert np.allclose(s2, [0.0, 2 * np.sqrt(2) / 3, -1 / 3])
    assert np.allclose(np.linalg.norm(geo.weights - c, axis=1), [0.05, 0.1, 0.15, 0.2])


def test_path_keeps_spaced_points_and_rejects_nan():
    trace = PathTrace(MarkerOptions(path_min_step=0.01, path_max_points=10))
    for x in np.arange(0, 0.2, 0.001):
        trace.add((x, 0.0, 0.29))
    assert len(trace.points) <= 10
    assert trace.add((np.nan, 0, 0)) is False
    with pytest.raises(ValueError):
        MarkerOptions(shell_radius=0)


def test_the_route_draws_the_waypoints_whatever_the_goal_came_by():
    from glory_bringup.view.scene import SceneState

    scene = SceneState()
    scene.on_pose((0.2, 0.3, 0.29), (0.0, 0.0, 0.0, 1.0))
    # a FollowWaypoints goal: no /goal_pose, only the planner's route
    assert scene.on_route([(1.0, 0.5), (1.2, 1.5), (0.4, 2.0)])
    by = {(i.name, i.index): i for i in scene.items(with_static=False)}
    line = by[('planned_line', 0)].shape.points
    assert np.allclose(line[:, :2], [(0.2, 0.3), (1.0, 0.5), (1.2, 1.5), (0.4, 2.0)])
    assert np.allclose(by[('goal', 0)].shape.centre[:2], (0.4, 2.0))
    assert {('waypoints', 0), ('waypoints', 1)} <= set(by) and ('waypoints', 2) not in by
    # a topic goal, then the planner's echo of it: one straight line from where the ball was
    scene.on_pose((0.5, 0.5, 0.29), (0.0, 0.0, 0.0, 1.0))
    scene.on_goal(1.6, 2.4)
    scene.on_pose((0.6, 0.7, 0.29), (0.0, 0.0, 0.0, 1.0))
    assert scene.on_route([(1.6, 2.4)])
    by = {(i.name, i.index): i for i in scene.items(with_static=False)}
    assert np.allclose(by[('planned_line', 0)].shape.points[:, :2], [(0.5, 0.5), (1.6, 2.4)])
    assert not any(name == 'waypoints' for name, _ in by)
    # refused, the drawn route kept: empty, non-finite
    assert not scene.on_route([]) and not scene.on_route([(float('nan'), 1.0)])
    assert scene.rejected == 2 and np.allclose(scene.goal[:2], (1.6, 2.4))


@pytest.mark.slow
def test_node_publishes_ball_stripes_spokes_weights_goal_line_path(start_node, ros_node):
    proc = start_node(NODE, ros_args=['--params-file', str(CONFIG)])
    proc.wait_log('markers ready', 20)
    n = ros_node.node
    pose_pub = n.create_publisher(PoseStamped, '/glory/pose', 10)
    goal_pub = n.create_publisher(PoseStamped, '/goal_pose', 10)
    w_pub = n.create_publisher(WeightState, '/glory/weights', 10)
    out = ros_node.collect(MarkerArray, '/glory/markers', 10)
    wait_for(lambda: min(p.get_subscription_count() for p in (pose_pub, goal_pub, w_pub)), 20)
    for i in range(5):
        msg = PoseStamped()
        msg.header.frame_id = 'map'
        msg.pose.position.x, msg.pose.position.z = 0.1 * i, 0.29
        msg.pose.orientation.w = 1.0
        pose_pub.publish(msg)
        time.sleep(0.05)

    def at(x):
        return any(
            m.ns == 'ball' and abs(m.pose.position.x - x) < 1e-9
            for arr in out.messages
            for m in arr.markers
        )

    wait_for(lambda: at(0.4), 15)
    w_pub.publish(WeightState(position=[0.1, 0.12, 0.14, 0.16]))
    bad = PoseStamped()
    bad.pose.position.x = float('nan')
    pose_pub.publish(bad)  # ignored, never drawn
    goal = PoseStamped()
    goal.pose.position.x, goal.pose.position.y = 1.6, 2.4
    goal_pub.publish(goal)

    def complete():
        for arr in out.messages:
            names = {m.ns for m in arr.markers}
            if {'ball', 'stripes', 'spokes', 'weights', 'goal', 'planned_line', 'path'} <= names:
                return arr
        return None

    arr = wait_for(complete, 15)
    by = {(m.ns, m.id): m for m in arr.markers}
    assert by[('ball', 0)].pose.position.x == pytest.approx(0.4)
    assert by[('goal', 0)].pose.position.y == pytest.approx(2.4)
    assert len(by[('path', 0)].points) == 5
    assert {'arena', 'floor_grid', 'camera_fov'} <= {m.ns for m in arr.markers}
    line = by[('planned_line', 0)].points
    assert (line[0].x, line[1].x, line[1].y) == pytest.approx((0.4, 1.6, 2.4))
    assert all(m.header.frame_id == 'map' for m in arr.markers)
    # a route (as the planner latches it for FollowWaypoints): drawn through its waypoints
    route_pub = n.create_publisher(Path, '/glory/planner/route', LATCHED)
    route = Path()
    route.header.frame_id = 'map'
    for x, y in ((1.0, 0.5), (1.2, 1.5)):
        ps = PoseStamped()
        ps.pose.position.x, ps.pose.position.y = x, y
        route.poses.append(ps)
    route_pub.publish(route)

    def through_route():
        for arr in reversed(out.messages):
            for m in arr.markers:
                if m.ns == 'planned_line' and len(m.points) == 3:
                    return m
        return None

    line = wait_for(through_route, 15).points
    assert [c for p in line[1:] for c in (p.x, p.y)] == pytest.approx([1.0, 0.5, 1.2, 1.5])


def test_spokes_and_radius_come_from_the_model():
    from glory_sim.model.geometry import SPOKES as MODEL_SPOKES
    from glory_sim.model.params import RobotParams

    assert np.array_equal(SPOKES, np.array(MODEL_SPOKES))
    assert MarkerOptions().shell_radius == RobotParams().shell_radius
    assert MarkerOptions().spoke_length == RobotParams().travel_max


def test_zero_quaternion_draws_the_identity_orientation():
    geo = ball_geometry((0, 0, 0.29), (0, 0, 0, 0), None, MarkerOptions())
    assert np.allclose(geo.spokes[0, 1], [0, 0, 0.29 + MarkerOptions().spoke_length])


@pytest.mark.slow
@pytest.mark.parametrize('bad', ['shell_radius:=-1', 'path_max_points:=-3', 'rate:=0'])
def test_out_of_range_parameter_is_one_line_and_exit_2(start_node, bad):
    proc = start_node(NODE, ros_args=['-p', bad])
    wait_for(lambda: not proc.alive(), 30)
    assert proc.popen.returncode == 2, proc.log()
    name = bad.split(':=')[0]
    lines = [ln for ln in proc.log().splitlines() if name in ln]
    assert len(lines) == 1 and 'allowed' in lines[0], proc.log()
    assert 'Traceback' not in proc.log()
