"""Mission video from a bag: a browser-playable H.264 MP4 (or VP9 WebM) with the overlay.

``write_mission_video(bag, out)`` reads the recorded camera frames (``sensor_msgs/Image``, or
the PNG ``CompressedImage`` the recorder stores; to BGR by :mod:`glory_vision.imageconv`) and
draws on each, through glory_vision's camera model (the one overlay,
:func:`glory_vision.overlay.draw_pose_overlay`): the tracked ball's outline and stripe axes at
the pose the tracker stamped with that frame, the goal and the travelled trail, and a header
with the mission time, the planner's phase, speed and distance remaining. Frames are placed by
their header stamps (the real frame rate of the bag, variable if the camera was).

Encoder: PyAV (``av`` on PyPI), whose manylinux wheel carries FFmpeg with libx264 and libvpx:
H.264 (yuv420p, ``+faststart``) in MP4 plays in every browser and player; ``.webm`` gives VP9.
OpenCV's own writer (mp4v) makes files browsers cannot play. No rclpy here.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
import time

from glory_bag import BagError, BagReader, make_typestore
from glory_bag.images import COMPRESSED, IMAGE, decode_to_image
from glory_common.arena_names import robot_topic
from glory_vision.imageconv import EncodingError, image_to_bgr
from glory_vision.overlay import draw_pose_overlay
import numpy as np

from .planner_phase import phase_name
from .view.markers import orientation_matrix

#: Codec and pixel format per container suffix.
CODECS = {'.mp4': ('libx264', 'yuv420p'), '.webm': ('libvpx-vp9', 'yuv420p')}
TIME_BASE = Fraction(1, 90000)  # the MPEG clock


class VideoError(Exception):
    """The video cannot be written (no camera frames, bad output name); the text says why."""


@dataclass
class Track:
    """What the overlay needs, by header stamp [ns] (sorted)."""

    pose_stamp: np.ndarray  # (N,)
    pose: np.ndarray  # (N, 7): x y z qx qy qz qw
    status_stamp: np.ndarray  # (M,)
    status: np.ndarray  # (M, 3): phase, distance_remaining [m], speed [m/s]
    goals: list[tuple[int, float, float]]  # (log time ns, x, y)
    goal_accepted_ns: int | None  # the planner's goal_stamp of the first goal, if any


def _stamp_ns(msg) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def read_track(reader: BagReader, robot: str = '') -> Track:
    """Tracked poses, planner status and goals of an open bag (of robot ``robot`` of an arena
    bag: its topics under ``/robotK``)."""
    topics = {c.topic for c in reader.connections}
    pose, status, goal = (
        robot_topic(robot, t) for t in ('/glory/pose', '/glory/planner/status', '/goal_pose')
    )
    want = [t for t in (pose, status, goal) if t in topics]
    ps, pv, ss, sv, goals = [], [], [], [], []
    accepted = None
    for topic, log_ns, msg in reader.decoded(want):
        if topic == pose:
            p, o = msg.pose.position, msg.pose.orientation
            ps.append(_stamp_ns(msg))
            pv.append((p.x, p.y, p.z, o.x, o.y, o.z, o.w))
        elif topic == status:
            ss.append(_stamp_ns(msg))
            sv.append((msg.phase, msg.distance_remaining, msg.speed))
            gs = getattr(msg, 'goal_stamp', None)
            if accepted is None and gs is not None and (gs.sec or gs.nanosec):
                accepted = int(gs.sec) * 1_000_000_000 + int(gs.nanosec)
        else:
            goals.append((log_ns, msg.pose.position.x, msg.pose.position.y))
    po = np.argsort(ps, kind='stable')
    so = np.argsort(ss, kind='stable')
    return Track(
        np.asarray(ps, np.int64)[po],
        np.asarray(pv, float).reshape(-1, 7)[po],
        np.asarray(ss, np.int64)[so],
        np.asarray(sv, float).reshape(-1, 3)[so],
        goals,
        accepted,
    )


def _frame_bgr(store, conn, raw: bytes) -> tuple[int, np.ndarray]:
    """(header stamp [ns], a writable BGR copy to draw on) of a recorded frame."""
    if conn.msgtype == COMPRESSED:
        raw = decode_to_image(bytes(raw), store)
    img = store.deserialize_cdr(bytes(raw), IMAGE)
    try:
        return _stamp_ns(img), image_to_bgr(img, allow_mono=True, writable=True)
    except EncodingError as exc:
        raise VideoError(f'{conn.topic}: a frame that cannot be shown: {exc}') from None


def camera_topic(reader: BagReader) -> str:
    """The recorded camera topic (raw Image preferred), or VideoError naming the bag."""
    topics = sorted(
        c.topic
        for c in reader.connections
        if c.msgtype in (IMAGE, COMPRESSED) and 'overlay' not in c.topic
    )
    if not topics:
        raise VideoError(
            f'{reader.path}: no camera frames in the bag (no sensor_msgs Image '
            f'topic was recorded), so there is no video to write'
        )
    raw = [t for t in topics if t == '/camera/image_raw']
    return (raw or topics)[0]


def write_mission_video(
    bag: str | Path,
    out: str | Path,
    camera_file: str | None = None,
    crf: int = 23,
    robot: str = '',
) -> dict:
    """Write the mission video of ``bag`` to ``out`` (.mp4: H.264, .webm: VP9); ``robot``: the
    overlay is that robot's of an arena bag (the camera is the arena's, shared).

    Returns {'frames', 'duration_s', 'fps', 'codec', 'export_fps'}. Raises VideoError for a
    bag without camera frames or an unknown suffix, BagError for a bad bag.
    """
    import av
    from glory_vision.camera import load_camera

    out = Path(out)
    codec, pix_fmt = CODECS.get(out.suffix.lower(), (None, None))
    if codec is None:
        raise VideoError(f'{out}: unknown video type {out.suffix!r}; use .mp4 (H.264) or .webm')
    camera = load_camera(camera_file)
    from glory_sim.model.params import RobotParams

    radius = RobotParams().shell_radius
    store = make_typestore()
    t_start = time.perf_counter()
    with BagReader(bag, store) as reader:
        topic = camera_topic(reader)
        track = read_track(reader, robot)
        stamps = [s for _c, s, _r in reader.messages([topic])]
        if not stamps:
            raise VideoError(f'{bag}: {topic} has no messages, so there is no video to write')
        n = 0
        first = last = None
        container = av.open(
            str(out), 'w', options={'movflags': '+faststart'} if codec == 'libx264' else {}
        )
        stream = None
        prev_pts = -1
        try:
            for conn, log_ns, raw in reader.messages([topic]):
                stamp, frame = _frame_bgr(store, conn, raw)
                if first is None:
                    first = stamp
                    t0 = track.goal_accepted_ns or stamp  # mission clock: goal accepted
                    stream = _open_stream(container, codec, pix_fmt, frame, stamps, crf)
                _overlay(frame, camera, radius, track, stamp, t0, log_ns)
                pts = int(round((stamp - first) * 1e-9 / TIME_BASE))
                pts = max(pts, prev_pts + 1)
                prev_pts = pts
                vf = av.VideoFrame.from_ndarray(frame, format='bgr24')
                vf.pts = pts
                vf.time_base = TIME_BASE
                for packet in stream.encode(vf):
                    container.mux(packet)
                n += 1
                last = stamp
            for packet in stream.encode():
                container.mux(packet)
        finally:
            container.close()
    span = (last - first) * 1e-9 if n > 1 else 0.0
    fps = (n - 1) / span if span > 0 else float(stream.average_rate or 10)
    elapsed = time.perf_counter() - t_start
    return {
        'frames': n,
        'duration_s': round(span + (1.0 / fps if fps else 0.0), 3),
        'fps': round(fps, 3),
        'codec': codec,
        'export_fps': round(n / elapsed, 1),
    }


def _open_stream(container, codec: str, pix_fmt: str, frame: np.ndarray, stamps, crf: int):
    s = np.asarray(stamps, np.int64)
    span = (s[-1] - s[0]) * 1e-9
    fps = (len(s) - 1) / span if len(s) > 1 and span > 0 else 10.0
    rate = Fraction(fps).limit_denominator(1000)
    stream = container.add_stream(codec, rate=rate)
    stream.width, stream.height = frame.shape[1] & ~1, frame.shape[0] & ~1
    stream.pix_fmt = pix_fmt
    stream.time_base = TIME_BASE
    stream.codec_context.time_base = TIME_BASE
    if codec == 'libx264':
        stream.options = {'crf': str(crf), 'preset': 'veryfast', 'profile': 'high'}
    else:
        stream.options = {'crf': str(crf + 10), 'b': '0', 'deadline': 'realtime', 'cpu-used': '8'}
    return stream


def _overlay(
    frame: np.ndarray, camera, radius: float, track: Track, stamp: int, t0: int, log_ns: int
) -> None:
    centre = quat = None
    trail = None
    if len(track.pose_stamp):
        k = int(np.searchsorted(track.pose_stamp, stamp, side='right')) - 1
        if k >= 0:
            centre, quat = track.pose[k, :3], track.pose[k, 3:]
            trail = track.pose[max(0, k - 2000) : k + 1 : 3, :3]
    sent = [g for g in track.goals if g[0] <= log_ns]  # goals recorded before this frame
    goal = sent[-1][1:] if sent else None
    header = [f't = {(stamp - t0) * 1e-9:7.2f} s']
    if len(track.status_stamp):
        k = int(np.searchsorted(track.status_stamp, stamp, side='right')) - 1
        if k >= 0:
            phase, remaining, speed = track.status[k]
            header[0] += f'   {phase_name(phase).lower()}'
            header.append(f'speed {speed:.3f} m/s   {remaining:.3f} m to go')
    draw_pose_overlay(
        frame,
        camera,
        radius_m=radius,
        centre=centre,
        rotation=None if quat is None else orientation_matrix(quat),
        goal_xy=goal,
        trail=trail,
        header=header,
    )


__all__ = ['BagError', 'VideoError', 'write_mission_video']
