"""The Foxglove viewer as a process, against a protocol client: bad clients and bad input.

The viewer runs alone with a test publisher of real-size camera frames (800x600 bgr8 at about
30 Hz) and pose; clients are written against the Foxglove WebSocket protocol with the
``websockets`` package (glory_testing.foxglove_client). The closed-loop proof with the whole
simulated graph is test_viewer_system.py.
"""

from __future__ import annotations

import json
from pathlib import Path
import re
import socket
import struct
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from glory_msgs.msg import MotorCommand
from glory_testing import wait_for
from glory_testing.foxglove_client import FoxgloveClient, protobuf_class  # noqa: E402
import numpy as np
import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from sensor_msgs.msg import Image

NODE = Path(__file__).parents[1] / 'scripts' / 'viewer_node.py'
CONFIG = Path(__file__).parents[1] / 'config' / 'viewer.yaml'


def _start_viewer(start_node, **params):
    proc = start_node(NODE, ros_args=['--params-file', str(CONFIG)], params={'port': 0, **params})
    proc.wait_log('viewer ready', 30)
    url = re.search(r'viewer ready: (ws://[0-9.]+:\d+)', proc.log()).group(1)
    return proc, url


class FramePublisher:
    """Publishes 800x600 bgr8 frames and a pose from the test's node until stopped."""

    def __init__(self, node, rate_hz: float = 30.0) -> None:
        self.pub = node.create_publisher(Image, '/camera/image_raw', 5)
        self.pose = node.create_publisher(PoseStamped, '/glory/pose', 10)
        self.node = node
        self.period = 1.0 / rate_hz
        self.sent = 0
        self._stop = threading.Event()
        # Noise: a JPEG of some 0.5 MB, so that a client that does not read fills its socket
        # and the server's per-client backlog within a few frames.
        img = np.random.default_rng(0).integers(0, 256, (600, 800, 3), dtype=np.uint8)
        self.msg = Image(height=600, width=800, encoding='bgr8', step=2400, data=img.tobytes())
        self.msg.header.frame_id = 'camera_optical_frame'
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            now = self.node.get_clock().now().to_msg()
            self.msg.header.stamp = now
            self.pub.publish(self.msg)
            p = PoseStamped()
            p.header.stamp, p.header.frame_id = now, 'map'
            p.pose.position.x, p.pose.position.y, p.pose.position.z = 1.0, 2.0, 0.29
            p.pose.orientation.w = 1.0
            self.pose.publish(p)
            self.sent += 1
            time.sleep(self.period)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(2.0)


def _viewer_diag(diags) -> dict[str, str]:
    for arr in reversed(diags.messages):
        for st in arr.status:
            if st.name == 'glory_viewer':
                return {kv.key: kv.value for kv in st.values}
    return {}


def _goal_json(x, y) -> bytes:
    header = {'stamp': {'sec': 0, 'nanosec': 0}, 'frame_id': 'map'}
    pose = {
        'position': {'x': x, 'y': y, 'z': 0.0},
        'orientation': {'x': 0, 'y': 0, 'z': 0, 'w': 1},
    }
    return json.dumps({'header': header, 'pose': pose}).encode()


