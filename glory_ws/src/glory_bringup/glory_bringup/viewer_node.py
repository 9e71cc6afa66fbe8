"""``glory_viewer`` node: the graph live in Foxglove, over the Foxglove WebSocket protocol.

Built on the Foxglove SDK (``foxglove-sdk``), it serves on ``ws://host:port`` (default
127.0.0.1:8765; a non-loopback ``host`` is an explicit choice, logged as such):

- ``/camera/image_jpeg`` foxglove.CompressedImage: the camera (``camera/image_raw``) as JPEG
  at ``image_rate`` Hz at most, with the overlay of :mod:`glory_bringup.overlay` when
  ``overlay:=true``. A frame is decoded only when it is going to be sent (a subscriber is
  connected and the rate allows it); the others are counted as skipped.
- ``/scene`` foxglove.SceneUpdate (frame ``map``) at ``scene_rate`` Hz: the scene of
  :mod:`glory_bringup.scene`, the same description as /glory/markers.
- ``/tf`` foxglove.FrameTransforms: map -> base_link (tracked pose), map -> camera (the
  calibrated camera's optical frame) and camera -> camera_optical_frame (identity).
- the ROS topics users plot, passed through as CDR with their ``ros2msg`` schemas: planner
  status, tracker status, weights, motor commands, tracked pose, ground-truth odometry.
- client publish: only ``/goal_pose`` (geometry_msgs/msg/PoseStamped, ``json`` or ``cdr``),
  republished on ``goal_pose`` RELIABLE + VOLATILE like ``ros2 topic pub --once``; a goal that
  is not finite is refused and logged (the planner validates the rest). Every other client
  channel is refused and logged, and the client is told with a status message. The
  planner's ``/glory_planner/stop`` (std_srvs/srv/Trigger) is offered as a service.
  With a non-loopback ``host`` both are offered only with ``remote_control:=true``.

A slow client never stalls the graph: the SDK queues at most ``message_backlog`` messages
per client and drops the oldest (the node counts each time the SDK reports a full outbox).

Over 500 lines: it is wiring only (server, channels, client-publish policy, diagnostics); the
scene, the overlay and the Foxglove conversion are their own modules.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
import ipaddress
import json
import logging
import math
import threading
import time
from typing import Any

import cv2
from diagnostic_msgs.msg import DiagnosticArray
import foxglove
from foxglove import Capability
from foxglove.channels import CompressedImageChannel, FrameTransformsChannel, SceneUpdateChannel
from foxglove.messages import CompressedImage, FrameTransforms
from foxglove.websocket import ServerListener
from geometry_msgs.msg import PoseStamped
from glory_common.node import DiagLevel, declare, diag_status, run_node
from glory_common.params import Param
from glory_msgs.msg import MotorCommand, PlannerStatus, TrackerStatus, WeightState
from nav_msgs.msg import Odometry
import numpy as np
import rclpy
from rclpy._rclpy_pybind11 import RCLError
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import Image
from std_srvs.srv import Trigger

from .foxglove_scene import frame_transform, ros2msg_schema, scene_update, timestamp
from .overlay import draw_overlay
from .scene_ros import RAW_TOPICS, SCENE_PARAMS, make_scene, subscribe_scene

DESCRIPTION = 'glory_viewer: the graph live in Foxglove (ws://127.0.0.1:8765 by default)'

PARAMS: list[Param] = [
    Param('host', '127.0.0.1', 'address to listen on (non-loopback: reachable from the network)'),
    Param('port', 8765, 'WebSocket port (0 = any free port)', min=0, max=65535),
    Param('jpeg_quality', 80, 'JPEG quality of the camera channel', min=1, max=100),
    Param(
        'image_rate',
        15.0,
        'most camera frames sent per second',
        unit='Hz',
        min=0.0,
        min_open=True,
        max=60.0,
    ),
    Param(
        'scene_rate', 10.0, 'scene updates per second', unit='Hz', min=0.0, min_open=True, max=60.0
    ),
    Param('overlay', False, 'draw the tracked outline, stripe axes, goal and trail on the image'),
    Param(
        'message_backlog',
        64,
        'messages queued per client before the oldest is dropped',
        min=2,
        max=100000,
    ),
    Param('remote_control', False, 'offer goal publishing and stop on a non-loopback host'),
    Param('diagnostics_period', 1.0, 'period of /diagnostics', unit='s', min=0.1, max=60.0),
    *SCENE_PARAMS,
]

#: ROS topics passed through (relative name, type, ROS type name, QoS depth, reliable).
PASSTHROUGH = (
    ('glory/planner/status', PlannerStatus, 'glory_msgs/msg/PlannerStatus', 10),
    ('glory/tracker/status', TrackerStatus, 'glory_msgs/msg/TrackerStatus', 10),
    ('glory/weights', WeightState, 'glory_msgs/msg/WeightState', 10),
    ('glory/motor_cmd', MotorCommand, 'glory_msgs/msg/MotorCommand', 100),
    ('glory/pose', PoseStamped, 'geometry_msgs/msg/PoseStamped', 10),
    ('glory/sim/odom', Odometry, 'nav_msgs/msg/Odometry', 10),
)
#: What the node counts (in /diagnostics).
COUNTS = (
    'frames_received',
    'frames_sent',
    'skipped_rate',
    'skipped_no_client',
    'bad_frames',
    'goals_published',
    'goals_refused',
    'publish_refused',
    'stop_calls',
)
PASSTHROUGH_CHECK_S = 0.5  # how often passed-through subscriptions follow the clients [s]
STATIC_PERIOD_S = 2.0  # how often the unchanging scene entities are resent [s]
GOAL_MATCH_TIMEOUT_S = 3.0  # wait this long for a subscriber of goal_pose, as ros2 topic pub
GOAL_SCHEMA = 'geometry_msgs/msg/PoseStamped'
#: QoS of ``ros2 topic pub`` (RELIABLE, VOLATILE).
GOAL_QOS = QoSProfile(
    depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE
)


class ViewerError(RuntimeError):
    """The server cannot start (port in use, bad address): one line, exit 2."""


class GoalRefusedError(ValueError):
    """A client's goal message that is not a usable PoseStamped (the text says why)."""


