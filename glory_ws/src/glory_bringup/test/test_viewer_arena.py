"""The viewer of an arena as a process (issue 26 phase B), against a real protocol client.

The viewer runs with ``arena_robots:=[robot1,robot2]``; the test publishes both robots' poses
on ``/robotK/glory/pose`` and subscribes ``/robot2/goal_pose`` and ``/robot7/goal_pose``. The
client (glory_testing.foxglove_client, over a real WebSocket) sees both robots' scene
entities in their stripe colours and their frames on /tf; its goal on /robot2/goal_pose
arrives there, one on /robot7/goal_pose is refused with a line naming the robots.
"""

from __future__ import annotations

import json
from pathlib import Path
import re
import threading

from geometry_msgs.msg import PoseStamped
from glory_bringup.view.arena_scene import bgr_rgba
from glory_bringup.view.layout import layout_json, layout_topics
from glory_msgs.msg import PlannerStatus
from glory_testing import wait_for
from glory_testing.foxglove_client import FoxgloveClient, protobuf_class
from glory_vision.arena_balls import load_arena_balls
import pytest
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message

NODE = Path(__file__).parents[1] / 'scripts' / 'viewer_node.py'
CONFIG = Path(__file__).parents[1] / 'config' / 'viewer.yaml'
STARTS = {'robot1': (0.6, 0.6), 'robot2': (1.8, 0.6)}


class ArenaPoses:
    """Publishes each robot's pose on /robotK/glory/pose and robot2's planner status at 20 Hz
    until stopped."""

    def __init__(self, node) -> None:
        self.node = node
        self.pubs = {r: node.create_publisher(PoseStamped, f'/{r}/glory/pose', 10) for r in STARTS}
        self.status = node.create_publisher(PlannerStatus, '/robot2/glory/planner/status', 10)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.wait(0.05):
            for robot, (x, y) in STARTS.items():
                p = PoseStamped()
                p.header.stamp, p.header.frame_id = self.node.get_clock().now().to_msg(), 'map'
                p.pose.position.x, p.pose.position.y, p.pose.position.z = x, y, 0.29
                p.pose.orientation.w = 1.0
                self.pubs[robot].publish(p)
            self.status.publish(PlannerStatus(speed=0.125))

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(2.0)


def _goal_json(x: float, y: float) -> bytes:
    return json.dumps({'header': {'frame_id': 'map'}, 'pose': {'position': {'x': x, 'y': y}}})


@pytest.mark.slow
@pytest.mark.timeout(240)
def test_arena_view_shows_every_robot_and_takes_a_goal_per_robot(start_node, ros_node):
    goals2 = ros_node.collect(PoseStamped, '/robot2/goal_pose', QoSProfile(depth=10))
    goals7 = ros_node.collect(PoseStamped, '/robot7/goal_pose', QoSProfile(depth=10))
    proc = start_node(
        NODE,
        ros_args=['--params-file', str(CONFIG)],
        params={'port': 0, 'arena_robots': ['robot1', 'robot2']},
    )
    proc.wait_log('viewer ready', 60)
    url = re.search(r'viewer ready: (ws://[0-9.]+:\d+)', proc.log()).group(1)
    poses = ArenaPoses(ros_node.node)
    c = FoxgloveClient(url)
    try:
        wait_for(lambda: c.channel('/scene') and c.channel('/tf'), 30)
        # each robot's passed-through topics, in its namespace; no one-robot ones
        for robot in STARTS:
            wait_for(lambda r=robot: c.channel(f'/{r}/glory/planner/status'), 10)
        assert c.channel('/glory/planner/status') is None
        # what robot2's shipped layout reads is served (its 3D panel publishes the goal)
        read = layout_topics(json.loads(layout_json('robot2'))) - {'/robot2/goal_pose'}
        wait_for(lambda: all(c.channel(t) for t in read), 10)
        # a robot's passed-through topic is that robot's (subscribed while a client listens)
        status_sid = c.subscribe('/robot2/glory/planner/status')
        raw = wait_for(lambda: c.messages(status_sid), 20)[-1][1]
        status = deserialize_message(raw, PlannerStatus)
        assert status.speed == 0.125
        wait_for(lambda: '/robot2/glory_planner/stop' in c.services, 10)
        assert '/glory_planner/stop' not in c.services
        scene_cls, tf_cls = protobuf_class(c.channel('/scene')), protobuf_class(c.channel('/tf'))
        sid, tid = c.subscribe('/scene'), c.subscribe('/tf')

        def entities():
            found = {}
            for _ts, payload, _w in c.messages(sid):
                for e in scene_cls.FromString(payload).entities:
                    found[e.id] = e
            return found if {'robot1/ball', 'robot2/ball'} <= set(found) else None

        found = wait_for(entities, 60)
        balls = load_arena_balls()
        for robot, (x, y) in STARTS.items():
            ball = found[f'{robot}/ball'].spheres[0].pose.position
            assert (ball.x, ball.y) == pytest.approx((x, y), abs=1e-9), robot
            want = bgr_rgba(balls.appearance(robot).stripe_bgr)
            stripes = found[f'{robot}/stripes'].lines
            assert len(stripes) == 2
            for line in stripes:
                got = (line.color.r, line.color.g, line.color.b, line.color.a)
                assert got == pytest.approx((want.r, want.g, want.b, want.a), abs=1e-6), robot
        assert 'ball' not in found and 'stripes' not in found  # no unnamed robot

        def frames():
            seen = set()
            for _ts, payload, _w in c.messages(tid):
                seen |= {t.child_frame_id for t in tf_cls.FromString(payload).transforms}
            return seen if {'robot1/base_link', 'robot2/base_link'} <= seen else None

        assert 'base_link' not in wait_for(frames, 30)

        # a goal for robot2: checked, then on /robot2/goal_pose
        c.advertise(1, '/robot2/goal_pose', 'json', 'geometry_msgs/msg/PoseStamped')
        proc.wait_log('may publish goals on /robot2/goal_pose', 10)
        wait_for(lambda: goals2.subscription.get_publisher_count() > 0, 10)
        c.publish(1, _goal_json(1.25, 2.5).encode())
        wait_for(lambda: goals2.messages, 15)
        g = goals2.messages[-1]
        assert (g.pose.position.x, g.pose.position.y, g.header.frame_id) == (1.25, 2.5, 'map')
        # robot7 is no robot of the arena: refused in one line naming the robots, never sent
        c.advertise(2, '/robot7/goal_pose', 'json', 'geometry_msgs/msg/PoseStamped')
        c.publish(2, _goal_json(1.0, 1.0).encode())
        wait_for(lambda: any('/robot7/goal_pose' in s['message'] for s in c.status), 15)
        (text,) = [s['message'] for s in c.status if '/robot7/goal_pose' in s['message']]
        assert text.startswith('refused') and 'robot1, robot2' in text, text
        wait_for(lambda: 'not an allowed goal channel' in proc.log(), 15)
        assert not goals7.messages and goals7.subscription.get_publisher_count() == 0
        assert len(goals2.messages) == 1 and proc.alive()
    finally:
        c.close()
        poses.stop()
