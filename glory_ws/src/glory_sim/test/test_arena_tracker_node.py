"""arena_tracker_node.py as a real process (issue 26): rendered frames of three robots' balls
in over real DDS, each robot's pose (its position and its own stripes' orientation, resolved by
its planner's prior) and status out in its own namespace; a ball of no robot reported on
/diagnostics and given to none; bad images and a bad prior refused in one line, the node
lives."""

from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, QuaternionStamped
from glory_common.rotations import (
    matrix_to_quat_xyzw,
    quat_wxyz_to_matrix,
    quat_xyzw_to_matrix,
    rolling_rotation,
    rotation_angle,
)
from glory_msgs.msg import TrackerStatus
from glory_sim.render import OverheadRenderer, RenderOptions, SceneBall
from glory_testing import wait_for
from glory_vision.arena_balls import load_arena_balls
from glory_vision.camera import load_camera
from glory_vision.imageconv import bgr_to_fields
from glory_vision.orientation import snap_to_reference, symmetry_group
import numpy as np
import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Image

NODE = Path(__file__).parents[2] / 'glory_vision' / 'scripts' / 'arena_tracker_node.py'
CAM = load_camera()
ARENA4 = load_arena_balls()
ROBOTS = ['robot1', 'robot2', 'robot3']
R = ARENA4.appearances[0].radius
FPS = 30.0
# the planner's min_pose_confidence (glory_planner config; not importable here: the planner
# sits above the sim): an identified robot's pose must be used by its planner
MIN_POSE_CONFIDENCE = 0.35
STRANGER = (1.5, 2.3)  # robot4's magenta ball, in a 3-robot arena: nobody's


def _truth(k: int) -> dict[str, np.ndarray]:
    """Frame k's centres (m): three robots rolling slowly, at least 0.63 m apart."""
    return {
        'robot1': np.array([0.3 + 0.006 * k, 0.4, R]),
        'robot2': np.array([1.2, 1.0 + 0.005 * k, R]),
        'robot3': np.array([0.6 - 0.004 * k, 2.0, R]),
    }


def _image(img: np.ndarray, k: int, encoding: str = 'bgr8') -> Image:
    msg = Image(**bgr_to_fields(img))
    msg.encoding = encoding
    stamp = 100.0 + k / FPS
    msg.header.stamp.sec = int(stamp)
    msg.header.stamp.nanosec = int(round((stamp % 1.0) * 1e9))
    msg.header.frame_id = 'camera_optical_frame'
    return msg


def _key(msg) -> tuple[int, int]:
    return (msg.header.stamp.sec, msg.header.stamp.nanosec)


