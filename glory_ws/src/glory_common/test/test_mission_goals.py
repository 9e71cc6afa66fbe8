"""Goals of a mission from its messages, whatever their source (pure; issue 27 section 1).

Messages are rclpy's own classes, built as the planner and the action servers publish them:
the README's case (a topic goal, then a NavigateToPose goal that SUCCEEDED), a rejected topic
goal and a rejected action goal with the planner's reason, FollowWaypoints (one goal per
waypoint), FollowPath (the planner's cross-track), a goal pre-empted by the next, a moving
goal, and the same position sent twice; the route the planner published (glory/planner/route)
gives every waypoint its position and a goal its end.
"""

import math

from action_msgs.msg import GoalInfo, GoalStatus, GoalStatusArray
from geometry_msgs.msg import PoseStamped
from glory_common import mission_goals as mg
from glory_common.mission_goals import GoalLog
from glory_msgs.action import FollowPath, FollowWaypoints, NavigateToPose
from glory_msgs.msg import PlannerStatus
from nav_msgs.msg import Path

S = 1_000_000_000  # ns per s


def _time(t: float):
    from builtin_interfaces.msg import Time

    return Time(sec=int(t), nanosec=int(round((t - int(t)) * 1e9)))


def pose(x: float, y: float, t: float = 0.0) -> PoseStamped:
    p = PoseStamped()
    p.header.frame_id = 'map'
    p.header.stamp = _time(t)
    p.pose.position.x, p.pose.position.y = x, y
    return p


def status(phase: int, x: float, y: float, stamp: float, text: str = '', ct: float = 0.0):
    s = PlannerStatus(phase=phase, text=text, cross_track=ct)
    s.goal.x, s.goal.y = x, y
    s.goal_stamp = _time(stamp)
    return s


def action_status(uid: int, accepted: float, state: int) -> GoalStatusArray:
    info = GoalInfo(stamp=_time(accepted))
    info.goal_id.uuid = [uid] * 16
    return GoalStatusArray(status_list=[GoalStatus(goal_info=info, status=state)])


def feedback(action, uid: int, **fields):
    fb = action.Impl.FeedbackMessage()
    fb.goal_id.uuid = [uid] * 16
    for k, v in fields.items():
        setattr(fb.feedback, k, v)
    return fb


def route(points, stamp: float) -> Path:
    """The planner's glory/planner/route: one pose per point, stamped with the goal_stamp."""
    msg = Path()
    msg.header.frame_id = 'map'
    msg.header.stamp = _time(stamp)
    msg.poses = [pose(x, y, stamp) for x, y in points]
    return msg


def test_constants_are_the_messages_own():
    assert (mg.PHASE_REACHED, mg.PHASE_REJECTED) == (PlannerStatus.REACHED, PlannerStatus.REJECTED)
    assert (mg.STATUS_SUCCEEDED, mg.STATUS_CANCELED, mg.STATUS_ABORTED) == (
        GoalStatus.STATUS_SUCCEEDED,
        GoalStatus.STATUS_CANCELED,
        GoalStatus.STATUS_ABORTED,
    )


def test_a_topic_goal_then_a_navigate_to_pose_goal_each_with_its_own_verdict():
    """The README's case: the action goal SUCCEEDED; it is not judged against the topic goal."""
    log = GoalLog()
    log.add('/goal_pose', 1 * S, pose(0.6, -0.4, 1.0))
    for t in (1.1, 2.0, 3.0):
        log.add('/glory/planner/status', int(t * S), status(2, 0.6, -0.4, 1.05))
    log.add('/glory/planner/status', 4 * S, status(4, 0.6, -0.4, 1.05))
    a = '/navigate_to_pose/_action/status'
    log.add(a, 6 * S, action_status(7, 6.0, GoalStatus.STATUS_EXECUTING))
    for t in (6.1, 7.0, 8.0):
        log.add('/glory/planner/status', int(t * S), status(2, 1.0, 0.5, 6.02))
        log.add('/navigate_to_pose/_action/feedback', int(t * S), feedback(NavigateToPose, 7))
    log.add('/glory/planner/status', 9 * S, status(4, 1.0, 0.5, 6.02))
    log.add(a, int(9.1 * S), action_status(7, 6.0, GoalStatus.STATUS_SUCCEEDED))
    first, second = log.goals()
    assert (first.source, first.x, first.y, first.verdict, first.outcome) == (
        'topic /goal_pose',
        0.6,
        -0.4,
        'accepted',
        'reached',
    )
    assert first.log_ns == 1 * S and first.end_ns == 4 * S and first.sent_stamp_s == 1.0
    assert (second.source, second.x, second.y, second.outcome) == (
        'navigate_to_pose',
        1.0,
        0.5,
        'reached',
    )
    assert second.log_ns == 6 * S and second.end_ns == int(9.1 * S)
    assert second.goal_id == '07' * 16 and math.isclose(second.stamp_s, 6.02)