@pytest.mark.slow
@pytest.mark.timeout(240)
def test_client_publish_goal_only_and_bad_input_refused(start_node, ros_node):
    proc, url = _start_viewer(start_node)
    goals = ros_node.collect(PoseStamped, '/goal_pose', QoSProfile(depth=10))
    motor = ros_node.collect(MotorCommand, '/glory/motor_cmd', 100)
    c = FoxgloveClient(url)
    wait_for(lambda: c.server_info is not None, 10)
    info = c.server_info
    assert 'clientPublish' in info['capabilities'] and 'services' in info['capabilities']
    assert 'json' in info['supportedEncodings']
    wait_for(lambda: '/glory_planner/stop' in c.services, 10)
    # Refused: a client channel on /glory/motor_cmd, and anything sent on it.
    c.advertise(5, '/glory/motor_cmd', 'json', 'glory_msgs/msg/MotorCommand')
    wait_for(
        lambda: any(
            'refused' in s['message'] and '/glory/motor_cmd' in s['message'] for s in c.status
        ),
        10,
    )
    c.publish(5, json.dumps({'seq': 1, 'direction': [1, 1, 1, 1]}).encode())
    # Allowed: /goal_pose as json ...
    c.advertise(1, '/goal_pose', 'json', 'geometry_msgs/msg/PoseStamped')
    proc.wait_log('may publish goals on /goal_pose', 10)
    wait_for(lambda: goals.subscription.get_publisher_count() > 0, 10)
    c.publish(1, _goal_json(1.25, 2.5))
    wait_for(lambda: goals.messages, 10)
    g = goals.messages[-1]
    assert (g.pose.position.x, g.pose.position.y, g.header.frame_id) == (1.25, 2.5, 'map')
    # ... with ros2 topic pub's QoS (RELIABLE, VOLATILE)
    (pub_info,) = ros_node.node.get_publishers_info_by_topic('/goal_pose')
    assert pub_info.qos_profile.reliability == ReliabilityPolicy.RELIABLE
    assert pub_info.qos_profile.durability.name == 'VOLATILE'
    # ... and cdr.
    c.advertise(2, '/goal_pose', 'cdr', 'geometry_msgs/msg/PoseStamped')
    cdr = PoseStamped()
    cdr.header.frame_id = 'map'
    cdr.pose.position.x, cdr.pose.position.y = 0.5, 0.75
    c.publish(2, serialize_message(cdr))
    wait_for(lambda: len(goals.messages) >= 2, 10)
    assert goals.messages[-1].pose.position.x == 0.5
    # Bad goals: NaN (as Python's json writes it, and JSON null), malformed JSON, no pose.
    for payload in (
        _goal_json(float('nan'), 1.0),
        _goal_json(None, 1.0),
        b'{"pose": ',
        b'[1, 2]',
        b'\xff\xfe',
        _goal_json(float('inf'), 0.0),
    ):
        c.publish(1, payload)
    c.publish(2, b'\x00\x01\x00\x00garbage')
    # the 7 bad goals and the forbidden channel, each refused in its line ('goal from client 1
    # refused: ...' counts once, not also as a goal)
    wait_for(lambda: proc.log().count('refused: ') >= 8, 15)
    # A malformed protocol message: the server says so and carries on.
    c.ws.send('this is not json')
    c.ws.send('{"op": "subscribe", "subscriptions": [{"id": "x"}]}')
    wait_for(
        lambda: any('Invalid' in s['message'] or 'invalid' in s['message'] for s in c.status), 10
    )
    c.publish(1, _goal_json(2.0, 2.0))
    wait_for(lambda: any(m.pose.position.x == 2.0 for m in goals.messages), 10)
    assert len(goals.messages) == 3, [m.pose.position for m in goals.messages]
    assert not motor.messages, 'nothing may reach /glory/motor_cmd from a client'
    # The stop service without a planner: a failure the client is told about, not a hang.
    c.call_service('/glory_planner/stop', b'{}', call_id=7)
    wait_for(lambda: c.service_failures, 20)
    assert c.service_failures[-1]['callId'] == 7
    assert 'not available' in c.service_failures[-1]['message']
    assert proc.alive()
    c.close()


@pytest.mark.slow
@pytest.mark.timeout(480)
def test_slow_consumer_is_dropped_and_counted_never_stalling(start_node, ros_node):
    proc, url = _start_viewer(start_node, message_backlog=8)
    diags = ros_node.collect(DiagnosticArray, '/diagnostics', 50)
    feed = FramePublisher(ros_node.node)
    try:
        # A client that subscribes to the camera and never reads, with a tiny socket buffer.
        sock = socket.socket()
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)  # before connect: small window
        sock.connect(('127.0.0.1', int(url.rsplit(':', 1)[1])))
        slow = FoxgloveClient(url, read=False, sock=sock, max_size=None, ping_interval=None)
        ch = None
        while ch is None:  # read only the handshake messages
            msg = json.loads(slow.ws.recv(timeout=10))
            if msg['op'] == 'advertise':
                ch = next((c for c in msg['channels'] if c['topic'] == '/camera/image_jpeg'), None)
        sub = {'op': 'subscribe', 'subscriptions': [{'id': 1, 'channelId': ch['id']}]}
        slow.ws.send(json.dumps(sub))
        good = FoxgloveClient(url)
        wait_for(lambda: good.channel('/camera/image_jpeg'), 10)
        sid = good.subscribe('/camera/image_jpeg')
        try:
            wait_for(lambda: int(_viewer_diag(diags).get('slow_client_drops', 0)) > 0, 240)
        except TimeoutError:
            raise AssertionError(
                f'no drop reported: {_viewer_diag(diags)}, good client got '
                f'{len(good.messages(sid))}, feed sent {feed.sent}'
            ) from None
        # The graph side is not stalled: the good client and the ROS side keep going.
        n0, r0 = len(good.messages(sid)), int(_viewer_diag(diags)['frames_received'])
        t0, p0 = time.monotonic(), feed.sent
        wait_for(lambda: len(good.messages(sid)) >= n0 + 20, 60)
        wait_for(lambda: int(_viewer_diag(diags)['frames_received']) >= r0 + 20, 30)
        d = _viewer_diag(diags)
        # Never decoding more than it sends: skipped frames are counted, sent <= rate.
        assert int(d['frames_sent']) + int(d['skipped_rate']) + int(d['skipped_no_client']) + int(
            d['bad_frames']
        ) == int(d['frames_received'])
        # Frames are taken at the image rate (15 Hz, the camera publishing 30): polled, the
        # others are overwritten inside DDS, never copied into the viewer (view/polling.py)
        taken, published = int(d['frames_received']) - r0, feed.sent - p0
        rate = taken / (time.monotonic() - t0)
        assert rate <= 15.0 * 1.25 and taken <= published, (rate, taken, published)
        assert proc.alive()
        good.close()
        sock.close()
    finally:
        feed.stop()


