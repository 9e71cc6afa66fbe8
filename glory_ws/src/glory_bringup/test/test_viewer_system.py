"""System test: a Foxglove protocol client drives the simulated graph through the viewer.

The sim-lockstep graph (simulator with the rendered 800x600 camera, tracker, planner) runs as
real processes with the viewer; a client written against the Foxglove WebSocket protocol
(glory_testing.foxglove_client, ``websockets``) connects, reads the advertisements, subscribes and
checks a JPEG of the camera's size, the ball's SceneUpdate entity and the map -> base_link
FrameTransform against the ground truth (/glory/sim/odom), and a ros2msg PlannerStatus decoded
with the schema it was advertised with (rosbags); every topic of the shipped Foxglove layout
is advertised. Then it publishes a goal as the 3D panel's
"Publish pose" tool does, and the ball reaches it (ground truth). A second client that
subscribes to the camera and never reads stays connected all along: the mission completes
regardless.
"""

from __future__ import annotations

import json
from pathlib import Path
import re
import socket

import cv2
from glory_bringup.view.layout import layout_topics
from glory_testing import script_path, wait_for
from glory_testing.foxglove_client import FoxgloveClient, protobuf_class  # noqa: E402
from glory_vision.camera import load_camera
from nav_msgs.msg import Odometry
import numpy as np
import pytest

GOAL = (1.6, 2.4)
VIEWER = Path(__file__).parents[1] / 'scripts' / 'viewer_node.py'
SIM_PARAMS = {
    'lockstep': True,
    'expect_tracker': True,
    'expect_planner': True,
    'image_reliability': 'reliable',
    'consumer_timeout': 5.0,
}
SIM_TIME = {'use_sim_time': True}


def _latest(client, sid, decode):
    msgs = client.messages(sid)
    return decode(msgs[-1][1]) if msgs else None


