"""ROS 2 node of the overhead camera tracker: wires topics and parameters to glory_vision.

Input: ``/camera/image_raw`` (sensor_msgs/Image, sensor-data QoS, or reliable with
``image_reliability:=reliable``), or an OpenCV source chosen with the ``source`` parameter
(device index, video file, image glob) so that a real camera needs no other driver. Output:
``/glory/pose`` (geometry_msgs/PoseStamped, frame map, stamp = the image's stamp; nothing
while LOST), ``/glory/tracker/status`` (glory_msgs/TrackerStatus, one per frame processed or
refused), optional ``/glory/tracker/overlay`` (off by default), ``/diagnostics``. An
orientation prior (e.g. from the planner's model) may be given on
``/glory/tracker/orientation_prior`` (geometry_msgs/QuaternionStamped, body -> map).

Orientation in the pose: the full stripe orientation when its confidence reaches
``stripes.min_confidence``; a yaw-only rotation about z when only the yaw is known (one stripe
seen); the identity when unknown. TrackerStatus.orientation_confidence tells which.

Parameters: one table, ``glory_vision.tracker_params.PARAMS`` (``--help`` prints it); its
dynamic rows (``tracker_params.DYNAMIC``) change with ``ros2 param set`` from the next frame.
Images (KEEP_LAST 1: the newest, never a queue) go to a worker thread
(:class:`~glory_vision.frame_intake.FrameIntake`); SIGINT stops that thread before the context
is shut down (``run_node(orderly_sigint=True)``).
"""

from __future__ import annotations

import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, QuaternionStamped
from glory_common.node import DiagLevel, declare, diag_status, retime, run_node
from glory_common.params import Changes
from glory_common.qos import sensor
from glory_common.rotations import quat_xyzw_to_matrix
from glory_msgs.msg import TrackerStatus
import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import Image

from .ball import load_ball
from .camera import CAMERA_FRAME_ID, load_camera
from .detect import ImageFrameError
from .frame_intake import ErrorOnce, FrameIntake
from .imageconv import bgr_to_fields
from .overlay import draw_overlay
from .sources import SourceError, SourcePump
from .track_messages import pose_message
from .tracker import Tracker, TrackerConfigError, TrackResult, TrackState
from .tracker_params import NODE_NAME, PARAMS, options_from_values

DESCRIPTION = 'Glory overhead camera tracker: ball position and stripe orientation.'


