"""tracker_node.py as a real process: rendered Images in, poses with the image stamps out;
bad inputs (encodings, sizes, missing video) never crash it."""

from pathlib import Path
import time

import cv2
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from glory_msgs.msg import TrackerStatus
from glory_sim.render import OverheadRenderer, RenderOptions
from glory_testing import wait_for
from glory_vision.ball import load_ball
from glory_vision.camera import load_camera
from glory_vision.imageconv import EncodingError, bgr_to_fields, fields_to_bgr
from glory_vision.sources import SourceError, open_source
import numpy as np
import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Image

NODE = Path(__file__).parents[2] / 'glory_vision' / 'scripts' / 'tracker_node.py'
CAM = load_camera()
BALL = load_ball()
R = BALL.radius


def _image_msg(img, sec, nsec=0, encoding='bgr8'):
    msg = Image()
    msg.header.stamp.sec = sec
    msg.header.stamp.nanosec = nsec
    msg.header.frame_id = 'camera_optical_frame'
    f = bgr_to_fields(img)
    if encoding == 'rgb8':
        f['data'] = cv2.cvtColor(img, cv2.COLOR_BGR2RGB).tobytes()
    elif encoding == 'mono8':
        g = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
        f.update(data=g.tobytes(), step=g.shape[1])
    f['encoding'] = encoding
    for k, v in f.items():
        setattr(msg, k, v)
    return msg


def test_imageconv_encodings():
    img = np.random.default_rng(0).integers(0, 255, (4, 5, 3), dtype=np.uint8)
    f = bgr_to_fields(img)
    assert np.array_equal(fields_to_bgr('bgr8', 4, 5, 15, f['data']), img)
    rgb = img[:, :, ::-1].copy()
    assert np.array_equal(fields_to_bgr('rgb8', 4, 5, 15, rgb.tobytes()), img)
    bgra = np.concatenate([img, np.full((4, 5, 1), 255, np.uint8)], axis=2)
    padded = np.zeros((4, 24), np.uint8)
    padded[:, :20] = bgra.reshape(4, 20)
    assert np.array_equal(fields_to_bgr('bgra8', 4, 5, 24, padded.tobytes()), img)
    with pytest.raises(EncodingError, match='mono'):
        fields_to_bgr('mono8', 4, 5, 5, bytes(20))
    with pytest.raises(EncodingError, match='bytes'):
        fields_to_bgr('bgr8', 4, 5, 15, bytes(10))
    with pytest.raises(EncodingError, match='empty'):
        fields_to_bgr('bgr8', 0, 0, 0, b'')
    assert np.array_equal(fields_to_bgr('bgr8', 4, 5, 15, list(f['data'])), img)
    with pytest.raises(EncodingError, match='not bytes'):
        fields_to_bgr('bgr8', 4, 5, 15, 12345)


def test_sources_errors(tmp_path):
    with pytest.raises(SourceError, match='not found'):
        open_source(str(tmp_path / 'missing.mp4'))
    junk = tmp_path / 'junk.avi'
    junk.write_bytes(b'not a video at all' * 10)
    with pytest.raises(SourceError, match=r'junk.avi.*(could not be opened|no readable frame)'):
        open_source(str(junk))
    with pytest.raises(SourceError, match='no image files'):
        open_source(str(tmp_path / '*.png'))
    with pytest.raises(SourceError, match='device 97 could not be opened'):
        open_source('device:97')
    bad = tmp_path / 'frames'
    bad.mkdir()
    (bad / 'a.png').write_bytes(b'not a png')
    src = open_source(str(bad / '*.png'))
    with pytest.raises(SourceError, match='a.png'):
        src.read()


def _sender(pub, status):
    """Publish one frame and wait for its status (stamp match); resend if it got lost."""

    def send(msg):
        key = (msg.header.stamp.sec, msg.header.stamp.nanosec)
        for _ in range(5):
            pub.publish(msg)
            try:
                wait_for(
                    lambda: any(
                        (m.header.stamp.sec, m.header.stamp.nanosec) == key
                        for m in status.messages
                    ),
                    3.0,
                )
                return [
                    m
                    for m in status.messages
                    if (m.header.stamp.sec, m.header.stamp.nanosec) == key
                ][-1]
            except TimeoutError:
                continue
        raise TimeoutError(f'no status for the frame stamped {key}')

    return send