@pytest.mark.slow
@pytest.mark.timeout(240)
def test_twenty_connects_and_disconnects_mid_frame(start_node, ros_node):
    proc, url = _start_viewer(start_node)
    feed = FramePublisher(ros_node.node)
    try:
        port = int(url.rsplit(':', 1)[1])
        for i in range(20):
            c = FoxgloveClient(url)
            wait_for(lambda c=c: c.channel('/camera/image_jpeg'), 10)
            sid = c.subscribe('/camera/image_jpeg')
            if i % 2:
                wait_for(lambda c=c, sid=sid: c.messages(sid), 10)
                c.close()
            else:  # gone without a close frame, in the middle of a frame
                c.ws.socket.setsockopt(
                    socket.SOL_SOCKET, socket.SO_LINGER, struct.pack('ii', 1, 0)
                )
                c.ws.socket.close()
        # A raw TCP client that starts a handshake and leaves mid-request.
        s = socket.create_connection(('127.0.0.1', port))
        s.sendall(b'GET / HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\n')
        s.close()
        c = FoxgloveClient(url)
        wait_for(lambda: c.channel('/camera/image_jpeg'), 10)
        sid = c.subscribe('/camera/image_jpeg')
        wait_for(lambda: len(c.messages(sid)) >= 3, 20)
        import cv2

        jpeg = np.frombuffer(
            protobuf_class(c.channel('/camera/image_jpeg'))
            .FromString(c.messages(sid)[-1][1])
            .data,
            np.uint8,
        )
        assert cv2.imdecode(jpeg, cv2.IMREAD_COLOR).shape == (600, 800, 3)
        assert proc.alive()
        c.close()
    finally:
        feed.stop()


@pytest.mark.slow
def test_port_in_use_is_one_line_and_exit_2(start_node):
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        s.listen(1)
        port = s.getsockname()[1]
        proc = start_node(NODE, params={'port': port})
        wait_for(lambda: not proc.alive(), 60)
    assert proc.popen.returncode == 2, proc.log()
    lines = [ln for ln in proc.log().splitlines() if 'cannot serve' in ln]
    assert len(lines) == 1 and str(port) in lines[0] and 'port:=' in lines[0], proc.log()
    assert 'Traceback' not in proc.log()


@pytest.mark.slow
@pytest.mark.parametrize('bad', ['port:=70000', 'image_rate:=0', 'jpeg_quality:=0'])
def test_out_of_range_parameter_exit_2(start_node, bad):
    proc = start_node(NODE, ros_args=['-p', bad])
    wait_for(lambda: not proc.alive(), 60)
    assert proc.popen.returncode == 2, proc.log()
    assert 'Traceback' not in proc.log()


@pytest.mark.slow
def test_non_loopback_bind_is_logged_and_offers_no_control(start_node):
    proc = start_node(NODE, params={'port': 0, 'host': '0.0.0.0'})
    proc.wait_log('viewer ready', 30)
    assert 'reachable from other machines' in proc.log()
    url = re.search(r'viewer ready: ws://[0-9.]+:(\d+)', proc.log()).group(1)
    c = FoxgloveClient(f'ws://127.0.0.1:{url}')
    wait_for(lambda: c.server_info is not None, 10)
    assert 'clientPublish' not in c.server_info['capabilities']
    c.close()