class TrackerNode(Node):
    """The tracker node (see the module docstring)."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        p = self.values = declare(self, PARAMS, self._on_params)
        # the newest frame, never a queue (KEEP_LAST 1; and the worker's slot below)
        image_qos = sensor(p['image_reliability'] == 'reliable', depth=1)
        self.errors = ErrorOnce(self.get_logger().error)
        self.intake = FrameIntake(self._process, self._report_refusal, self.errors)
        if not p['source']:
            # First, so that DDS matches it with the camera while the rest is built (a
            # respawned tracker's first frame comes sooner); frames are taken once spinning.
            self.create_subscription(Image, p['image_topic'], self.intake.put, image_qos)
        # Configuration errors are fatal at start (run_node: one line, exit 2).
        self.camera = load_camera(p['camera_file'] or None)
        self.ball = load_ball(p['ball_file'] or None)
        self.tracker = Tracker(self.camera, self.ball, options_from_values(p, 'parameters'))
        initial = p['initial_orientation_wxyz']
        if len(initial) == 4:
            w, x, y, z = initial
            self.tracker.set_orientation_prior(quat_xyzw_to_matrix((x, y, z, w)))
        self.source_spec = p['source']
        self.exit_at_end = p['exit_at_end']

        self.pose_pub = self.create_publisher(PoseStamped, 'glory/pose', 10)
        self.status_pub = self.create_publisher(TrackerStatus, 'glory/tracker/status', 10)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.overlay_pub = (
            self.create_publisher(Image, 'glory/tracker/overlay', image_qos)
            if p['publish_overlay']
            else None
        )
        self.create_subscription(
            QuaternionStamped, 'glory/tracker/orientation_prior', self._on_prior, 10
        )
        self.processed = 0
        self._proc_time = 0.0
        self._last_result: TrackResult | None = None
        self.source = None
        if self.source_spec:
            # SourceError: fatal at start
            size = (self.camera.width, self.camera.height)
            self.source = SourcePump(
                self.source_spec, size, self._on_source_frame, self._on_source_error, self._ended
            )
            rate = p['source_rate'] or self.source.fps or 30.0
            self.create_timer(1.0 / rate, self.source.tick)
            self.get_logger().info(
                f'tracker ready: reading {self.source.kind} {self.source_spec!r} at {rate:g} Hz'
            )
        else:
            self.intake.start()
            self.get_logger().info(f'tracker ready: subscribed to {p["image_topic"]}')
        self.diag_timer = self.create_timer(p['diagnostics_period'], self._publish_diagnostics)

    def _on_params(self, changes: Changes) -> None:
        """``ros2 param set``: options rebuilt by the same table, taken at the next frame."""
        self.tracker.use_options(options_from_values({**self.values, **changes}, 'parameters'))
        if 'diagnostics_period' in changes:
            retime(self.diag_timer, changes['diagnostics_period'])

    # ------------------------------------------------------------------ inputs

    def _on_prior(self, msg: QuaternionStamped) -> None:
        q = msg.quaternion
        try:
            self.tracker.set_orientation_prior(quat_xyzw_to_matrix((q.x, q.y, q.z, q.w)))
        except ValueError as exc:
            self.errors.report(f'orientation prior refused: {exc}')

    def _on_source_error(self, text: str) -> None:
        self.intake.count_received()
        self._refuse(None, text)

    def _ended(self) -> None:
        self.get_logger().info(
            f'source {self.source_spec!r} ended after {self.intake.counts.received} frames'
        )
        if self.exit_at_end:
            self.context.shutdown()  # ends run_node's spin; the exit code is 0

    def _on_source_frame(self, frame: np.ndarray) -> None:
        self.intake.count_received()
        header = Image().header
        header.stamp = self.get_clock().now().to_msg()
        header.frame_id = CAMERA_FRAME_ID
        self._process(frame, header)

    # ------------------------------------------------------------------ processing

    def _refuse(self, header, text: str) -> None:
        """A frame refused here (by the tracker, or the source): counted, then reported."""
        self.intake.count_refusal()
        self._report_refusal(header, text)

    def _report_refusal(self, header, text: str) -> None:
        """A refused frame (already counted): logged once, and its status."""
        self.errors.report(text)
        counts = self.intake.counts
        status = TrackerStatus()
        if header is not None:
            status.header.stamp = header.stamp
        status.header.frame_id = 'map'
        status.state = int(self.tracker.state)
        status.frames_received = counts.received
        status.frames_dropped = counts.dropped
        status.text = text
        self.status_pub.publish(status)

    def _process(self, frame: np.ndarray, header) -> None:
        stamp = header.stamp.sec + 1e-9 * header.stamp.nanosec
        t0 = time.perf_counter()
        try:
            res = self.tracker.process(frame, stamp)
        except ImageFrameError as exc:
            self._refuse(header, f'frame refused: {exc}')
            return
        except Exception as exc:  # noqa: BLE001 - a node never dies on one bad frame
            self._refuse(header, f'frame failed: {type(exc).__name__}: {exc}')
            return
        self._proc_time += time.perf_counter() - t0
        self.processed += 1
        prev = self._last_result.state if self._last_result is not None else None
        self._last_result = res
        if res.state != prev and (res.state == TrackState.LOST) != (prev == TrackState.LOST):
            # log track changes (found / lost), not every frame
            self.get_logger().info(f'{res.state.name}: {res.text or res.searched}')
        min_conf = self.tracker.options.stripes.min_confidence
        pose, orient_mode = pose_message(res, header.stamp, min_conf)
        if pose is not None:
            self.pose_pub.publish(pose)
        now = self.get_clock().now().nanoseconds * 1e-9
        status = TrackerStatus()
        status.header.stamp = header.stamp
        status.header.frame_id = 'map'
        status.state = int(res.state)
        status.confidence = float(res.confidence)
        status.orientation_confidence = float(res.orientation_confidence)
        status.latency = float(max(0.0, now - stamp))
        counts = self.intake.counts
        status.frames_received = counts.received
        status.frames_dropped = counts.dropped
        status.text = f'{res.text or res.searched}; {orient_mode}'
        self.status_pub.publish(status)
        if self.overlay_pub is not None:
            msg = Image(header=header, **bgr_to_fields(draw_overlay(frame, res, self.camera)))
            self.overlay_pub.publish(msg)

    def _publish_diagnostics(self) -> None:
        res = self._last_result
        state = res.state if res is not None else TrackState.LOST
        last_error = self.errors.take_last()
        if last_error:
            level, message = DiagLevel.ERROR, last_error
        elif state == TrackState.LOST:
            level = DiagLevel.WARN
            message = 'no ball in view' if self.processed else 'no frames yet'
        else:
            level, message = DiagLevel.OK, state.name
        mean_ms = 1e3 * self._proc_time / self.processed if self.processed else 0.0
        counts = self.intake.counts
        values = {
            'state': state.name,
            'frames_received': counts.received,
            'frames_processed': self.processed,
            'frames_dropped': counts.dropped,
            'frames_refused': counts.refused,
            'mean_processing_ms': f'{mean_ms:.3f}',
        }
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        arr.status = [diag_status(NODE_NAME, self.camera.camera_name, level, message, values)]
        self.diag_pub.publish(arr)

    def destroy_node(self) -> None:
        """Stop the worker (it may be publishing) first, then the node's entities."""
        self.intake.stop()
        if self.source is not None:
            self.source.close()
        super().destroy_node()


def main(args=None) -> int:
    """Entry point: ``tracker_node.py [--help] [--ros-args -p name:=value ...]``."""
    return run_node(
        TrackerNode,
        DESCRIPTION,
        PARAMS,
        args,
        errors=(SourceError, FileNotFoundError, ValueError, TrackerConfigError),
        orderly_sigint=True,
        name=NODE_NAME,
    )