@pytest.mark.slow
def test_node_tracks_rendered_images_with_their_stamps(start_node, ros_node):
    # RELIABLE: Fast DDS from PyPI loses most 1.4 MB BEST_EFFORT samples between processes
    # here (see docs/vision.md); the node's default stays the sensor-data QoS.
    proc = start_node(
        NODE,
        params={
            'image_reliability': 'reliable',
            'diagnostics_period': 0.2,
            'publish_overlay': True,
        },
    )
    proc.wait_log('tracker ready', 30)
    qos = QoSProfile(depth=5, reliability=ReliabilityPolicy.RELIABLE)
    overlay = ros_node.collect(Image, '/glory/tracker/overlay', qos)
    diags = ros_node.collect(DiagnosticArray, '/diagnostics')
    poses = ros_node.collect(PoseStamped, '/glory/pose')
    status = ros_node.collect(TrackerStatus, '/glory/tracker/status')
    pub = ros_node.node.create_publisher(Image, '/camera/image_raw', qos)
    wait_for(lambda: overlay.subscription.get_publisher_count() > 0, 20)
    wait_for(lambda: pub.get_subscription_count() > 0, 20)
    wait_for(lambda: status.subscription.get_publisher_count() > 0, 20)
    wait_for(lambda: poses.subscription.get_publisher_count() > 0, 20)
    send = _sender(pub, status)
    rend = OverheadRenderer(CAM, BALL, RenderOptions(noise_std=3.0))
    truth = {}
    for k in range(8):
        c = np.array([0.5 + 0.02 * k, 1.5 - 0.01 * k, R])
        msg = _image_msg(rend.render(c, np.eye(3)), 100 + k, 250_000_000)
        truth[(100 + k, 250_000_000)] = c
        # one at a time, like the simulator's lockstep: wait for this frame's status
        assert send(msg).state == TrackerStatus.TRACKING
    got = poses.wait(8, 10)
    for p in got:
        key = (p.header.stamp.sec, p.header.stamp.nanosec)
        assert key in truth, f'pose stamp {key} is not an image stamp'
        assert p.header.frame_id == 'map'
        c = truth[key]
        assert abs(p.pose.position.x - c[0]) < 0.005
        assert abs(p.pose.position.y - c[1]) < 0.005
        assert p.pose.position.z == pytest.approx(R)
    assert status.messages[-1].frames_received >= 8
    ov = overlay.wait(1, 10)[-1]
    assert (ov.header.stamp.sec, ov.header.stamp.nanosec) in truth
    assert (ov.width, ov.height, ov.encoding) == (CAM.width, CAM.height, 'bgr8')

    # Bad inputs: mono8 refused (once in the log), rgb8 handled, wrong size, no ball.
    img = rend.render([0.9, 1.1, R], np.eye(3))
    assert 'mono8' in send(_image_msg(img, 200, encoding='mono8')).text
    send(_image_msg(img, 201, encoding='mono8'))
    assert send(_image_msg(img, 202, encoding='rgb8')).state == TrackerStatus.TRACKING
    wait_for(lambda: any(p.header.stamp.sec == 202 for p in poses.messages), 10)
    assert 'calibration' in send(_image_msg(np.zeros((480, 640, 3), np.uint8), 203)).text
    empty = Image()
    empty.header.stamp.sec = 207
    empty.encoding = 'bgr8'
    assert 'empty' in send(empty).text  # zero-size image: refused
    for sec, fill in ((208, 0), (209, 255)):  # black, saturated
        assert send(_image_msg(np.full_like(img, fill), sec)).state != TrackerStatus.TRACKING
    states = [send(_image_msg(rend.floor.copy(), sec)).state for sec in (204, 205, 206)]
    assert states[-1] == TrackerStatus.LOST  # the ball is gone
    assert not any(205 <= p.header.stamp.sec <= 209 for p in poses.messages)
    assert proc.alive()
    assert proc.log().count('mono8') == 1  # the refusal is logged once

    def counts():
        out = []
        for m in diags.messages:
            assert m.status[0].name == 'glory_tracker'
            out.append({kv.key: kv.value for kv in m.status[0].values})
        return out

    wait_for(lambda: any(int(v['frames_processed']) >= 12 for v in counts()), 10)
    assert int(counts()[-1]['frames_refused']) >= 3