def test_rejections_carry_the_planners_reason():
    log = GoalLog()
    log.add('/goal_pose', 1 * S, pose(5.0, 5.0))
    text = 'goal rejected: goal (5.000, 5.000) m is outside the arena'
    log.add('/glory/planner/status', int(1.1 * S), status(6, math.nan, math.nan, 0.0, text))
    a = '/follow_path/_action/status'
    log.add(a, 3 * S, action_status(2, 3.0, GoalStatus.STATUS_ABORTED))
    text2 = 'goal rejected: path: 2 poses closer than 1 mm'
    log.add('/glory/planner/status', int(3.05 * S), status(6, math.nan, math.nan, 0.0, text2))
    topic, action = log.goals()
    assert (topic.verdict, topic.reason, topic.outcome) == ('rejected', text, '')
    assert (action.source, action.verdict, action.reason) == ('follow_path', 'rejected', text2)
    assert not action.has_position


def test_follow_waypoints_gives_one_goal_per_waypoint():
    log = GoalLog()
    a = '/follow_waypoints/_action/status'
    log.add(a, 1 * S, action_status(3, 1.0, GoalStatus.STATUS_EXECUTING))
    fbt = '/follow_waypoints/_action/feedback'
    for t, wp in ((1.1, 0), (2.0, 0), (3.0, 1), (4.0, 2), (5.0, 2)):
        log.add('/glory/planner/status', int(t * S), status(2, 0.5, 1.5, 1.0))
        log.add(fbt, int(t * S), feedback(FollowWaypoints, 3, current_waypoint=wp))
    log.add('/glory/planner/status', 6 * S, status(4, 0.5, 1.5, 1.0))
    log.add(a, int(6.1 * S), action_status(3, 1.0, GoalStatus.STATUS_SUCCEEDED))
    goals = log.goals()
    assert [g.label for g in goals] == [
        'follow_waypoints waypoint 1/3',
        'follow_waypoints waypoint 2/3',
        'follow_waypoints waypoint 3/3',
    ]
    assert [g.outcome for g in goals] == ['passed', 'passed', 'reached']
    assert [g.end_ns for g in goals] == [3 * S, 4 * S, int(6.1 * S)]
    assert not goals[0].has_position and (goals[2].x, goals[2].y) == (0.5, 1.5)


def test_follow_path_reports_the_planners_cross_track_and_a_preemption():
    log = GoalLog()
    a = '/follow_path/_action/status'
    log.add(a, 1 * S, action_status(4, 1.0, GoalStatus.STATUS_EXECUTING))
    for t, ct in ((1.5, 0.004), (2.0, -0.013), (3.0, 0.007)):
        log.add('/glory/planner/status', int(t * S), status(2, 1.6, 0.8, 1.0, ct=ct))
        log.add(
            '/follow_path/_action/feedback', int(t * S), feedback(FollowPath, 4, cross_track=ct)
        )
    log.add('/goal_pose', int(3.4 * S), pose(0.2, 0.2))  # a topic goal pre-empts the path
    log.add('/glory/planner/status', int(3.5 * S), status(1, 0.2, 0.2, 3.45))
    log.add(a, int(3.5 * S), action_status(4, 1.0, GoalStatus.STATUS_ABORTED))
    path, topic = log.goals()
    assert path.source == 'follow_path' and path.outcome == 'preempted'
    assert math.isclose(path.route_cross_track_m, 0.013)
    assert (topic.source, topic.outcome) == ('topic /goal_pose', 'not reached')


def test_a_moving_goal_is_one_goal_and_a_repeated_position_two():
    log = GoalLog()
    for k in range(5):  # a moving goal: 0.1 s apart, the planner keeps its first stamp
        x = 0.5 + 0.01 * k
        log.add('/goal_pose', int((1 + 0.1 * k) * S), pose(x, 0.0))
        log.add('/glory/planner/status', int((1.05 + 0.1 * k) * S), status(2, x, 0.0, 1.0))
    log.add('/glory/planner/status', 3 * S, status(4, 0.54, 0.0, 1.0))
    log.add('/goal_pose', 5 * S, pose(0.54, 0.0))  # the same place again: a new goal
    log.add('/glory/planner/status', int(5.1 * S), status(1, 0.54, 0.0, 5.0))
    first, second = log.goals()
    assert (first.x, first.outcome, first.log_ns) == (0.54, 'reached', 1 * S)
    assert (second.source, second.log_ns, second.outcome) == (
        'topic /goal_pose',
        5 * S,
        'not reached',
    )


