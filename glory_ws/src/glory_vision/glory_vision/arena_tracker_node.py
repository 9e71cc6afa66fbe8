"""ROS 2 node of the arena tracker (issue 26): one camera, every robot's pose in its namespace.

Input: the shared ``/camera/image_raw`` (sensor_msgs/Image; sensor-data QoS, or reliable with
``image_reliability:=reliable``; KEEP_LAST 1, the newest frame to a worker thread:
:class:`~glory_vision.frame_intake.FrameIntake`, as the one-ball tracker's). Per frame
:class:`~glory_vision.arena_tracker.ArenaTracker` finds every ball and gives each to its
robot or to none. Output, for each robot K of ``arena_robots``:

- ``/robotK/glory/pose`` (geometry_msgs/PoseStamped, frame ``map``, stamp = the image's,
  the ball's centre with z = R; nothing while LOST), its orientation by the one-ball
  tracker's rules: the robot's stripe orientation (fitted to its disc's stripe pixels) when
  its confidence reaches ``stripes.min_confidence``, else yaw only, else the identity
  (TrackerStatus.orientation_confidence and its text say which);
- ``/robotK/glory/tracker/status`` (glory_msgs/TrackerStatus, the same stamp): one per frame
  processed and one per frame refused; state TRACKING / COASTING / LOST, confidence (the
  detection's shape confidence, halved when only motion identified the ball, halved per
  coasting frame: the planner uses a pose from ``min_pose_confidence`` 0.35).

A ball no robot takes (no stripes, a hue of no robot, ambiguous outside exactly one gate) is
given to none: counted, and reported on ``/diagnostics`` (WARN, the count and the reasons).
Input per robot: ``/robotK/glory/tracker/orientation_prior`` (geometry_msgs/QuaternionStamped,
body -> map: its planner's model), which resolves the stripes' 8-fold symmetry; a prior that is
no rotation is refused (logged once), never used.
No namespace: the node builds the per-robot names itself
(``glory_common.arena_names.robot_topic``).
Parameters: ``glory_vision.arena_tracker_params.PARAMS`` (``--help``), all read-only.
"""

from __future__ import annotations

from collections import Counter
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, QuaternionStamped
from glory_common.arena_names import robot_topic
from glory_common.node import DiagLevel, declare, diag_status, run_node
from glory_common.qos import sensor
from glory_common.rotations import quat_xyzw_to_matrix
from glory_msgs.msg import TrackerStatus
import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import Image

from .arena_balls import load_arena_balls
from .arena_tracker import ArenaResult, ArenaTracker, RobotTrack
from .arena_tracker_params import NODE_NAME, PARAMS, arena_options_from_values
from .ball import BallConfigError
from .camera import CAMERA_FRAME_ID, load_camera
from .detect import ImageFrameError
from .frame_intake import ErrorOnce, FrameIntake
from .sources import SourceError, SourcePump
from .track_messages import pose_message, robot_status_message
from .tracker import TrackerConfigError, TrackState

DESCRIPTION = (
    'Glory arena tracker: every ball in the shared camera image, each robot K its pose and '
    'status on /robotK/glory/..., a ball of no robot reported on /diagnostics.'
)