FASTDDS_LARGE = """<?xml version="1.0" encoding="UTF-8" ?>
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor><transport_id>shm_big</transport_id><type>SHM</type>
      <segment_size>16777216</segment_size></transport_descriptor>
    <transport_descriptor><transport_id>udp_big</transport_id><type>UDPv4</type>
      <sendBufferSize>4194304</sendBufferSize><receiveBufferSize>4194304</receiveBufferSize>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="glory_large_images" is_default_profile="true">
    <rtps><userTransports><transport_id>shm_big</transport_id>
      <transport_id>udp_big</transport_id></userTransports>
      <useBuiltinTransports>false</useBuiltinTransports></rtps>
  </participant>
</profiles>
"""


PUBLISHER = """
import sys, time
import numpy as np
import rclpy
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import Image
from glory_sim.render import OverheadRenderer
from glory_vision.ball import load_ball
from glory_vision.camera import load_camera
from glory_vision.imageconv import bgr_to_fields

rclpy.init()
node = rclpy.create_node('frame_publisher')
pub = node.create_publisher(Image, '/camera/image_raw', qos_profile_sensor_data)
rend = OverheadRenderer(load_camera(), load_ball())
while pub.get_subscription_count() == 0:
    rclpy.spin_once(node, timeout_sec=0.05)
time.sleep(1.0)
for k in range(6):
    msg = Image()
    msg.header.stamp.sec = 300 + k
    for key, val in bgr_to_fields(rend.render([0.7, 1.3, 0.29], np.eye(3))).items():
        setattr(msg, key, val)
    pub.publish(msg)
    print('published', 300 + k, flush=True)
    t = time.monotonic()
    while time.monotonic() - t < 0.5:
        rclpy.spin_once(node, timeout_sec=0.05)
node.destroy_node()
rclpy.shutdown()
"""


@pytest.mark.slow
def test_node_default_sensor_data_qos_with_a_large_data_profile(start_node, ros_node, tmp_path):
    """The node's default BEST_EFFORT image subscription between two processes that load the
    Fast DDS profile of docs/vision.md: every 1.4 MB frame arrives and gets its status."""
    profile = tmp_path / 'fastdds_large.xml'
    profile.write_text(FASTDDS_LARGE)
    env = {'FASTRTPS_DEFAULT_PROFILES_FILE': str(profile)}
    status = ros_node.collect(TrackerStatus, '/glory/tracker/status')
    proc = start_node(NODE, env=env)
    proc.wait_log('tracker ready', 30)
    script = tmp_path / 'frame_publisher.py'
    script.write_text(PUBLISHER)
    sender = start_node(script, env=env)
    wait_for(lambda: not sender.alive(), 60)
    wait_for(lambda: len(status) >= 6, 10)
    assert [m.header.stamp.sec for m in status.messages] == list(range(300, 306))


@pytest.mark.slow
def test_node_reads_a_video_file(start_node, ros_node, tmp_path):
    path = tmp_path / 'clip.avi'
    writer = cv2.VideoWriter(
        str(path), cv2.VideoWriter_fourcc(*'MJPG'), 30.0, (CAM.width, CAM.height)
    )
    rend = OverheadRenderer(CAM, BALL)
    for k in range(40):
        writer.write(rend.render([0.6 + 0.005 * k, 1.0, R], np.eye(3)))
    writer.release()
    poses = ros_node.collect(PoseStamped, '/glory/pose')
    proc = start_node(NODE, params={'source': str(path), 'source_rate': 10.0})
    proc.wait_log('tracker ready', 30)
    got = poses.wait(3, 30)
    assert abs(got[0].pose.position.y - 1.0) < 0.01
    wait_for(lambda: not proc.alive(), 30)  # exits at the end of the file
    assert proc.popen.returncode == 0


