"""Mission video: a browser-playable file from a recorded bag, overlay where the ball is.

The bag is written with the project's recorder (rosbag2 MCAP, camera frames stored as PNG,
as ``mission.py record`` does) from frames rendered by glory_sim's overhead renderer at the
calibrated 800x600 size, the ball rolling along the Sec. 6.2 line; /glory/pose carries each
frame's stamp as the tracker's does. The video is read back with OpenCV (FFmpeg) and PyAV.
"""

from __future__ import annotations

from pathlib import Path

import cv2
from glory_bag import BagRecorder, RecordOptions, make_typestore
from glory_bringup.video import VideoError, write_mission_video
from glory_common.rotations import matrix_to_quat_xyzw, rolling_rotation
from glory_vision.camera import load_camera
from glory_vision.overlay import CENTRE
import numpy as np
import pytest

GOAL = np.array([1.6, 2.4])
FPS = 20.0
SECONDS = 3.0
R = 0.29


def _write_bag(path: Path, frames: bool = True) -> list[tuple[int, np.ndarray]]:
    """The bag; returns (stamp ns, centre) of every recorded frame."""
    from glory_sim.render import OverheadRenderer

    st = make_typestore()
    T = st.types
    rec = BagRecorder(path, RecordOptions(images='png'), st)
    kinds = {
        '/glory/pose': 'geometry_msgs/msg/PoseStamped',
        '/goal_pose': 'geometry_msgs/msg/PoseStamped',
        '/glory/planner/status': 'glory_msgs/msg/PlannerStatus',
    }
    if frames:
        kinds['/camera/image_raw'] = 'sensor_msgs/msg/Image'
    for topic, kind in kinds.items():
        rec.add_topic(topic, kind)
    cam = load_camera()
    renderer = OverheadRenderer(cam) if frames else None
    t0 = 100 * 10**9

    def header(ns, frame='map'):
        return T['std_msgs/msg/Header'](
            stamp=T['builtin_interfaces/msg/Time'](sec=ns // 10**9, nanosec=ns % 10**9),
            frame_id=frame,
        )

    def pose_msg(ns, c, q):
        p = T['geometry_msgs/msg/Point'](x=c[0], y=c[1], z=c[2])
        o = T['geometry_msgs/msg/Quaternion'](x=q[0], y=q[1], z=q[2], w=q[3])
        pose = T['geometry_msgs/msg/Pose'](position=p, orientation=o)
        return T['geometry_msgs/msg/PoseStamped'](header=header(ns), pose=pose)

    def put(topic, ns, msg):
        rec.write(topic, ns, bytes(st.serialize_cdr(msg, kinds[topic])))

    put('/goal_pose', t0, pose_msg(t0, (*GOAL, 0.0), (0, 0, 0, 1)))
    out = []
    start = np.array([0.3, 0.4])
    n = int(SECONDS * FPS)
    for k in range(n):
        ns = t0 + int(round(k / FPS * 1e9)) + 10_000_000
        xy = start + (GOAL - start) * (k / n) * 0.8
        rot = rolling_rotation(xy - start, R)
        c = np.array([xy[0], xy[1], R])
        q = matrix_to_quat_xyzw(rot)
        if frames:
            img = renderer.render(c, rot)
            put(
                '/camera/image_raw',
                ns,
                T['sensor_msgs/msg/Image'](
                    header=header(ns, 'camera_optical_frame'),
                    height=img.shape[0],
                    width=img.shape[1],
                    encoding='bgr8',
                    is_bigendian=0,
                    step=img.shape[1] * 3,
                    data=img.reshape(-1),
                ),
            )
        put('/glory/pose', ns + 1000, pose_msg(ns, c, q))
        goal = T['geometry_msgs/msg/Point'](x=GOAL[0], y=GOAL[1], z=0.0)
        put(
            '/glory/planner/status',
            ns + 2000,
            T['glory_msgs/msg/PlannerStatus'](
                header=header(ns),
                phase=2,
                goal=goal,
                distance_remaining=float(np.linalg.norm(GOAL - xy)),
                speed=0.2,
                cross_track=0.0,
                strategy='closed_loop',
                text='',
                goal_stamp=T['builtin_interfaces/msg/Time'](sec=100, nanosec=0),
                request_stamp=T['builtin_interfaces/msg/Time'](sec=0, nanosec=0),
            ),
        )
        out.append((ns, c))
    rec.close()
    return out


def _recorded_frames(bag: Path, centres: dict) -> list[tuple[int, np.ndarray]]:
    """(header stamp, centre) of every camera frame the bag holds (what the recorder kept)."""
    from glory_bag import BagReader
    from glory_bringup.video import camera_topic

    out = []
    with BagReader(bag) as reader:
        for _t, _log, msg in reader.decoded([camera_topic(reader)]):
            h = getattr(msg, 'header', None)
            ns = h.stamp.sec * 10**9 + h.stamp.nanosec
            out.append((ns, centres[ns]))
    return out


@pytest.mark.slow
@pytest.mark.parametrize('suffix', ['.mp4', '.webm'])
def test_video_is_browser_playable_with_the_overlay_on_the_ball(tmp_path, suffix):
    import av

    written = dict(_write_bag(tmp_path / 'bag'))
    frames = _recorded_frames(tmp_path / 'bag', written)
    out = tmp_path / f'mission{suffix}'
    res = write_mission_video(tmp_path / 'bag', out)
    assert res['frames'] == len(frames)
    span = (frames[-1][0] - frames[0][0]) * 1e-9
    assert res['fps'] == pytest.approx((len(frames) - 1) / span, rel=1e-3)  # from the stamps
    # The container: H.264 (yuv420p) in MP4 / VP9 in WebM; frame count and duration.
    with av.open(str(out)) as f:
        s = f.streams.video[0]
        assert s.codec_context.name == ('h264' if suffix == '.mp4' else 'vp9')
        assert s.codec_context.pix_fmt == 'yuv420p'
        decoded = list(f.decode(s))
        assert len(decoded) == len(frames)
        times = np.array([fr.time for fr in decoded])
        assert times[-1] - times[0] == pytest.approx(span, abs=0.002)
    # OpenCV opens it, sees the codec and the frames.
    cap = cv2.VideoCapture(str(out))
    assert cap.isOpened()
    fourcc = int(cap.get(cv2.CAP_PROP_FOURCC)).to_bytes(4, 'little').decode(errors='replace')
    assert fourcc.lower() in (('avc1', 'h264') if suffix == '.mp4' else ('vp90', 'vp09'))
    assert cap.get(cv2.CAP_PROP_FRAME_WIDTH) == 800 and cap.get(cv2.CAP_PROP_FRAME_HEIGHT) == 600
    images = []
    while True:
        ok, img = cap.read()
        if not ok:
            break
        images.append(img)
    assert len(images) == len(frames)
    # Mid-mission: the overlay's green centre dot sits on the tracked (projected) position.
    cam = load_camera()
    k = len(frames) // 2
    u, v = cam.project(frames[k][1][None])[0].round().astype(int)
    b, g, r = images[k][v - 1 : v + 2, u - 1 : u + 2].reshape(-1, 3).mean(axis=0)
    assert g > 180 and r < 90 and b < 90, (b, g, r)
    assert CENTRE == (0, 255, 0)
    # ... and not where the ball is not: the same pixel in the first frame is not green.
    b0, g0, r0 = images[0][v, u].astype(int)
    assert not (g0 > 180 and r0 < 90 and b0 < 90)
    # The header band is darkened and has white text.
    assert images[k][:40].max() > 200


def test_bag_without_camera_frames_says_so(tmp_path):
    _write_bag(tmp_path / 'bag', frames=False)
    with pytest.raises(VideoError, match='no camera frames'):
        write_mission_video(tmp_path / 'bag', tmp_path / 'x.mp4')


def test_unknown_video_suffix_is_refused(tmp_path):
    with pytest.raises(VideoError, match='.mp4'):
        write_mission_video(tmp_path / 'nothing', tmp_path / 'x.avi')


MISSION = Path(__file__).parents[1] / 'scripts' / 'mission.py'


def _report(bag: Path, out: Path, video: Path):
    import subprocess
    import sys

    return subprocess.run(
        [
            sys.executable,
            str(MISSION),
            'report',
            str(bag),
            '--out',
            str(out),
            '--video',
            str(video),
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )


@pytest.mark.slow
def test_report_verb_writes_the_video_or_says_there_are_no_frames(tmp_path):
    _write_bag(tmp_path / 'with', frames=True)
    r = _report(tmp_path / 'with', tmp_path / 'r.png', tmp_path / 'm.mp4')
    assert r.returncode == 0, r.stderr
    assert 'libx264' in r.stdout and (tmp_path / 'm.mp4').stat().st_size > 10_000
    _write_bag(tmp_path / 'without', frames=False)
    r = _report(tmp_path / 'without', tmp_path / 'r2.png', tmp_path / 'n.mp4')
    assert r.returncode == 1, (r.stdout, r.stderr)
    lines = [ln for ln in r.stderr.splitlines() if 'no camera frames' in ln]
    assert len(lines) == 1 and 'Traceback' not in r.stderr, r.stderr
    assert not (tmp_path / 'n.mp4').exists()