def test_without_planner_statuses_the_verdict_is_unknown():
    log = GoalLog()
    log.add('/robot1/goal_pose', 1 * S, pose(1.0, 1.0, 0.5))
    (g,) = log.goals()
    assert (g.verdict, g.sent_stamp_s, g.x) == ('unknown', 0.5, 1.0)
    assert GoalLog.wanted('/robot1/navigate_to_pose/_action/feedback')
    assert not GoalLog.wanted('/glory/pose')


def test_the_published_route_gives_each_waypoint_its_position():
    """Canceled while going to waypoint 2 of 4: four goals at the route's points (not three
    from the feedback's count), the first passed, the rest not reached, the last canceled."""
    wps = [(0.75, 0.25), (0.8, 0.45), (0.65, 0.6), (0.4, 0.7)]
    log = GoalLog()
    log.add('/glory/planner/route', int(0.5 * S), route([(0.3, 0.3)], 0.4))  # an older goal's
    a = '/follow_waypoints/_action/status'
    log.add(a, 1 * S, action_status(3, 1.0, GoalStatus.STATUS_EXECUTING))
    log.add('/glory/planner/route', int(1.01 * S), route(wps, 1.002))
    fbt = '/follow_waypoints/_action/feedback'
    for t, wp in ((1.1, 0), (2.0, 0), (3.0, 1), (3.5, 1)):
        log.add('/glory/planner/status', int(t * S), status(2, 0.4, 0.7, 1.002))
        log.add(fbt, int(t * S), feedback(FollowWaypoints, 3, current_waypoint=wp))
    # the cancel brakes: the status' goal becomes the brake point
    log.add('/glory/planner/status', int(3.6 * S), status(5, 0.79, 0.4, 1.002))
    log.add(a, 4 * S, action_status(3, 1.0, GoalStatus.STATUS_CANCELED))
    goals = log.goals()
    assert [g.label for g in goals] == [f'follow_waypoints waypoint {k}/4' for k in (1, 2, 3, 4)]
    assert [(g.x, g.y) for g in goals] == wps
    assert [g.outcome for g in goals] == ['passed', 'not reached', 'not reached', 'canceled']
    assert goals[0].end_ns == 3 * S and goals[1].end_ns is None
    assert all(g.route == tuple(wps) and g.has_position for g in goals)
    assert [g.intermediate for g in goals] == [True, True, True, False]
    assert all(math.isclose(g.stamp_s, 1.002) for g in goals)


def test_a_path_goal_ends_at_its_published_route_and_a_topic_goal_has_its_one_point():
    pts = [(0.65 - 0.03 * k, 0.6 + 0.004 * k) for k in range(11)]
    log = GoalLog()
    log.add('/goal_pose', 1 * S, pose(0.6, -0.4, 1.0))
    log.add('/glory/planner/status', int(1.1 * S), status(2, 0.6, -0.4, 1.05))
    log.add('/glory/planner/route', int(1.1 * S), route([(0.6, -0.4)], 1.05))
    a = '/follow_path/_action/status'
    log.add(a, 3 * S, action_status(5, 3.0, GoalStatus.STATUS_EXECUTING))
    log.add('/glory/planner/route', int(3.01 * S), route(pts, 3.003))
    log.add('/glory/planner/status', int(3.1 * S), status(2, 0.35, 0.64, 3.003))
    log.add('/glory/planner/status', int(4.0 * S), status(5, 0.5, 0.62, 3.003))  # stopped
    log.add(a, 5 * S, action_status(5, 3.0, GoalStatus.STATUS_ABORTED))
    topic, path = log.goals()
    assert topic.route == ((0.6, -0.4),) and (topic.x, topic.y) == (0.6, -0.4)
    assert topic.outcome == 'preempted' and not topic.intermediate
    assert path.source == 'follow_path' and path.route == tuple(pts)
    assert (path.x, path.y) == pts[-1] and path.outcome == 'aborted'  # not the brake point
    assert GoalLog.wanted('/robot1/glory/planner/route')