def is_loopback(host: str) -> bool:
    """True for 127.0.0.0/8, ::1 and 'localhost'."""
    if host == 'localhost':
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def goal_from_json(data: bytes) -> PoseStamped:
    """A PoseStamped from the JSON a Foxglove client publishes; GoalRefusedError if unusable."""
    try:
        obj = json.loads(data)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise GoalRefusedError(f'not JSON ({exc})') from None
    if not isinstance(obj, dict) or not isinstance(obj.get('pose'), dict):
        raise GoalRefusedError('no "pose" object (expected a geometry_msgs/msg/PoseStamped)')
    msg = PoseStamped()
    header = obj.get('header') or {}
    try:
        msg.header.frame_id = str(header.get('frame_id', ''))
        stamp = header.get('stamp') or {}
        msg.header.stamp.sec = int(stamp.get('sec', 0))
        msg.header.stamp.nanosec = int(stamp.get('nanosec', stamp.get('nsec', 0)))
        pos = obj['pose'].get('position') or {}
        ori = obj['pose'].get('orientation') or {}
        p = msg.pose.position
        p.x, p.y, p.z = (_number(pos, k, 0.0) for k in 'xyz')
        o = msg.pose.orientation
        o.x, o.y, o.z, o.w = (_number(ori, k, 1.0 if k == 'w' else 0.0) for k in 'xyzw')
    except (TypeError, ValueError, AttributeError, OverflowError) as exc:
        raise GoalRefusedError(f'malformed PoseStamped ({exc})') from None
    return msg


def _number(obj: dict, key: str, default: float) -> float:
    v = obj.get(key, default)
    if v is None or isinstance(v, bool) or not isinstance(v, (int, float)):
        raise GoalRefusedError(f'{key} = {v!r} is not a number')
    return float(v)


def check_goal(msg: PoseStamped) -> None:
    """GoalRefusedError for a goal the viewer must not pass on (non-finite position)."""
    p = msg.pose.position
    if not all(math.isfinite(v) for v in (p.x, p.y, p.z)):
        raise GoalRefusedError(f'goal position ({p.x}, {p.y}, {p.z}) is not finite')


class _SdkLogCounter(logging.Handler):
    """Counts the SDK's 'outbox full' reports (a slow client's data being dropped)."""

    def __init__(self) -> None:
        super().__init__(logging.INFO)
        self.outbox_full = 0

    def emit(self, record: logging.LogRecord) -> None:
        if 'outbox' in record.getMessage() and 'full' in record.getMessage():
            self.outbox_full += 1


