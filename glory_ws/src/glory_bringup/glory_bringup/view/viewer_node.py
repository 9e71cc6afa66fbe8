"""``glory_viewer`` node: the graph live in Foxglove, over the Foxglove WebSocket protocol.

It serves on ``ws://host:port`` (default 127.0.0.1:8765; a non-loopback ``host`` is an
explicit choice, logged as such):

- ``/camera/image_jpeg`` foxglove.CompressedImage: the camera (``camera/image_raw``, polled
  ``image_rate`` times a second KEEP_LAST 1, only while a client listens: view/polling.py) as
  JPEG at ``image_rate`` Hz at most, with the overlay of
  :func:`glory_vision.overlay.draw_pose_overlay` when ``overlay:=true`` (:mod:`.camera_feed`:
  a frame is decoded only when it is sent);
- ``/scene`` foxglove.SceneUpdate (frame ``map``) at ``scene_rate`` Hz: the scene of
  :mod:`.scene`, the same description as /glory/markers;
- ``/tf`` foxglove.FrameTransforms: map -> base_link (the newest tracked pose, 15 times a
  second), map -> camera (the calibrated camera's optical frame) and camera ->
  camera_optical_frame (identity), these two every 2 s (they do not change);
- the ROS topics users plot, passed through as CDR (:mod:`.passthrough`);
- client publish: only ``/goal_pose`` (:mod:`.client_goal`), republished on ``goal_pose``
  RELIABLE + VOLATILE like ``ros2 topic pub --once``; the planner's ``/glory_planner/stop``
  (std_srvs/srv/Trigger) as a service. With a non-loopback ``host`` both are offered only
  with ``remote_control:=true``.

In an arena (``arena_robots:=[robot1,robot2]``, :mod:`.arena_scene`) the scene holds every
robot (entities ``robotK/ball``, ..., in its stripe colour), /tf every ``robotK/base_link``,
the passthrough channels and the stop service are each robot's (``/robotK/glory/pose``,
``/robotK/glory_planner/stop``) and a client publishes goals on ``/robotK/goal_pose`` only
(:mod:`.arena_goals`); the camera is shared.

A slow client never stalls the graph (the SDK drops its oldest beyond ``message_backlog``:
:mod:`.foxglove_server`). Parameters: :mod:`.viewer_params` (which are dynamic, and when).
"""

from __future__ import annotations

from collections.abc import Sequence
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
import foxglove
from foxglove.channels import CompressedImageChannel, FrameTransformsChannel, SceneUpdateChannel
from foxglove.messages import CompressedImage, FrameTransforms
from geometry_msgs.msg import PoseStamped
from glory_common.node import DiagLevel, declare, diag_status, retime, run_node
from glory_common.params import Changes, config_kwargs
from glory_common.qos import NEWEST
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import Image

from .arena_scene import ArenaViewOptions, arena_scene, combined_draw, robot_frame
from .camera_feed import CameraFeed, scene_overlay
from .foxglove_scene import camera_transforms, frame_transform, scene_update, timestamp
from .foxglove_server import (
    OutboxFullCounter,
    ServerCallbacks,
    ViewerError,
    ViewerServerOptions,
    start_viewer_server,
)
from .image_cdr import ImageCdrError, read_image
from .polling import PolledNode
from .scene_ros import (
    load_scene_camera,
    make_scene,
    subscribe_scene,
)
from .viewer_params import PARAMS, feed_settings, stripe_colours
from .viewer_robots import RobotControls, robot_passthroughs

DESCRIPTION = 'glory_viewer: the graph live in Foxglove (ws://127.0.0.1:8765 by default)'

PASSTHROUGH_CHECK_S = 0.5  # how often passed-through subscriptions follow the clients [s]
INPUT_POLL_HZ = 15.0  # the scene's inputs are taken this often (every pose: the trail)
STATIC_PERIOD_S = 2.0  # how often the unchanging scene entities are resent [s]


def _read_frame(raw: bytes) -> Any:
    """A camera frame's fields, its pixels not copied (image_cdr.py; else rclpy's)."""
    try:
        return read_image(raw)
    except ImageCdrError:
        return deserialize_message(raw, Image)


