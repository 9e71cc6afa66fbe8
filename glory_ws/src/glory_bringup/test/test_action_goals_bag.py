"""Goals by action in a bag recorded with ``ros2 bag record -a`` (issue 27 section 1).

The simulated graph (simulator, tracker, planner, lockstep) and a real ``ros2 bag record -a``
process; goals by every interface: a topic goal (reached), a topic goal outside the arena
(rejected), the README's ``ros2 action send_goal /navigate_to_pose ...`` line, FollowWaypoints
(three waypoints) and FollowPath. Then: the bag holds the action topics with their types and
the graph's own type hashes, ``ros2 bag info`` lists them, ``ros2 bag play`` publishes them
with their types, ``mission.py report`` reports each goal with its source and verdict (the
action goal reached by ground truth, not judged against the earlier topic goal; every
FollowWaypoints waypoint at the position sent, from the route the planner published on
glory/planner/route; FollowPath judged against that route), and the fit's bag reader sees the
same goals.
"""

from __future__ import annotations

import math
from pathlib import Path
import re
import signal
import subprocess
import sys

from action_msgs.msg import GoalStatus
from geometry_msgs.msg import PoseStamped
from glory_bringup.command_lines import substitute
from glory_bringup.profiles import load_profiles
from glory_msgs.action import FollowPath, FollowWaypoints, NavigateToPose
from glory_msgs.msg import PlannerStatus
from glory_testing import script_path, wait_for
from nav_msgs.msg import Odometry
import pytest
from rclpy.action import ActionClient
from rclpy.qos import QoSProfile, ReliabilityPolicy
import yaml

PROFILE = load_profiles()['sim-lockstep']
GRAPH = [n for n in PROFILE.nodes if n.name in ('sim', 'tracker', 'planner')]
MISSION = Path(__file__).parents[1] / 'scripts' / 'mission.py'
ROS2 = [sys.executable, '-m', 'glory_cli']
ACTION_TOPICS = [
    f'/{a}/_action/{part}'
    for a in ('navigate_to_pose', 'follow_waypoints', 'follow_path')
    for part in ('feedback', 'status')
]
WAYPOINTS = [(0.75, 0.25), (0.8, 0.45), (0.65, 0.6)]
PATH = [(0.65 - 0.03 * k, 0.6 + 0.004 * k) for k in range(11)]
# the README's line, with a goal near the ball's start
SEND_GOAL = [
    'action',
    'send_goal',
    '/navigate_to_pose',
    'glory_msgs/action/NavigateToPose',
    '{pose: {header: {frame_id: map}, pose: {position: {x: 0.55, y: 0.25}}}}',
    '--feedback',
]


def _params(node) -> dict:
    return {
        k: substitute(v, PROFILE.variables, node.name) if isinstance(v, str) else v
        for k, v in node.params.items()
    }


def _pose(x: float, y: float) -> PoseStamped:
    p = PoseStamped()
    p.header.frame_id = 'map'
    p.pose.position.x, p.pose.position.y = float(x), float(y)
    p.pose.orientation.w = 1.0
    return p


def _reached(status, x: float, y: float) -> bool:
    return any(
        m.phase == PlannerStatus.REACHED and abs(m.goal.x - x) + abs(m.goal.y - y) < 1e-9
        for m in status.messages
    )


def _run_action(ros_node, client, goal, timeout: float = 300.0):
    fut = ros_node.call(lambda: client.send_goal_async(goal))
    wait_for(fut.done, 60)
    handle = fut.result()
    assert handle.accepted
    res = ros_node.call(handle.get_result_async)
    wait_for(res.done, timeout, 0.2)
    return res.result()