class Listener(ServerListener):
    """The server's callbacks (SDK threads): subscriptions and the client-publish gate."""

    def __init__(self, viewer: ViewerNode) -> None:
        self.viewer = viewer

    def on_subscribe(self, client, channel) -> None:
        self.viewer.get_logger().info(f'client {client.id} subscribed to {channel.topic}')

    def on_unsubscribe(self, client, channel) -> None:
        pass

    def on_client_advertise(self, client, channel) -> None:
        self.viewer.client_advertised(client.id, channel)

    def on_client_unadvertise(self, client, client_channel_id: int) -> None:
        self.viewer.client_channels.pop((client.id, client_channel_id), None)

    def on_message_data(self, client, client_channel_id: int, data: bytes) -> None:
        self.viewer.client_message(client.id, client_channel_id, data)


class ViewerNode(Node):
    def __init__(self) -> None:
        super().__init__('glory_viewer')
        v = declare(self, PARAMS)
        self.values = v
        self._stopping = False
        self.scene = make_scene(self, v)
        self._lock = threading.Lock()
        self.counts = dict.fromkeys(COUNTS, 0)
        self.latency_s: deque[float] = deque(maxlen=300)
        self.client_channels: dict[tuple[int, int], tuple[str, str]] = {}  # -> (topic, encoding)
        self._last_sent = -math.inf
        self._period = 1.0 / v['image_rate']
        self.camera = None
        if v['overlay'] or v['draw_arena']:
            from glory_vision.camera import load_camera

            try:
                self.camera = load_camera(v['camera_file'] or None)
            except (OSError, ValueError) as exc:
                self.get_logger().warning(f'no camera model ({exc}): no overlay, no map->camera')

        host = v['host']
        loopback = is_loopback(host)
        control = loopback or v['remote_control']
        if not loopback:
            self.get_logger().warning(
                f'binding {host}:{v["port"]}: the live view is reachable from other machines '
                f'(explicit choice, host:={host}); remote goal publishing and stop are '
                f'{"ON (remote_control:=true)" if control else "off (remote_control:=false)"}'
            )
        self.goal_topic = self.resolve_topic_name('goal_pose')
        self.goal_pub = self.create_publisher(PoseStamped, 'goal_pose', GOAL_QOS)
        self.stop_client = self.create_client(Trigger, '/glory_planner/stop')
        self._sdk_log = _SdkLogCounter()
        logging.getLogger('foxglove').addHandler(self._sdk_log)
        foxglove.set_log_level('INFO')
        self.fox_context = foxglove.Context()
        caps = [Capability.ClientPublish, Capability.Services] if control else []
        services = [self._stop_service()] if control else []
        try:
            self.server = foxglove.start_server(
                name='glory',
                host=host,
                port=v['port'],
                capabilities=caps,
                supported_encodings=['json', 'cdr'] if control else None,
                server_listener=Listener(self),
                services=services or None,
                context=self.fox_context,
                message_backlog_size=v['message_backlog'],
            )
        except RuntimeError as exc:
            raise ViewerError(
                f'cannot serve on {host}:{v["port"]}: {exc}; choose another with -p port:=N'
            ) from None
        ctx = self.fox_context
        self.ch_image = CompressedImageChannel('/camera/image_jpeg', context=ctx)
        self.ch_scene = SceneUpdateChannel('/scene', context=ctx)
        self.ch_tf = FrameTransformsChannel('/tf', context=ctx)
        self.passthrough = {}
        # Passed-through topics are subscribed only while a client subscribes their channel
        # (every subscription costs the executor a wake-up per message, e.g. 100 Hz commands).
        self._lazy: dict[str, tuple] = {}
        self._lazy_subs: dict[str, Any] = {}
        for topic, cls, typename, depth in PASSTHROUGH:
            name = self.resolve_topic_name(topic)
            schema = foxglove.Schema(
                name=typename, encoding='ros2msg', data=ros2msg_schema(typename)
            )
            ch = foxglove.Channel(name, schema=schema, message_encoding='cdr', context=ctx)
            self.passthrough[topic] = forward = self._forward(ch)
            if topic not in RAW_TOPICS.values():  # those come from the scene's subscription
                self._lazy[topic] = (ch, cls, depth, forward)
        # The scene's inputs (pose 30 Hz, weights and ground truth 100 Hz) on a bare node of
        # their own, spun in a thread: a wake-up there walks 4 entities, not the ~30 of this
        # node (parameter services, timers, QoS event handlers), which is most of the CPU.
        self.inputs = rclpy.create_node(
            'glory_viewer_inputs',
            namespace=self.get_namespace(),
            context=self.context,
            start_parameter_services=False,
            use_global_arguments=False,
            enable_rosout=False,
        )
        self.refresh = subscribe_scene(
            self.inputs,
            self.scene,
            on_pose=self._on_pose,
            on_raw=lambda t, raw: self.passthrough[t](raw),
        )
        self._inputs_exec = SingleThreadedExecutor(context=self.context)
        self._inputs_exec.add_node(self.inputs)
        self._inputs_thread = threading.Thread(target=self._spin_inputs, daemon=True)
        self._inputs_thread.start()
        self._static_due = 0.0
        self.create_subscription(
            Image, 'camera/image_raw', self._on_image, qos_profile_sensor_data, raw=True
        )
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_timer(1.0 / v['scene_rate'], self._send_scene)
        self.create_timer(v['diagnostics_period'], self._diagnostics)
        self.create_timer(PASSTHROUGH_CHECK_S, self._sync_passthrough)
        self.get_logger().info(
            f'viewer ready: ws://{host}:{self.server.port} (open it in Foxglove: Open '
            f'connection -> Foxglove WebSocket)'
        )

    # ------------------------------------------------------------------------- outgoing

    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _forward(self, ch: foxglove.Channel):
        def cb(raw: bytes) -> None:
            if ch.has_sinks():
                ch.log(bytes(raw), log_time=self._now_ns())

        return cb

    def _sync_passthrough(self) -> None:
        for topic, (ch, cls, depth, forward) in self._lazy.items():
            sub = self._lazy_subs.get(topic)
            if ch.has_sinks() and sub is None:
                qos = QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)
                self._lazy_subs[topic] = self.create_subscription(
                    cls, topic, forward, qos, raw=True
                )
            elif not ch.has_sinks() and sub is not None:
                self.destroy_subscription(self._lazy_subs.pop(topic))

    def _on_pose(self, msg: PoseStamped) -> None:
        p = msg.pose.position
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        tfs = [frame_transform('map', 'base_link', (p.x, p.y, p.z), self.scene.quat_xyzw, stamp)]
        tfs += self._camera_tfs(stamp)
        self.ch_tf.log(FrameTransforms(transforms=tfs), log_time=stamp)

    def _camera_tfs(self, stamp: int) -> list:
        if self.camera is None:
            return []
        q = tuple(float(c) for c in self.camera.quat_xyzw)
        return [
            frame_transform('map', 'camera', self.camera.position, q, stamp),
            frame_transform('camera', 'camera_optical_frame', (0, 0, 0), (0, 0, 0, 1), stamp),
        ]

    def _send_scene(self) -> None:
        if not self.ch_scene.has_sinks() and not self.ch_tf.has_sinks():
            return
        now = self._now_ns()
        self.refresh()
        # The arena, grid and camera field of view do not change: resent every few seconds
        # (for clients that subscribe later), the rest on every tick.
        t = time.monotonic()
        with_static = t >= self._static_due
        if with_static:
            self._static_due = t + STATIC_PERIOD_S
        items = self.scene.items(with_static=with_static)
        self.ch_scene.log(scene_update(items, 'map', now), log_time=now)
        if self.scene.centre is None:  # no pose yet: still place the camera
            self.ch_tf.log(FrameTransforms(transforms=self._camera_tfs(now)), log_time=now)

    def _on_image(self, raw: bytes) -> None:
        self.counts['frames_received'] += 1
        if not self.ch_image.has_sinks():
            self.counts['skipped_no_client'] += 1
            return
        t = time.monotonic()
        if t - self._last_sent < self._period * 0.999:
            self.counts['skipped_rate'] += 1
            return
        msg = deserialize_message(bytes(raw), Image)  # the only frames decoded are sent ones
        try:
            frame = image_to_bgr(msg)
        except ValueError as exc:
            self.counts['bad_frames'] += 1
            self.get_logger().warning(f'camera frame refused: {exc}', throttle_duration_sec=5.0)
            return
        self._last_sent = t
        if self.values['overlay'] and self.camera is not None:
            s = self.scene
            draw_overlay(
                frame,
                self.camera,
                radius_m=s.options.shell_radius,
                centre=s.centre,
                quat_xyzw=s.quat_xyzw,
                goal_xy=s.goal,
                trail=s.path.points[-400:],
            )
        ok, jpeg = cv2.imencode(
            '.jpg', frame, [cv2.IMWRITE_JPEG_QUALITY, self.values['jpeg_quality']]
        )
        if not ok:
            self.counts['bad_frames'] += 1
            return
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        self.ch_image.log(
            CompressedImage(
                timestamp=timestamp(stamp),
                frame_id=msg.header.frame_id or 'camera_optical_frame',
                data=jpeg.tobytes(),
                format='jpeg',
            ),
            log_time=stamp,
        )
        self.counts['frames_sent'] += 1
        self.latency_s.append((self._now_ns() - stamp) * 1e-9)

    # ------------------------------------------------------------------------- incoming

    def client_advertised(self, client_id: int, channel) -> None:
        key = (client_id, channel.id)
        if (
            channel.topic != self.goal_topic
            or channel.schema_name != GOAL_SCHEMA
            or channel.encoding not in ('json', 'cdr')
        ):
            with self._lock:
                self.counts['publish_refused'] += 1
            text = (
                f'refused: client {client_id} may not publish {channel.topic} '
                f'({channel.schema_name}, {channel.encoding}); only {self.goal_topic} '
                f'({GOAL_SCHEMA}, json or cdr) and the planner stop service are allowed'
            )
            self.get_logger().warning(text)
            self.server.publish_status(text, foxglove.StatusLevel.Warning, id=f'refused-{key}')
            return
        self.client_channels[key] = (channel.topic, channel.encoding)
        self.get_logger().info(f'client {client_id} may publish goals on {channel.topic}')

    def client_message(self, client_id: int, channel_id: int, data: bytes) -> None:
        entry = self.client_channels.get((client_id, channel_id))
        if entry is None:
            with self._lock:
                self.counts['publish_refused'] += 1
            self.get_logger().warning(
                f'refused a message from client {client_id} on channel {channel_id}: not an '
                f'allowed goal channel',
                throttle_duration_sec=2.0,
            )
            return
        try:
            if entry[1] == 'json':
                msg = goal_from_json(data)
            else:
                try:
                    msg = deserialize_message(bytes(data), PoseStamped)
                except Exception as exc:  # rclpy raises plain errors for bad CDR
                    raise GoalRefusedError(f'bad CDR ({exc})') from None
            check_goal(msg)
        except GoalRefusedError as exc:
            with self._lock:
                self.counts['goals_refused'] += 1
            text = f'goal from client {client_id} refused: {exc}'
            self.get_logger().warning(text)
            self.server.publish_status(text, foxglove.StatusLevel.Warning, id='goal')
            return
        if not msg.header.frame_id:
            msg.header.frame_id = 'map'
        if msg.header.stamp.sec == 0 and msg.header.stamp.nanosec == 0:
            msg.header.stamp = self.get_clock().now().to_msg()
        # Like `ros2 topic pub --once`: wait for a matched subscriber (the planner), then send.
        # The viewer's own scene subscription is matched too: another one is needed.
        deadline = time.monotonic() + GOAL_MATCH_TIMEOUT_S
        while self.goal_pub.get_subscription_count() < 2 and time.monotonic() < deadline:
            time.sleep(0.02)
        if self.goal_pub.get_subscription_count() < 2:
            with self._lock:
                self.counts['goals_refused'] += 1
            text = (
                f'goal from client {client_id} refused: nothing subscribes {self.goal_topic} '
                f'(is the planner running?)'
            )
            self.get_logger().warning(text)
            self.server.publish_status(text, foxglove.StatusLevel.Warning, id='goal')
            return
        self.goal_pub.publish(msg)
        with self._lock:
            self.counts['goals_published'] += 1
        p = msg.pose.position
        self.get_logger().info(
            f'goal from client {client_id}: ({p.x:.3f}, {p.y:.3f}) m in {msg.header.frame_id}'
        )

    def _stop_service(self) -> foxglove.Service:
        empty = foxglove.Schema(name='std_srvs/srv/Trigger_Request', encoding='ros2msg', data=b'')
        resp = foxglove.Schema(
            name='std_srvs/srv/Trigger_Response',
            encoding='ros2msg',
            data=b'bool success\nstring message\n',
        )
        schema = foxglove.ServiceSchema(
            'std_srvs/srv/Trigger',
            request=foxglove.MessageSchema(encoding='json', schema=empty),
            response=foxglove.MessageSchema(encoding='json', schema=resp),
        )
        return foxglove.Service('/glory_planner/stop', schema=schema, handler=self._call_stop)

    def _call_stop(self, request) -> bytes:
        with self._lock:
            self.counts['stop_calls'] += 1
        self.get_logger().info(f'client {request.client_id}: stop the planner')
        if not self.stop_client.wait_for_service(timeout_sec=2.0):
            raise RuntimeError('the planner stop service /glory_planner/stop is not available')
        done = threading.Event()
        future = self.stop_client.call_async(Trigger.Request())
        future.add_done_callback(lambda _f: done.set())
        if not done.wait(5.0):
            raise RuntimeError('the planner did not answer the stop call within 5 s')
        res = future.result()
        return json.dumps({'success': bool(res.success), 'message': res.message}).encode()

    # ------------------------------------------------------------------------- health

    def _diagnostics(self) -> None:
        with self._lock:
            values: dict[str, Any] = dict(self.counts)
        lat = np.array(self.latency_s) if self.latency_s else np.zeros(0)
        values['latency_median_s'] = f'{np.median(lat):.4f}' if len(lat) else 'nan'
        values['latency_p95_s'] = f'{np.percentile(lat, 95):.4f}' if len(lat) else 'nan'
        values['slow_client_drops'] = self._sdk_log.outbox_full
        values['url'] = f'ws://{self.values["host"]}:{self.server.port}'
        level = DiagLevel.OK
        message = 'serving'
        if values['slow_client_drops']:
            level, message = DiagLevel.WARN, 'a slow client is dropping data'
        st = diag_status('glory_viewer', 'foxglove_ws', level, message, values)
        msg = DiagnosticArray(status=[st])
        msg.header.stamp = self.get_clock().now().to_msg()
        self.pub_diag.publish(msg)

    def _spin_inputs(self) -> None:
        try:
            while self.context.ok() and not self._stopping:
                self._inputs_exec.spin_once(timeout_sec=0.1)
        except (ExternalShutdownException, RCLError):
            pass  # shutting down

    def destroy_node(self) -> None:
        self._stopping = True
        thread = getattr(self, '_inputs_thread', None)
        if thread is not None:
            thread.join(2.0)
            self._inputs_exec.shutdown(timeout_sec=1.0)
            self.inputs.destroy_node()
        server = getattr(self, 'server', None)
        if server is not None:
            server.stop()
        logging.getLogger('foxglove').removeHandler(self._sdk_log)
        super().destroy_node()