def _ros2msg_decoder(channel: dict):
    """Decode CDR with the ros2msg schema text the server advertised (rosbags typestore)."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    assert channel['encoding'] == 'cdr' and channel['schemaEncoding'] == 'ros2msg'
    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_msg(channel['schema'], channel['schemaName']))
    return lambda payload: store.deserialize_cdr(payload, channel['schemaName'])


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_foxglove_client_sees_the_graph_and_drives_the_ball_to_a_goal(start_node, ros_node):
    odom = ros_node.collect(Odometry, '/glory/sim/odom', 100)
    nodes = [
        start_node(script_path('glory_sim', 'sim_node.py'), params=SIM_PARAMS),
        start_node(
            script_path('glory_vision', 'tracker_node.py'),
            params={**SIM_TIME, 'image_reliability': 'reliable'},
        ),
        start_node(script_path('glory_planner', 'planner_node.py'), params=SIM_TIME),
    ]
    viewer = start_node(VIEWER, params={**SIM_TIME, 'port': 0, 'overlay': True})
    nodes.append(viewer)
    viewer.wait_log('viewer ready', 60)
    url = re.search(r'viewer ready: (ws://[0-9.]+:\d+)', viewer.log()).group(1)

    # A slow consumer: subscribes to the camera and never reads, for the whole mission.
    sock = socket.socket()
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    sock.connect(('127.0.0.1', int(url.rsplit(':', 1)[1])))
    slow = FoxgloveClient(url, read=False, sock=sock, ping_interval=None, max_size=None)
    c = FoxgloveClient(url)
    topics = ['/camera/image_jpeg', '/scene', '/tf', '/glory/planner/status']
    wait_for(lambda: all(c.channel(t) for t in topics), 60)
    # every topic the shipped layout's panels read is a channel of the live graph
    shipped = json.loads(
        (Path(__file__).parents[1] / 'config' / 'foxglove_layout.json').read_text()
    )
    read = layout_topics(shipped) - {'/goal_pose'}  # the 3D panel publishes that one
    wait_for(lambda: all(c.channel(t) for t in read), 60)
    ch_img = c.channel('/camera/image_jpeg')
    slow_sub = {'op': 'subscribe', 'subscriptions': [{'id': 1, 'channelId': ch_img['id']}]}
    slow.ws.send(json.dumps(slow_sub))
    subs = {t: c.subscribe(t) for t in topics}
    image_cls = protobuf_class(ch_img)
    scene_cls = protobuf_class(c.channel('/scene'))
    tf_cls = protobuf_class(c.channel('/tf'))
    status = _ros2msg_decoder(c.channel('/glory/planner/status'))

    # The camera, as a JPEG of the calibrated size.
    cam = load_camera()
    img = wait_for(lambda: _latest(c, subs['/camera/image_jpeg'], image_cls.FromString), 180)
    assert img.format == 'jpeg'
    frame = cv2.imdecode(np.frombuffer(img.data, np.uint8), cv2.IMREAD_COLOR)
    assert frame.shape == (cam.height, cam.width, 3)

    # The ball at rest before the goal: its scene entity and map -> base_link vs ground truth.
    def ball_entity():
        for _ts, payload, _w in reversed(c.messages(subs['/scene'])):
            for e in scene_cls.FromString(payload).entities:
                if e.id == 'ball' and e.spheres:
                    return e
        return None

    ball = wait_for(ball_entity, 120)
    assert ball.frame_id == 'map'
    truth = odom.messages[-1].pose.pose.position
    p = ball.spheres[0].pose.position
    err = np.hypot(p.x - truth.x, p.y - truth.y)
    assert err < 0.01, f'scene ball ({p.x:.4f}, {p.y:.4f}) vs truth ({truth.x:.4f}, {truth.y:.4f})'
    assert abs(ball.spheres[0].size.x - 0.58) < 1e-9

    def base_link():
        for _ts, payload, _w in reversed(c.messages(subs['/tf'])):
            for tf in tf_cls.FromString(payload).transforms:
                if (tf.parent_frame_id, tf.child_frame_id) == ('map', 'base_link'):
                    return tf
        return None

    tf = wait_for(base_link, 60)
    truth = odom.messages[-1].pose.pose.position
    assert np.hypot(tf.translation.x - truth.x, tf.translation.y - truth.y) < 0.01
    assert abs(tf.translation.z - truth.z) < 0.01

    # A ros2msg PlannerStatus that decodes with its advertised schema.
    st = wait_for(lambda: _latest(c, subs['/glory/planner/status'], status), 60)
    assert st.phase in (0, 5) and st.strategy

    # Click-to-goal: the 3D panel's "Publish pose" sends geometry_msgs/msg/PoseStamped json.
    c.advertise(1, '/goal_pose', 'json', 'geometry_msgs/msg/PoseStamped')
    viewer.wait_log('may publish goals on /goal_pose', 20)
    goal = {
        'header': {'stamp': {'sec': 0, 'nanosec': 0}, 'frame_id': 'map'},
        'pose': {
            'position': {'x': GOAL[0], 'y': GOAL[1], 'z': 0.0},
            'orientation': {'x': 0.0, 'y': 0.0, 'z': 0.0, 'w': 1.0},
        },
    }
    c.publish(1, json.dumps(goal).encode())

    def dist() -> float:
        q = odom.messages[-1].pose.pose.position
        return float(np.hypot(q.x - GOAL[0], q.y - GOAL[1]))

    wait_for(lambda: dist() <= 0.02, 600, 0.2)
    phases = {status(pl).phase for _t, pl, _w in c.messages(subs['/glory/planner/status'])}
    assert phases & {1, 2, 3}, f'the planner never moved: phases {phases}'
    for n in nodes:
        assert n.alive(), f'{n.name} died:\n{n.log()[-3000:]}'
    assert not slow.ws.protocol.close_rcvd, 'the slow client was disconnected'
    # The planner's stop, called through the viewer as the layout's Stop button does.
    c.call_service('/glory_planner/stop', b'{}', call_id=3)
    wait_for(lambda: c.service_responses or c.service_failures, 30)
    assert c.service_responses, c.service_failures
    assert json.loads(c.service_responses[-1][1])['success'] is True
    c.close()
    sock.close()