class ArenaTrackerNode(Node):
    """The arena tracker node (see the module docstring)."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        p = self.values = declare(self, PARAMS)
        image_qos = sensor(p['image_reliability'] == 'reliable', depth=1)
        self.errors = ErrorOnce(self.get_logger().error)
        self.intake = FrameIntake(self._process, self._report_refusal, self.errors, 'arena')
        if not p['source']:  # first, so that DDS matches it with the camera while it builds
            self.create_subscription(Image, p['image_topic'], self.intake.put, image_qos)
        # configuration errors are fatal at start (run_node: one line, exit 2)
        self.camera = load_camera(p['camera_file'] or None)
        arena = load_arena_balls(p['arena_balls_file'] or None).select(p['arena_robots'])
        options = arena_options_from_values(p, 'parameters')
        self.tracker = ArenaTracker(self.camera, arena, options)
        self.robots = arena.names
        self.pose_pubs = {
            r: self.create_publisher(PoseStamped, robot_topic(r, 'glory/pose'), 10)
            for r in self.robots
        }
        self.status_pubs = {
            r: self.create_publisher(TrackerStatus, robot_topic(r, 'glory/tracker/status'), 10)
            for r in self.robots
        }
        for i, r in enumerate(self.robots):  # each planner's model resolves its stripes
            self.create_subscription(
                QuaternionStamped,
                robot_topic(r, 'glory/tracker/orientation_prior'),
                lambda msg, i=i: self._on_prior(i, msg),
                10,
            )
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.processed = 0
        self._proc_time = 0.0
        self.unidentified_balls = 0  # since start: detections given to no robot
        self.unidentified_frames = 0  # since start: frames with at least one
        self._reasons: Counter[str] = Counter()  # since the last /diagnostics
        self._last: ArenaResult | None = None
        self._lock = threading.Lock()  # the worker's figures, read by the diagnostics timer
        self.source: SourcePump | None = None
        if p['source']:  # a camera of the base station (the `arena-real` profile); fatal
            size = (self.camera.width, self.camera.height)
            self.source = SourcePump(p['source'], size, self._on_frame, self._on_error, self._end)
            rate = p['source_rate'] or self.source.fps or 30.0
            self.create_timer(1.0 / rate, self.source.tick)
            where = f'{self.source.kind} {p["source"]!r} at {rate:g} Hz'
        else:
            self.intake.start()
            where = p['image_topic']
        self.get_logger().info(
            f'arena tracker ready: {len(self.robots)} robots {list(self.robots)} on {where}'
        )
        self.create_timer(p['diagnostics_period'], self._publish_diagnostics)

    def _on_prior(self, robot: int, msg: QuaternionStamped) -> None:
        q = msg.quaternion
        try:
            self.tracker.set_orientation_prior(robot, quat_xyzw_to_matrix((q.x, q.y, q.z, q.w)))
        except ValueError as exc:  # never acted on: logged once, the node goes on
            self.errors.report(f'{self.robots[robot]}: orientation prior refused: {exc}')

    # ------------------------------------------------------------------ frames

    def _header(self):
        header = Image().header
        header.stamp = self.get_clock().now().to_msg()
        header.frame_id = CAMERA_FRAME_ID
        return header

    def _on_frame(self, frame: np.ndarray) -> None:
        """A frame of the ``source`` (the timer's thread): stamped now, processed here."""
        self.intake.count_received()
        self._process(frame, self._header())

    def _on_error(self, text: str) -> None:
        self.intake.count_received()
        self._refuse(self._header(), text)

    def _end(self) -> None:
        n = self.intake.counts.received
        self.get_logger().info(f'source {self.values["source"]!r} ended after {n} frames')
        if self.values['exit_at_end']:
            self.context.shutdown()  # ends run_node's spin; the exit code is 0

    def _refuse(self, header, text: str) -> None:
        """A frame the tracker refused: counted, then reported."""
        self.intake.count_refusal()
        self._report_refusal(header, text)

    def _report_refusal(self, header, text: str) -> None:
        """A refused frame (counted): logged once, and a status per robot saying why."""
        self.errors.report(text)
        counts = self.intake.counts
        last = {r.name: r for r in self._last.robots} if self._last is not None else {}
        for robot in self.robots:
            status = TrackerStatus()
            status.header.stamp = header.stamp
            status.header.frame_id = 'map'
            track = last.get(robot)
            status.state = int(track.state if track is not None else TrackState.LOST)
            status.frames_received = counts.received
            status.frames_dropped = counts.dropped
            status.text = text
            self.status_pubs[robot].publish(status)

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
        self._log_changes(res)
        with self._lock:
            self._proc_time += time.perf_counter() - t0
            self.processed += 1
            self._last = res
            if res.unidentified:
                self.unidentified_balls += len(res.unidentified)
                self.unidentified_frames += 1
                self._reasons.update(u.reason for u in res.unidentified)
        latency = self.get_clock().now().nanoseconds * 1e-9 - stamp
        counts = self.intake.counts
        least = self.tracker.options.tracker.stripes.min_confidence
        for track in res.robots:
            pose, orientation = pose_message(track, header.stamp, least)
            if pose is not None:
                self.pose_pubs[track.name].publish(pose)
            self.status_pubs[track.name].publish(
                robot_status_message(
                    track, header.stamp, latency, counts.received, counts.dropped, orientation
                )
            )

    def _log_changes(self, res: ArenaResult) -> None:
        """Log a robot found or lost, and the first frame of unidentified balls."""
        before = {r.name: r.state for r in self._last.robots} if self._last is not None else {}
        for track in res.robots:
            was = before.get(track.name, TrackState.LOST)
            if (track.state == TrackState.LOST) != (was == TrackState.LOST):
                self.get_logger().info(f'{track.name}: {_describe(track)}')
        had = self._last is not None and bool(self._last.unidentified)
        if res.unidentified and not had:
            self.get_logger().warning(
                f'{len(res.unidentified)} ball(s) given to no robot: '
                + '; '.join(
                    f'at ({u.center[0]:.2f}, {u.center[1]:.2f}) m: {u.reason}'
                    for u in res.unidentified
                )
            )

    # ------------------------------------------------------------------ diagnostics

    def _publish_diagnostics(self) -> None:
        with self._lock:
            res, reasons, self._reasons = self._last, self._reasons, Counter()
            processed, proc_time = self.processed, self._proc_time
            unidentified = (self.unidentified_balls, self.unidentified_frames)
        tracks = res.robots if res is not None else ()
        last_error = self.errors.take_last()
        lost = [t.name for t in tracks if t.state == TrackState.LOST]
        if last_error:
            level, message = DiagLevel.ERROR, last_error
        elif reasons:
            n = sum(reasons.values())
            level = DiagLevel.WARN
            message = f'{n} unidentified ball detection(s), given to no robot: ' + '; '.join(
                f'{k} x{c}' for k, c in reasons.most_common()
            )
        elif not processed:
            level, message = DiagLevel.WARN, 'no frames yet'
        elif lost:
            level, message = DiagLevel.WARN, f'LOST: {", ".join(lost)}'
        else:
            level, message = DiagLevel.OK, 'every robot tracked'
        counts = self.intake.counts
        mean_ms = 1e3 * proc_time / processed if processed else 0.0
        values: dict[str, object] = {
            'robots': ' '.join(self.robots),
            'frames_received': counts.received,
            'frames_processed': processed,
            'frames_dropped': counts.dropped,
            'frames_refused': counts.refused,
            'unidentified_balls': unidentified[0],
            'unidentified_frames': unidentified[1],
            'full_searches': self.tracker.full_searches,
            'stripes_looked_at': self.tracker.looks,
            'kept_by_continuity': self.tracker.continued,
            'mean_processing_ms': f'{mean_ms:.3f}',
        }
        for t in tracks:
            values[f'{t.name}.state'] = t.state.name
            values[f'{t.name}.confidence'] = f'{t.confidence:.2f}'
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


def _describe(track: RobotTrack) -> str:
    if track.position is None:
        return track.state.name
    x, y = track.position[:2]
    return f'{track.state.name} at ({x:.3f}, {y:.3f}) m by {track.identified_by or "prediction"}'


def main(args=None) -> int:
    """Entry point: ``arena_tracker_node.py [--help] [--ros-args -p name:=value ...]``."""
    return run_node(
        ArenaTrackerNode,
        DESCRIPTION,
        PARAMS,
        args,
        errors=(SourceError, FileNotFoundError, ValueError, TrackerConfigError, BallConfigError),
        orderly_sigint=True,
        name=NODE_NAME,
    )
