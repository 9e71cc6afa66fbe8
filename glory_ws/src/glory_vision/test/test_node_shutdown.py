"""SIGINT stops the tracker cleanly, every time, while its worker thread is publishing
(issue 13 §4: ``Failed to publish: publisher's context is invalid`` was seen 3 times in 14).
Five runs here; bench/bench_shutdown.py does many (20 of 20 clean when it was written)."""

from __future__ import annotations

from pathlib import Path
import threading

import cv2
from glory_msgs.msg import TrackerStatus
from glory_testing import wait_for
from glory_vision.ball import load_ball
from glory_vision.camera import load_camera
from glory_vision.imageconv import bgr_to_fields
import numpy as np
import pytest
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import Image

pytestmark = pytest.mark.slow

NODE = Path(__file__).resolve().parents[1] / 'scripts' / 'tracker_node.py'
RUNS = 5
BAD = ('Traceback', 'Failed to publish', 'context is invalid', '[ERROR]', 'Exception')


def _frame_msg() -> Image:
    cam, ball = load_camera(), load_ball()
    frame = np.full((cam.height, cam.width, 3), 90, np.uint8)
    u, v = cam.project(np.array([[0.8, 1.2, ball.radius]]))[0]
    cv2.circle(frame, (int(u), int(v)), 54, ball.shell_bgr, -1, cv2.LINE_AA)
    msg = Image()
    for key, val in bgr_to_fields(frame).items():
        setattr(msg, key, val)
    return msg


def test_sigint_while_publishing_is_clean_every_time(start_node, ros_node):
    pub = ros_node.node.create_publisher(Image, 'camera/image_raw', qos_profile_sensor_data)
    status = ros_node.collect(TrackerStatus, '/glory/tracker/status')
    msg = _frame_msg()
    stop = threading.Event()

    def feed() -> None:  # frames at about 200 Hz: the worker is always busy when SIGINT comes
        k = 0
        while not stop.wait(0.005):
            k += 1
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(k, 200)
            msg.header.stamp.nanosec *= 5_000_000
            pub.publish(msg)

    feeder = threading.Thread(target=feed, daemon=True)
    feeder.start()
    try:
        for run in range(RUNS):
            status.clear()
            # the overlay too: each frame publishes a pose, a status and a 1.4 MB image
            proc = start_node(NODE, name=f'tracker{run}', params={'publish_overlay': True})
            proc.wait_log('tracker ready', 60)
            wait_for(lambda: len(status) >= 5, 60)  # the worker is processing and publishing
            proc.assert_clean_sigint(BAD)
    finally:
        stop.set()
        feeder.join(2.0)