@pytest.fixture
def recorded(start_node, ros_node, ros_env, tmp_path):
    """The graph, a `ros2 bag record -a` process, the goals sent; returns the bag and the
    type hashes the graph reported for the action topics."""
    status = ros_node.collect(PlannerStatus, '/glory/planner/status', 50)
    odom = ros_node.collect(Odometry, '/glory/sim/odom', 10)
    procs = [start_node(script_path(n.package, n.script), params=_params(n)) for n in GRAPH]
    bag = tmp_path / 'actions'
    log = open(tmp_path / 'recorder.log', 'w')  # noqa: SIM115 - closed below
    rec = subprocess.Popen(
        [*ROS2, 'bag', 'record', '-o', str(bag), '-a'],
        env=ros_env,
        stdout=log,
        stderr=subprocess.STDOUT,
        stdin=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        node = ros_node.node
        clients = {
            FollowWaypoints: ActionClient(node, FollowWaypoints, '/follow_waypoints'),
            FollowPath: ActionClient(node, FollowPath, '/follow_path'),
        }
        for c in clients.values():
            assert c.wait_for_server(timeout_sec=90.0)
        recorder_log = (tmp_path / 'recorder.log').read_text
        for topic in ACTION_TOPICS + [
            '/glory/planner/status',
            '/glory/planner/route',
            '/goal_pose',
        ]:
            wait_for(lambda t=topic: f'subscribed to {t} ' in recorder_log(), 60)
        # the planner holds until the tracker feeds it: a second of simulated time first
        wait_for(lambda: odom.messages and odom.messages[-1].header.stamp.sec >= 1, 120)
        hashes = {
            t: str(node.get_publishers_info_by_topic(t)[0].topic_type_hash)
            for t in ('/navigate_to_pose/_action/feedback', '/follow_path/_action/status')
        }
        pub = node.create_publisher(
            PoseStamped, '/goal_pose', QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        )
        wait_for(lambda: pub.get_subscription_count() >= 2, 30)  # the planner, the recorder
        pub.publish(_pose(0.3, 0.0))
        wait_for(lambda: _reached(status, 0.3, 0.0), 300, 0.1)
        pub.publish(_pose(5.0, 5.0))  # outside the arena
        wait_for(lambda: any(m.text.startswith('goal rejected') for m in status.messages), 60)
        sent = subprocess.run(
            [*ROS2, *SEND_GOAL], env=ros_env, capture_output=True, text=True, timeout=300
        )
        assert sent.returncode == 0 and 'status: SUCCEEDED' in sent.stdout, sent.stdout
        wps = FollowWaypoints.Goal(poses=[_pose(*w) for w in WAYPOINTS], tolerance=0.02)
        res = _run_action(ros_node, clients[FollowWaypoints], wps)
        assert res.status == GoalStatus.STATUS_SUCCEEDED, res.result.error_msg
        path = FollowPath.Goal(max_speed=0.15)
        path.path.header.frame_id = 'map'
        path.path.poses = [_pose(*p) for p in PATH]
        res = _run_action(ros_node, clients[FollowPath], path)
        assert res.status == GoalStatus.STATUS_SUCCEEDED, res.result.error_msg
        for p in procs:
            assert p.alive(), p.log()[-3000:]
    finally:
        rec.send_signal(signal.SIGINT)
        code = rec.wait(60)
        log.close()
    assert code == 0, (tmp_path / 'recorder.log').read_text()[-3000:]
    return bag, hashes


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_a_bag_recorded_with_all_holds_and_reports_every_goal(
    recorded, ros_env, ros_node, tmp_path
):
    bag, hashes = recorded
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    topics = {t['topic_metadata']['name']: t for t in meta['topics_with_message_count']}
    for topic in ACTION_TOPICS:
        assert topics[topic]['message_count'] > 0, topic
    fb = topics['/navigate_to_pose/_action/feedback']['topic_metadata']
    assert fb['type'] == 'glory_msgs/action/NavigateToPose_FeedbackMessage'
    assert fb['type_description_hash'] == hashes['/navigate_to_pose/_action/feedback']
    st = topics['/follow_path/_action/status']['topic_metadata']
    assert st['type_description_hash'] == hashes['/follow_path/_action/status']

    info = subprocess.run(
        [*ROS2, 'bag', 'info', str(bag)], env=ros_env, capture_output=True, text=True, timeout=300
    )
    assert info.returncode == 0, info.stderr
    assert 'ROS Distro:        jazzy' in info.stdout
    assert re.search(
        r'Topic: /follow_waypoints/_action/feedback \| '
        r'Type: glory_msgs/action/FollowWaypoints_FeedbackMessage \| Count: [1-9]',
        info.stdout,
    )

    report = subprocess.run(
        [sys.executable, str(MISSION), 'report', str(bag), '--out', str(tmp_path / 'r.png')],
        env=ros_env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert report.returncode == 0, report.stderr
    lines = [ln.strip() for ln in report.stdout.splitlines() if ln.strip().startswith('goal ')]
    print('\n'.join(lines))
    sources = [re.search(r'source ([^,]+),', ln).group(1) for ln in lines]
    assert sources == [
        'topic /goal_pose',
        'topic /goal_pose',
        'navigate_to_pose',
        'follow_waypoints waypoint 1/3',
        'follow_waypoints waypoint 2/3',
        'follow_waypoints waypoint 3/3',
        'follow_path',
    ]
    assert 'verdict rejected' in lines[1] and 'outside the arena' in lines[1]
    for k in (0, 2, 5, 6):
        assert 'verdict accepted' in lines[k] and 'reached True' in lines[k], lines[k]
        err = float(re.search(r'final_error_m ([0-9.e-]+)', lines[k]).group(1))
        assert err < 0.02, lines[k]
    assert 'goal_m [0.55, 0.25]' in lines[2] and 'outcome reached' in lines[2]
    assert 'outcome passed' in lines[3] and 'outcome passed' in lines[4]
    # every waypoint at the position sent (the planner's published route), the path's end too
    for k, (x, y) in zip((3, 4, 5, 6), WAYPOINTS + [PATH[-1]], strict=True):
        want = [round(x, 4), round(y, 4)]
        assert f'goal_m {want}' in lines[k], lines[k]
    for k in (3, 4):  # passed on the way: the closest approach, where the ball was then
        closest = float(re.search(r'final_error_m ([0-9.e-]+)', lines[k]).group(1))
        passed = float(re.search(r'passed_error_m ([0-9.e-]+)', lines[k]).group(1))
        assert closest < 0.03 and passed < 0.1, lines[k]
    for k in (5, 6):  # the track's cross-track to the published route, not a straight line
        cross = float(re.search(r'max_cross_track_m ([0-9.e-]+)', lines[k]).group(1))
        assert 0.0 < cross < 0.05, lines[k]
        assert re.search(r'planner_cross_track_m 0\.0[0-4]', lines[k]), lines[k]

    # the player publishes the action topics with their types (the planner is idle now): in a
    # loop until every recorded message has arrived (one a subscriber missed while the
    # player's publisher was still being discovered comes again on the next loop)
    from glory_bag import BagReader
    from rclpy.serialization import deserialize_message

    topic = '/navigate_to_pose/_action/feedback'
    feedback = NavigateToPose.Impl.FeedbackMessage
    with BagReader(bag) as reader:
        recorded = {
            str(deserialize_message(raw, feedback)) for _c, _t, raw in reader.messages([topic])
        }
    assert len(recorded) > 1
    played = ros_node.collect(
        feedback, topic, QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    )
    play = subprocess.Popen(
        [*ROS2, 'bag', 'play', str(bag), '--topics', topic, '-r', '8', '-l', '-d', '0.5'],
        env=ros_env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        wait_for(lambda: recorded <= {str(m) for m in played.messages}, 120)
    finally:
        play.send_signal(signal.SIGINT)
        _out, err = play.communicate(timeout=60)
    assert play.returncode == 0 and 'skipped' not in err, err
    assert {str(m) for m in played.messages} <= recorded  # nothing but what was recorded
    assert all(len(m.goal_id.uuid) == 16 for m in played.messages)

    from glory_bringup.report import load_mission
    from glory_sim.fit.bagio import read_mission

    goals = load_mission(bag).goals
    routes = [g.route for g in goals if g.verdict == 'accepted']  # as the planner published
    assert routes == [((0.3, 0.0),), ((0.55, 0.25),)] + [tuple(WAYPOINTS)] * 3 + [tuple(PATH)]
    # the fit: one goal per planner goal (the waypoints passed on the way are not goal changes)
    goals = [g for g in goals if g.verdict == 'accepted' and not g.intermediate]
    fit_goals = read_mission(bag).goals
    assert [(round(x, 6), round(y, 6)) for _t, x, y in fit_goals] == [
        (round(g.x, 6), round(g.y, 6)) for g in goals
    ]
    assert all(math.isfinite(t) for t, _x, _y in fit_goals)


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_all_records_a_services_events_where_a_server_publishes_them(ros_node, ros_env, tmp_path):
    """A service with introspection on: `-a` records its `_service_event` topic as
    std_srvs/srv/Trigger_Event, the request and the response decodable (rosbags' AnyReader
    cannot read such a bag at all), and the fit's reader reads past it."""
    from glory_bag import BagReader
    from rclpy.qos import qos_profile_services_default
    from rclpy.service_introspection import ServiceIntrospectionState
    from std_srvs.srv import Trigger

    node = ros_node.node

    def answer(_req, res):
        res.success, res.message = True, 'probed'
        return res

    srv = ros_node.call(lambda: node.create_service(Trigger, '/probe', answer))
    srv.configure_introspection(
        node.get_clock(), qos_profile_services_default, ServiceIntrospectionState.CONTENTS
    )
    bag = tmp_path / 'events'
    log = open(tmp_path / 'recorder.log', 'w')  # noqa: SIM115 - closed below
    rec = subprocess.Popen(
        [*ROS2, 'bag', 'record', '-o', str(bag), '-a'],
        env=ros_env,
        stdout=log,
        stderr=subprocess.STDOUT,
        stdin=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        text = (tmp_path / 'recorder.log').read_text
        wait_for(lambda: 'subscribed to /probe/_service_event ' in text(), 60)
        called = subprocess.run(
            [*ROS2, 'service', 'call', '/probe', 'std_srvs/srv/Trigger'],
            env=ros_env,
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert called.returncode == 0 and 'probed' in called.stdout, called.stderr
        wait_for(lambda: 'first message on /probe/_service_event' in text(), 30)
    finally:
        rec.send_signal(signal.SIGINT)
        code = rec.wait(60)
        log.close()
    assert code == 0, (tmp_path / 'recorder.log').read_text()[-2000:]
    with BagReader(bag) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        events = [m for _t, _s, m in reader.decoded(['/probe/_service_event'])]
    assert types['/probe/_service_event'] == 'std_srvs/srv/Trigger_Event'
    kinds = {e.info.event_type for e in events}
    assert {1, 2} <= kinds  # REQUEST_RECEIVED, RESPONSE_SENT
    sent = [e for e in events if e.info.event_type == 2]
    assert sent[0].response[0].message == 'probed' and sent[0].response[0].success
    # the fit's reader is not thrown by the service event topic: it says what it lacks
    from glory_sim.fit.bagio import FitInputError, read_mission

    with pytest.raises(FitInputError, match='no /glory/pose messages'):
        read_mission(bag)