class ViewerNode(Node):
    def __init__(self) -> None:
        super().__init__('glory_viewer')
        v = self.values = declare(self, PARAMS, self._on_params)
        self._stopping = False
        self.camera = load_scene_camera(self, v, needed=v['overlay'] or v['draw_arena'])
        view = ArenaViewOptions(**config_kwargs(ArenaViewOptions, v))
        self.robots = robots = view.robots  # ('',): the one-robot view
        self.scene = arena_scene(
            robots,
            lambda pal, shared: make_scene(v, self.camera, pal, shared),
            stripe_colours(view),
        )
        server = ViewerServerOptions(**config_kwargs(ViewerServerOptions, v))
        if not server.loopback:
            self.get_logger().warning(
                f'binding {server.host}:{server.port}: the live view is reachable from other '
                f'machines (explicit choice, host:={server.host}); remote goal publishing and '
                f'stop are {"ON" if server.control else "off"} '
                f'(remote_control:={str(server.remote_control).lower()})'
            )
        self.controls = RobotControls(
            self,
            robots,
            lambda text, key: self.server.publish_status(
                text, foxglove.StatusLevel.Warning, id=key
            ),
            self._now_ns,
            server.stop_answer_wait,
        )
        self.gate = self.controls.gate
        draws = [scene_overlay(self.camera, s) for s in self.scene.scenes] if self.camera else []
        self.feed = CameraFeed(
            feed_settings(v, self.camera is not None),
            decode=_read_frame,
            draw=combined_draw(draws) if draws else None,
            warn=lambda text: self.get_logger().warning(text, throttle_duration_sec=5.0),
        )
        self._serve(server)
        self._static_due = 0.0
        self._start_inputs()
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.scene_timer = self.create_timer(1.0 / v['scene_rate'], self._send_scene)
        self.diag_timer = self.create_timer(v['diagnostics_period'], self._diagnostics)
        for passthrough in self.passthrough.values():
            self.create_timer(PASSTHROUGH_CHECK_S, passthrough.sync)
        self.get_logger().info(
            f'viewer ready: ws://{server.host}:{self.server.port} (open it in Foxglove: Open '
            f'connection -> Foxglove WebSocket)'
        )

    def _on_params(self, changes: Changes) -> None:
        """``ros2 param set``: the camera channel's settings for the next frame (built by the
        same rows), the scene and diagnostics timers' new periods."""
        values = {**self.values, **changes}
        self.feed.settings = feed_settings(values, self.camera is not None)
        if 'image_rate' in changes:  # the camera's poll follows (view/polling.py)
            self.camera_in.period = 1.0 / changes['image_rate']
        if 'scene_rate' in changes:
            retime(self.scene_timer, 1.0 / changes['scene_rate'])
        if 'diagnostics_period' in changes:
            retime(self.diag_timer, changes['diagnostics_period'])

    # ------------------------------------------------------------------------- wiring

    def _serve(self, options: ViewerServerOptions) -> None:
        """The WebSocket server, its channels and the passed-through topics."""
        self.outbox = OutboxFullCounter().attach()
        self.fox_context = ctx = foxglove.Context()
        gate = self.gate
        callbacks = ServerCallbacks(
            advertise=gate.advertise,
            unadvertise=gate.unadvertise,
            message=gate.message,
            subscribed=lambda client, topic: self.get_logger().info(
                f'client {client} subscribed to {topic}'
            ),
        )
        self.server = start_viewer_server(options, callbacks, self.controls.services(), ctx)
        self.ch_image = CompressedImageChannel('/camera/image_jpeg', context=ctx)
        self.ch_scene = SceneUpdateChannel('/scene', context=ctx)
        self.ch_tf = FrameTransformsChannel('/tf', context=ctx)
        self.passthrough = robot_passthroughs(self, ctx, self.robots, self._now_ns)

    def _start_inputs(self) -> None:
        # The scene's inputs and the camera on bare nodes of their own, polled in threads
        # (view/polling.py; the camera at image_rate, only while a client listens).
        ns, ctx = self.get_namespace(), self.context
        self._tf_pose: dict[str, PoseStamped] = {}  # the newest pose of each robot
        self._tf_static_due = 0.0
        self.inputs = PolledNode(
            ctx, 'glory_viewer_inputs', ns, INPUT_POLL_HZ, after=self._send_tf
        )
        self._refresh = [
            subscribe_scene(
                self.inputs,
                self.scene.scene(r),
                on_pose=lambda msg, r=r: self._tf_pose.__setitem__(r, msg),
                on_raw=self.passthrough[r].forward,
                robot=r,
            )
            for r in self.robots
        ]
        rate = self.values['image_rate']
        self.camera_in = PolledNode(ctx, 'glory_viewer_camera', ns, rate, self.ch_image.has_sinks)
        self.camera_in.subscribe(Image, 'camera/image_raw', self._on_image, NEWEST, raw=True)
        self.inputs.start()
        self.camera_in.start()

    # ------------------------------------------------------------------------- outgoing

    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _send_tf(self) -> None:  # each robot's newest pose; the camera's (fixed) every few s
        poses, self._tf_pose = self._tf_pose, {}
        if not poses:
            return
        tfs = []
        for robot, msg in poses.items():
            p, quat = msg.pose.position, self.scene.scene(robot).quat_xyzw
            stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            tfs.append(frame_transform('map', robot_frame(robot), (p.x, p.y, p.z), quat, stamp))
        t = time.monotonic()
        if t >= self._tf_static_due:
            self._tf_static_due = t + STATIC_PERIOD_S
            tfs += camera_transforms(self.camera, stamp)
        self.ch_tf.log(FrameTransforms(transforms=tfs), log_time=stamp)

    def _send_scene(self) -> None:
        if not self.ch_scene.has_sinks() and not self.ch_tf.has_sinks():
            return
        now = self._now_ns()
        for refresh in self._refresh:
            refresh()
        # The arena, grid and camera field of view do not change: resent every few seconds
        # (for clients that subscribe later), the rest on every tick.
        t = time.monotonic()
        with_static = t >= self._static_due
        if with_static:
            self._static_due = t + STATIC_PERIOD_S
        items = self.scene.items(with_static=with_static)
        self.ch_scene.log(scene_update(items, 'map', now), log_time=now)
        if not self.scene.any_pose:  # no pose yet: still place the camera
            tfs = camera_transforms(self.camera, now)
            self.ch_tf.log(FrameTransforms(transforms=tfs), log_time=now)

    def _on_image(self, raw: bytes) -> None:
        frame = self.feed.offer(raw, self.ch_image.has_sinks())
        if frame is None:
            return
        image = CompressedImage(
            timestamp=timestamp(frame.stamp_ns),
            frame_id=frame.frame_id,
            data=frame.jpeg,
            format='jpeg',
        )
        self.ch_image.log(image, log_time=frame.stamp_ns)
        self.feed.note_latency(self._now_ns(), frame)

    # ------------------------------------------------------------------------- health

    def _diagnostics(self) -> None:
        values: dict[str, Any] = {**self.feed.counts, **self.gate.snapshot()}
        values['stop_calls'] = self.controls.stop_calls
        for name, latency in zip(('median', 'p95'), self.feed.latency_percentiles(), strict=True):
            values[f'latency_{name}_s'] = f'{latency:.4f}'
        values['slow_client_drops'] = self.outbox.outbox_full
        values['url'] = f'ws://{self.values["host"]}:{self.server.port}'
        level, message = DiagLevel.OK, 'serving'
        if values['slow_client_drops']:
            level, message = DiagLevel.WARN, 'a slow client is dropping data'
        msg = DiagnosticArray(
            status=[diag_status('glory_viewer', 'foxglove_ws', level, message, values)]
        )
        msg.header.stamp = self.get_clock().now().to_msg()
        self.pub_diag.publish(msg)

    def destroy_node(self) -> None:
        self._stopping = True
        for polled in (getattr(self, 'inputs', None), getattr(self, 'camera_in', None)):
            if polled is not None:
                polled.stop()
        for part, stop in (('server', 'stop'), ('outbox', 'detach')):  # as far as built
            if getattr(self, part, None) is not None:
                getattr(getattr(self, part), stop)()
        super().destroy_node()


def main(args: Sequence[str] | None = None) -> int:
    return run_node(
        ViewerNode, DESCRIPTION, PARAMS, args, errors=(ViewerError,), name='glory_viewer'
    )