@pytest.mark.parametrize(
    'profile', ['sim', 'sim-lockstep', 'sim-radio', 'real', 'replay', 'arena']
)
def test_profiles_start_the_viewer_only_with_viewer_on(profile):
    from glory_bringup.command_lines import LaunchOptions, build_commands
    from glory_bringup.profiles import load_profiles

    p = load_profiles()[profile]
    variables = {'bag': '/nonexistent'} if profile == 'replay' else {}
    names = [
        c.name
        for c in build_commands(
            p,
            LaunchOptions(variables=variables),
            pty_paths={'radio.bridge': 'a', 'radio.mcu': 'b'},
            check_files=False,
        )
    ]
    assert 'viewer' not in names
    on = build_commands(
        p,
        LaunchOptions(variables={**variables, 'viewer': 'on'}),
        pty_paths={'radio.bridge': 'a', 'radio.mcu': 'b'},
        check_files=False,
    )
    (viewer,) = [c for c in on if c.name == 'viewer']
    assert viewer.argv[1].endswith('viewer_node.py') and viewer.on_exit == 'ignore'


def test_shipped_layout_is_the_apps_export_format_and_names_served_topics():
    """config/foxglove_layout.json in the form the app's Layouts -> Import from file reads
    (the app's own export; Lichtblick's too), every topic one the viewer serves."""
    from glory_bringup.view.layout import APP_PANEL_TYPES, layout_json, layout_topics, mosaic_ids
    from glory_bringup.view.passthrough import PASSTHROUGH

    text = (Path(__file__).parents[1] / 'config' / 'foxglove_layout.json').read_text()
    assert text == layout_json(), 'regenerate: python -m glory_bringup.view.layout > config/...'
    app = json.loads(text)
    assert set(app) == {'configById', 'layout', 'globalVariables', 'userNodes', 'playbackConfig'}
    assert app['globalVariables'] == {} and app['userNodes'] == {}
    assert app['playbackConfig']['speed'] == 1.0
    ids = list(mosaic_ids(app['layout']))
    assert sorted(ids) == sorted(app['configById']) and len(ids) == len(set(ids)) == 6

    def splits(tree):  # every split of the mosaic: two children, a direction, a percentage
        if isinstance(tree, str):
            return
        assert set(tree) == {'first', 'second', 'direction', 'splitPercentage'}, tree
        assert tree['direction'] in ('row', 'column') and 0 < tree['splitPercentage'] < 100
        splits(tree['first'])
        splits(tree['second'])

    splits(app['layout'])
    assert app['layout']['splitPercentage'] == 60.0  # camera and 3D: 3 of 5
    kinds = {i.split('!', 1)[0] for i in ids}
    assert kinds == set(APP_PANEL_TYPES.values())
    for panel_id, config in app['configById'].items():
        assert config['foxglovePanelTitle'], panel_id
        for path in config.get('paths', []):
            assert path['timestampMethod'] == 'receiveTime', panel_id
    (scene,) = [c for i, c in app['configById'].items() if i.startswith('3D!')]
    assert scene['publish'] == {'type': 'pose', 'poseTopic': '/goal_pose'}
    assert scene['topics'] == {'/scene': {'visible': True}}
    (stop,) = [c for i, c in app['configById'].items() if i.startswith('CallService!')]
    assert stop['serviceName'] == '/glory_planner/stop' and stop['requestPayload'] == '{}'
    served = {'/' + t for t, *_ in PASSTHROUGH} | {'/camera/image_jpeg', '/scene', '/goal_pose'}
    topics = layout_topics(app)
    assert topics == {
        '/camera/image_jpeg',
        '/scene',
        '/goal_pose',
        '/glory/planner/status',
        '/glory/weights',
    }
    assert topics <= served, topics - served


@pytest.mark.slow
def test_goal_without_a_subscriber_is_refused_not_lost_silently(start_node):
    proc, url = _start_viewer(start_node)
    c = FoxgloveClient(url)
    wait_for(lambda: c.server_info is not None, 10)
    c.advertise(1, '/goal_pose', 'json', 'geometry_msgs/msg/PoseStamped')
    proc.wait_log('may publish goals on /goal_pose', 10)
    c.publish(1, _goal_json(1.0, 1.0))
    wait_for(lambda: any('nothing subscribes /goal_pose' in s['message'] for s in c.status), 20)
    assert 'goal from client 1: (' not in proc.log()
    c.close()