@pytest.mark.slow
def test_node_missing_or_unreadable_video_file_exits_with_an_error(start_node, tmp_path):
    proc = start_node(NODE, params={'source': str(tmp_path / 'nope.mp4')})
    junk = tmp_path / 'junk.avi'
    junk.write_bytes(b'this is not a video' * 50)
    # another node name: two trackers of one name on a domain refuse each other (issue 24)
    proc2 = start_node(NODE, params={'source': str(junk)}, ros_args=['-r', '__node:=tracker_b'])
    wait_for(lambda: not proc.alive() and not proc2.alive(), 30)
    assert proc.popen.returncode == 2
    assert 'nope.mp4' in proc.log() and 'not found' in proc.log()
    assert proc2.popen.returncode == 2
    log2 = proc2.log()
    assert 'junk.avi' in log2
    assert 'could not be opened' in log2 or 'no readable frame' in log2


@pytest.mark.slow
def test_node_drops_stale_frames_and_accounts_for_every_frame(start_node, ros_node):
    """Frames arriving faster than they are processed: the newest is processed, the older
    ones are counted as dropped; processed + dropped = received."""
    proc = start_node(NODE, params={'image_reliability': 'reliable'})
    proc.wait_log('tracker ready', 30)
    status = ros_node.collect(TrackerStatus, '/glory/tracker/status')
    qos = QoSProfile(depth=30, reliability=ReliabilityPolicy.RELIABLE)
    pub = ros_node.node.create_publisher(Image, '/camera/image_raw', qos)
    wait_for(lambda: pub.get_subscription_count() > 0, 20)
    wait_for(lambda: status.subscription.get_publisher_count() > 0, 20)
    img = OverheadRenderer(CAM, BALL).render([0.8, 1.2, R], np.eye(3))
    msgs = [_image_msg(img, 500 + k) for k in range(20)]
    for m in msgs:
        pub.publish(m)

    # The newest frame is always processed; DDS may drop some older ones on the way (the
    # reader's history is 5 deep), the node drops those its worker could not take in time.
    wait_for(lambda: status.messages and status.messages[-1].header.stamp.sec == 519, 30)
    time.sleep(0.5)
    last = status.messages[-1]
    assert len(status) + last.frames_dropped == last.frames_received
    st = status.messages
    stamps = [m.header.stamp.sec for m in st]
    assert stamps == sorted(stamps) and stamps[-1] == 519  # newest first, never older
    proc.signal(2)  # SIGINT: clean exit
    wait_for(lambda: not proc.alive(), 15)
    assert proc.popen.returncode == 0


@pytest.mark.slow
def test_node_honours_use_sim_time(start_node, ros_node):
    """With use_sim_time the latency is measured on /clock: sim time 0.5 s after the stamp."""
    from rosgraph_msgs.msg import Clock

    proc = start_node(NODE, params={'image_reliability': 'reliable', 'use_sim_time': True})
    proc.wait_log('tracker ready', 30)
    status = ros_node.collect(TrackerStatus, '/glory/tracker/status')
    clock = ros_node.node.create_publisher(Clock, '/clock', 10)
    qos = QoSProfile(depth=5, reliability=ReliabilityPolicy.RELIABLE)
    pub = ros_node.node.create_publisher(Image, '/camera/image_raw', qos)
    wait_for(lambda: pub.get_subscription_count() > 0 and clock.get_subscription_count() > 0, 20)
    wait_for(lambda: status.subscription.get_publisher_count() > 0, 20)
    msg = Clock()
    msg.clock.sec, msg.clock.nanosec = 1000, 500_000_000
    for _ in range(5):
        clock.publish(msg)
        time.sleep(0.1)
    send = _sender(pub, status)
    img = OverheadRenderer(CAM, BALL).render([0.8, 1.2, R], np.eye(3))
    st = send(_image_msg(img, 1000))
    assert st.state == TrackerStatus.TRACKING
    assert abs(st.latency - 0.5) < 0.05