def image_to_bgr(msg: Image) -> np.ndarray:
    """A sensor_msgs/Image (bgr8, rgb8, mono8) as a C-contiguous BGR array; ValueError else."""
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    enc = msg.encoding
    ch = {'bgr8': 3, 'rgb8': 3, 'mono8': 1, 'bgra8': 4, 'rgba8': 4}.get(enc)
    if ch is None:
        raise ValueError(f'encoding {enc!r} not supported (bgr8, rgb8, mono8, bgra8, rgba8)')
    data = (
        np.frombuffer(msg.data, dtype=np.uint8)
        if not isinstance(msg.data, np.ndarray)
        else msg.data
    )
    if h <= 0 or w <= 0 or step < w * ch or data.size < step * h:
        raise ValueError(f'{w}x{h} {enc} with step {step} does not fit {data.size} bytes')
    img = data[: step * h].reshape(h, step)[:, : w * ch].reshape(h, w, ch)
    if enc == 'mono8':
        return np.ascontiguousarray(np.repeat(img, 3, axis=2))
    if enc.startswith('rgb'):
        img = img[..., 2::-1] if ch == 3 else img[..., [2, 1, 0]]
    return np.array(img[..., :3], order='C')  # a writable copy to draw on


def main(args: Sequence[str] | None = None) -> int:
    return run_node(ViewerNode, DESCRIPTION, PARAMS, args, errors=(ViewerError,))