@pytest.mark.slow
def test_three_robots_each_pose_in_its_namespace_a_stranger_reported_bad_images_refused(
    start_node, ros_node
):
    proc = start_node(
        NODE,
        params={
            'arena_robots': ROBOTS,
            'image_reliability': 'reliable',  # PyPI Fast DDS loses 1.4 MB best-effort samples
            'diagnostics_period': 0.2,
        },
    )
    proc.wait_log('arena tracker ready', 30)
    poses = {r: ros_node.collect(PoseStamped, f'/{r}/glory/pose') for r in ROBOTS}
    status = {r: ros_node.collect(TrackerStatus, f'/{r}/glory/tracker/status') for r in ROBOTS}
    root_poses = ros_node.collect(PoseStamped, '/glory/pose')  # no namespace: nothing there
    diags = ros_node.collect(DiagnosticArray, '/diagnostics')
    qos = QoSProfile(depth=5, reliability=ReliabilityPolicy.RELIABLE)
    pub = ros_node.node.create_publisher(Image, '/camera/image_raw', qos)
    wait_for(lambda: pub.get_subscription_count() > 0, 20)
    for r in ROBOTS:
        wait_for(lambda r=r: status[r].subscription.get_publisher_count() > 0, 20)
        wait_for(lambda r=r: poses[r].subscription.get_publisher_count() > 0, 20)

    def send(msg: Image) -> dict[str, TrackerStatus]:
        """Publish a frame, wait for every robot's status of its stamp (resent if lost)."""
        key = _key(msg)

        def got():
            out = {r: [m for m in status[r].messages if _key(m) == key] for r in ROBOTS}
            return {r: m[-1] for r, m in out.items()} if all(out.values()) else None

        for _ in range(5):
            pub.publish(msg)
            try:
                return wait_for(got, 3.0)
            except TimeoutError:
                continue
        raise TimeoutError(f'no status of every robot for the frame stamped {key}')

    rend = OverheadRenderer(CAM, ARENA4.appearances[0], RenderOptions(noise_std=3.0, seed=2))
    rng = np.random.default_rng(11)  # every ball shows both its stripes (not a yaw only)
    rots0 = {r: quat_wxyz_to_matrix(rng.normal(size=4)) for r in [*ROBOTS, 'robot4']}

    def rots(k: int) -> dict[str, np.ndarray]:
        """Frame k's rotations body -> map: each ball rolled without slip from frame 0."""
        c0, c = _truth(0), _truth(k)
        return {r: rolling_rotation((c[r] - c0[r])[:2], R) @ rots0[r] for r in ROBOTS}

    # robot2's planner gives its model orientation (the truth here): robot2's symmetry resolved
    prior_pub = ros_node.node.create_publisher(
        QuaternionStamped, '/robot2/glory/tracker/orientation_prior', 10
    )
    wait_for(lambda: prior_pub.get_subscription_count() > 0, 20)
    prior = QuaternionStamped()
    prior.header.frame_id = 'map'
    q = prior.quaternion
    q.x, q.y, q.z, q.w = (float(v) for v in matrix_to_quat_xyzw(rots0['robot2']))
    prior_pub.publish(prior)
    bad = QuaternionStamped()  # all zeros: no rotation; robot3's prior refused, never used
    bad.quaternion.w = 0.0  # (the message's default is the identity)
    bad_pub = ros_node.node.create_publisher(
        QuaternionStamped, '/robot3/glory/tracker/orientation_prior', 10
    )
    wait_for(lambda: bad_pub.get_subscription_count() > 0, 20)
    bad_pub.publish(bad)
    wait_for(lambda: 'robot3: orientation prior refused' in proc.log(), 10)
    truth, confidences, errors, full = {}, [], [], {r: 0 for r in ROBOTS}
    for k in range(8):
        c = _truth(k)
        balls = [SceneBall(c[r], rots(k)[r], ARENA4.appearance(r)) for r in ROBOTS]
        balls.append(SceneBall((*STRANGER, R), rots0['robot4'], ARENA4.appearance('robot4')))
        msg = _image(rend.render_balls(balls), k)
        truth[_key(msg)] = c, rots(k)
        for r, st in send(msg).items():
            assert st.state == TrackerStatus.TRACKING, (k, r, st.text)
            assert st.confidence >= MIN_POSE_CONFIDENCE, (k, r, st.confidence)
            confidences.append(st.confidence)
            by = ('appearance',) if k == 0 else ('appearance', 'continuity')
            assert st.text.startswith(tuple(f'{r} TRACKING by {b}' for b in by)), st.text
            if st.orientation_confidence >= 0.4:  # stripes.min_confidence: the full rotation
                full[r] += 1
                resolved = '(stripe symmetry unresolved)' not in st.text
                assert resolved == (r == 'robot2'), st.text  # robot2 alone had a prior
            assert st.header.frame_id == 'map'
    assert min(full.values()) >= 6, full  # measured: 8 of 8 each
    group = symmetry_group(ARENA4.appearances[0].stripe_normals)
    angles = {r: [] for r in ROBOTS}
    for r in ROBOTS:
        got = poses[r].wait(8, 10)
        assert len(got) == 8
        for p in got:
            c, rot = truth[_key(p)]  # stamped with its image's stamp
            c, rot = c[r], rot[r]
            assert p.header.frame_id == 'map'
            err = np.hypot(p.pose.position.x - c[0], p.pose.position.y - c[1])
            assert err < 0.004, (r, err)  # measured: 1.8 mm at most (the yellow ball)
            errors.append(err)
            assert p.pose.position.z == pytest.approx(R)
            o = p.pose.orientation
            got_rot = quat_xyzw_to_matrix((o.x, o.y, o.z, o.w))
            if r == 'robot2':  # resolved: the rotation itself
                angles[r].append(np.degrees(rotation_angle(got_rot, rot)))
            elif (o.x, o.y, o.z, o.w) != (0.0, 0.0, 0.0, 1.0):  # up to the stripes' symmetry
                angles[r].append(np.degrees(snap_to_reference(got_rot, rot, group)[1]))
            assert np.hypot(p.pose.position.x - STRANGER[0], p.pose.position.y - STRANGER[1]) > 0.5
    assert not root_poses.messages
    worst = {r: max(a) for r, a in angles.items()}
    print(
        f'24 poses: error max {1e3 * max(errors):.2f} mm; status confidence min '
        f'{min(confidences):.2f}; orientations {[len(a) for a in angles.values()]}, worst '
        f'{ {r: round(w, 2) for r, w in worst.items()} } deg'
    )
    assert all(len(a) >= 6 for a in angles.values()), angles
    assert max(worst.values()) < 3.0, worst
    assert proc.log().count('orientation prior refused') == 1  # once, and the node lives

    def last_diag(pred):
        def found():
            for m in reversed(diags.messages):
                st = m.status[0]
                assert st.name == 'glory_arena_tracker'
                v = {kv.key: kv.value for kv in st.values}
                if pred(st, v):
                    return st, v
            return None

        return wait_for(found, 10)

    st, v = last_diag(lambda st, v: int(v['unidentified_balls']) >= 8)
    warn = last_diag(lambda st, v: st.level == b'\x01')[0]
    assert "stripe hue 300 deg is no robot's" in warn.message and 'x' in warn.message
    assert int(v['unidentified_frames']) >= 8 and v['robot2.state'] == 'TRACKING'
    # every ball of the 8 frames (3 robots and the stranger) looked at or kept by continuity
    looked, kept = int(v['stripes_looked_at']), int(v['kept_by_continuity'])
    assert looked + kept >= 8 * 4 and looked >= 8, v

    # Bad images: a mono image and one of the wrong size are refused, one line each
    c = _truth(8)
    img = rend.render_balls([SceneBall(c[r], rots(8)[r], ARENA4.appearance(r)) for r in ROBOTS])
    for st in send(_image(img, 8, 'mono8')).values():
        assert 'image refused' in st.text and 'mono8' in st.text and '\n' not in st.text
    small = _image(np.zeros((480, 640, 3), np.uint8), 9)
    for st in send(small).values():
        assert 'frame refused' in st.text and 'calibration' in st.text and '\n' not in st.text
    for r, st in send(_image(img, 10)).items():  # the node lives on and tracks
        assert st.state == TrackerStatus.TRACKING, (r, st.text)
    assert proc.alive()
    assert proc.log().count('mono8') == 1  # logged once
    err = last_diag(lambda st, v: st.level == b'\x02')[0]
    assert 'refused' in err.message
    _, v = last_diag(lambda st, v: int(v['frames_refused']) >= 2)
    assert int(v['frames_processed']) >= 9


