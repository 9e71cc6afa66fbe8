"""The navigation actions of the planner node as a real process (lockstep /clock driven by
the test): bad goals end ABORTED with the error code and the reason (and the planner keeps
running), every accepted goal's route is published latched on glory/planner/route (its
points, stamped with its goal_stamp), cancel ends CANCELED once the ball is at rest, cancel of
a finished goal is refused, the arena is latched on glory/arena, and docs/topics.md lists
every topic and action of the node."""

import math
from pathlib import Path

from action_msgs.msg import GoalStatus
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PolygonStamped, PoseStamped
from glory_msgs.action import FollowPath, FollowWaypoints, NavigateToPose
from glory_msgs.msg import MotorCommand, PlannerStatus
from glory_testing import script_path, wait_for
from nav_msgs.msg import Path as RoutePath
import pytest
from rclpy.action import ActionClient
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

pytestmark = pytest.mark.slow

CONTRACT = Path(__file__).parents[4] / 'docs' / 'topics.md'

NODE = script_path('glory_planner', 'planner_node.py')
COMMANDS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)


def stamp(t):
    sec = math.floor(t)
    return Time(sec=int(sec), nanosec=int(round((t - sec) * 1e9)))


def pose(x, y, frame='map'):
    p = PoseStamped()
    p.header.frame_id = frame
    p.pose.position.x, p.pose.position.y = float(x), float(y)
    return p


def step_clock(clock, poses, k, wait=None):
    """One simulated step: /clock advanced by 0.01 s, a pose of the still ball every third
    step; ``wait()`` after publishing (e.g. for the step's command)."""
    k[0] += 1
    t = k[0] * 0.01
    if k[0] % 3 == 0:
        p = pose(0.5, 0.5)
        p.header.stamp = stamp(t - 0.01)
        p.pose.orientation.w = 1.0
        poses.publish(p)
    clock.publish(Clock(clock=stamp(t)))
    if wait is not None:
        wait()


def test_action_goals_bad_input_cancel_and_arena(start_node, ros_node):
    proc = start_node(NODE, params={'use_sim_time': True})
    proc.wait_log('planner ready')
    n = ros_node.node
    cmds = ros_node.collect(MotorCommand, '/glory/motor_cmd', COMMANDS)
    status = ros_node.collect(PlannerStatus, '/glory/planner/status')
    arena = ros_node.collect(PolygonStamped, '/glory/arena', LATCHED)
    clock = n.create_publisher(Clock, '/clock', 10)
    poses = n.create_publisher(PoseStamped, '/glory/pose', 10)
    clients = {
        a: ActionClient(n, a, name)
        for a, name in [
            (NavigateToPose, '/navigate_to_pose'),
            (FollowWaypoints, '/follow_waypoints'),
            (FollowPath, '/follow_path'),
        ]
    }
    for c in clients.values():
        assert c.wait_for_server(timeout_sec=30.0)
    wait_for(lambda: clock.get_subscription_count() > 0 and poses.get_subscription_count(), 20)
    wait_for(lambda: arena.messages, 20)
    assert len(arena.messages[0].polygon.points) >= 3
    k = [0]

    def next_command():
        try:
            cmds.wait(len(cmds) + 1, timeout=0.5)
        except TimeoutError:
            pass

    def tick(steps=1):
        for _ in range(steps):
            step_clock(clock, poses, k, next_command)

    tick(60)

    def run(action, goal, steps=30):
        fut = ros_node.call(lambda: clients[action].send_goal_async(goal))
        wait_for(fut.done, 20)
        handle = fut.result()
        assert handle.accepted
        res = ros_node.call(handle.get_result_async)
        for _ in range(200):
            if res.done():
                break
            tick(steps)
        assert res.done()
        return handle, res.result()

    path = FollowPath.Goal()
    path.path.header.frame_id = 'odom'
    path.path.poses = [pose(1.0, 1.0), pose(1.2, 1.0)]
    far = FollowWaypoints.Goal(poses=[pose(1.0, 1.0), pose(9.0, 1.0)])
    many = FollowWaypoints.Goal(poses=[pose(1.0, 1.0)] * 10**4)
    bad = [
        (FollowWaypoints, FollowWaypoints.Goal(), NavigateToPose.Result.EMPTY, 'given'),
        (FollowPath, path, FollowPath.Result.UNKNOWN_FRAME, "path frame 'odom'"),
        (
            NavigateToPose,
            NavigateToPose.Goal(pose=pose(math.nan, 1.0)),
            NavigateToPose.Result.NOT_FINITE,
            'not finite',
        ),
        (
            NavigateToPose,
            NavigateToPose.Goal(pose=pose(1.0, 1.0, '')),
            NavigateToPose.Result.UNKNOWN_FRAME,
            'unknown',
        ),
        (FollowWaypoints, far, FollowWaypoints.Result.OUTSIDE_ARENA, 'waypoint 1'),
        (FollowWaypoints, many, FollowWaypoints.Result.TOO_MANY_POINTS, '10000'),
        (
            NavigateToPose,
            NavigateToPose.Goal(pose=pose(1.0, 1.0), max_speed=-1.0),
            NavigateToPose.Result.INVALID_SPEED,
            'max_speed',
        ),
    ]
    for action, goal, code, words in bad:
        status.clear()
        _, res = run(action, goal, steps=5)
        assert res.status == GoalStatus.STATUS_ABORTED
        assert res.result.error_code == code and words in res.result.error_msg, res.result
        wait_for(lambda w=words: any(w in s.text for s in status.messages), 10)
    assert proc.alive()

    # every accepted goal: its route, latched, stamped with the goal_stamp of its statuses
    routes = ros_node.collect(RoutePath, '/glory/planner/route', LATCHED)
    wps = [(0.7, 0.6), (0.9, 0.8), (1.1, 0.7)]
    path = FollowPath.Goal()
    path.path.header.frame_id = 'map'
    path_pts = [(0.6 + 0.05 * k, 0.4 + 0.01 * k) for k in range(8)]
    path.path.poses = [pose(*p) for p in path_pts]
    goal = NavigateToPose.Goal(pose=pose(1.5, 1.5))  # canceled below
    accepted = [
        (FollowWaypoints, FollowWaypoints.Goal(poses=[pose(*w) for w in wps]), wps),
        (FollowPath, path, path_pts),
        (NavigateToPose, goal, [(1.5, 1.5)]),
    ]
    for action, sent, points in accepted:
        before = len(routes)
        fut = ros_node.call(lambda a=action, g=sent: clients[a].send_goal_async(g))
        wait_for(fut.done, 20)
        handle = fut.result()
        assert handle.accepted
        wait_for(lambda b=before: len(routes) > b, 20)
        route = routes.messages[-1]
        assert [(p.pose.position.x, p.pose.position.y) for p in route.poses] == points
        assert route.header.frame_id == 'map' and all(
            p.header.frame_id == 'map' for p in route.poses
        )
        wait_for(lambda r=route: any(s.goal_stamp == r.header.stamp for s in status.messages), 20)
        tick(5)
    late = ros_node.collect(RoutePath, '/glory/planner/route', LATCHED)  # a late joiner
    wait_for(lambda: late.messages, 20)
    assert [(p.pose.position.x, p.pose.position.y) for p in late.messages[-1].poses] == [
        (1.5, 1.5)
    ]

    # the NavigateToPose goal, canceled: CANCELED once the (here still) ball is at rest
    tick(50)
    cancel = ros_node.call(handle.cancel_goal_async)
    wait_for(cancel.done, 20)
    res = ros_node.call(handle.get_result_async)
    for _ in range(100):
        if res.done():
            break
        tick(10)
    assert res.result().status == GoalStatus.STATUS_CANCELED
    assert res.result().result.error_code == NavigateToPose.Result.CANCELED
    tick(20)
    assert status.messages[-1].phase == PlannerStatus.HOLDING
    # cancel of the finished goal: refused, nothing breaks
    cancel = ros_node.call(handle.cancel_goal_async)
    wait_for(cancel.done, 20)
    assert len(cancel.result().goals_canceling) == 0
    tick(20)
    assert proc.alive()
    _in_the_contract(n)