@pytest.mark.slow
def test_the_camera_read_by_the_node_itself_source_of_image_files(start_node, ros_node, tmp_path):
    """``source``: the arena tracker reads its frames itself (the arena-real profile's camera;
    here an image glob of rendered frames, 10 Hz, exit at the end): every robot's pose within
    5 mm of its truth in every frame, then the node exits 0 by itself."""
    import cv2

    rend = OverheadRenderer(CAM, ARENA4.appearances[0], RenderOptions(noise_std=3.0, seed=4))
    rng = np.random.default_rng(3)
    rots = {r: quat_wxyz_to_matrix(rng.normal(size=4)) for r in ROBOTS}
    frames = 6
    for k in range(frames):
        c = _truth(k)
        img = rend.render_balls([SceneBall(c[r], rots[r], ARENA4.appearance(r)) for r in ROBOTS])
        cv2.imwrite(str(tmp_path / f'frame_{k:03d}.png'), img)
    poses = {r: ros_node.collect(PoseStamped, f'/{r}/glory/pose') for r in ROBOTS}
    status = {r: ros_node.collect(TrackerStatus, f'/{r}/glory/tracker/status') for r in ROBOTS}
    proc = start_node(
        NODE,
        params={
            'arena_robots': ROBOTS,
            'source': str(tmp_path / '*.png'),
            'source_rate': 10.0,
            'diagnostics_period': 0.2,
        },
    )
    proc.wait_log('arena tracker ready', 30)
    assert "on images '" in proc.log(), proc.log()
    wait_for(lambda: not proc.alive(), 60)
    assert proc.popen.returncode == 0, proc.log()
    assert f'ended after {frames} frames' in proc.log(), proc.log()
    # the first frames may go before DDS matched this test's readers: those that came
    for r in ROBOTS:
        got = list(poses[r].messages)
        assert got and len(status[r].messages) >= len(got), (r, len(got))
        k0 = frames - len(got)
        for k, msg in enumerate(got, start=k0):
            p = msg.pose.position
            err = float(np.hypot(p.x - _truth(k)[r][0], p.y - _truth(k)[r][1]))
            assert err <= 0.005, (r, k, err)