def _in_the_contract(node) -> None:
    """docs/topics.md lists every topic the planner publishes or subscribes, and its actions."""
    doc = CONTRACT.read_text()
    found = node.get_publisher_names_and_types_by_node('glory_planner', '/')
    found += node.get_subscriber_names_and_types_by_node('glory_planner', '/')
    names = {name for name, _types in found}
    assert {'/glory/planner/route', '/glory/motor_cmd', '/goal_pose'} <= names, names
    missing = set()
    for name, _types in found:
        if name in ('/rosout', '/parameter_events'):
            continue
        if '/_action/' in name:
            entry = f'`{name.split("/_action/")[0].lstrip("/")}` (action)'
        else:
            entry = f'`{name}`'
        if entry not in doc:
            missing.add(entry)
    assert not missing, f'not in {CONTRACT}: {sorted(missing)}'


def test_commands_going_nowhere_hold_with_an_error(start_node, ros_node):
    """Issue 13: no subscriber on glory/motor_cmd -> HOLDING and ERROR on /diagnostics; a
    subscriber again -> the goal resumes."""
    import time

    from diagnostic_msgs.msg import DiagnosticArray

    proc = start_node(NODE, params={'use_sim_time': True, 'sink_timeout': 0.3})
    proc.wait_log('planner ready')
    n = ros_node.node
    status = ros_node.collect(PlannerStatus, '/glory/planner/status')
    diag = ros_node.collect(DiagnosticArray, '/diagnostics')
    clock = n.create_publisher(Clock, '/clock', 10)
    poses = n.create_publisher(PoseStamped, '/glory/pose', 10)
    goals = n.create_publisher(PoseStamped, '/goal_pose', 10)
    wait_for(lambda: clock.get_subscription_count() and goals.get_subscription_count(), 20)
    k = [0]

    def run(steps):
        for _ in range(steps):
            step_clock(clock, poses, k, lambda: time.sleep(0.002))

    run(50)
    goals.publish(pose(1.5, 1.5))
    wait_for(lambda: any('accepted' in s.text for s in status.messages), 10)
    for _ in range(20):
        run(50)
        if status.messages and 'go nowhere' in status.messages[-1].text:
            break
    assert status.messages[-1].phase == PlannerStatus.HOLDING
    assert 'no subscriber on glory/motor_cmd' in status.messages[-1].text
    run(150)
    wait_for(lambda: any(m.status[0].level == b'\x02' for m in diag.messages), 10)
    assert 'no subscriber' in proc.log()
    cmds = ros_node.collect(MotorCommand, '/glory/motor_cmd', COMMANDS)
    wait_for(lambda: cmds.subscription.get_publisher_count() > 0, 10)
    for _ in range(20):
        run(50)
        if status.messages[-1].phase != PlannerStatus.HOLDING:
            break
    assert status.messages[-1].phase != PlannerStatus.HOLDING, status.messages[-1].text
    assert proc.alive()
