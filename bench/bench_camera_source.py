#!/usr/bin/env python3
"""The real-camera path: the tracker node reading a video file through OpenCV.

A USB camera and a video file take the same code path in the tracker (its ``source``
parameter, glory_vision/sources.py). This renders a clip of the ball rolling across the
field with the simulator's camera, encodes it as MJPG (what USB cameras deliver), runs
``tracker_node.py source:=clip.avi`` as a real process and prints the frame rate it kept,
its latency (capture to pose, from TrackerStatus.latency) and the position error against
the rendered ground truth.

    .venv/bin/python bench/bench_camera_source.py [--frames 300] [--rate 30]
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import subprocess
import sys
import tempfile
import time

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]

from geometry_msgs.msg import PoseStamped  # noqa: E402
from glory_msgs.msg import TrackerStatus  # noqa: E402
from glory_sim.render import OverheadRenderer  # noqa: E402
from glory_testing import RosNode, domain_for_bench, wait_for  # noqa: E402
from glory_vision.ball import load_ball  # noqa: E402
from glory_vision.camera import load_camera  # noqa: E402

TRACKER = ROOT / 'glory_ws/src/glory_vision/scripts/tracker_node.py'


def make_clip(path: Path, frames: int, fps: float) -> np.ndarray:
    """Render the ball rolling from (0, 0) to (1.6, 2.4) m; returns the true centres."""
    camera, ball = load_camera(), load_ball()
    renderer = OverheadRenderer(camera, ball)
    writer = cv2.VideoWriter(
        str(path), cv2.VideoWriter_fourcc(*'MJPG'), fps, (camera.width, camera.height)
    )
    truth = np.zeros((frames, 2))
    for k in range(frames):
        s = k / max(frames - 1, 1)
        x, y = 1.6 * s, 2.4 * s
        angle = np.hypot(x, y) / ball.radius  # rolling without slip about the normal axis
        axis = np.array([-2.4, 1.6, 0.0]) / np.hypot(2.4, 1.6)
        rot, _ = cv2.Rodrigues(axis * angle)
        writer.write(renderer.render([x, y, ball.radius], rot))
        truth[k] = x, y
    writer.release()
    return truth


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[1])
    ap.add_argument('--frames', type=int, default=300)
    ap.add_argument('--rate', type=float, default=30.0, help='source_rate of the tracker')
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        clip = Path(tmp) / 'clip.avi'
        truth = make_clip(clip, args.frames, 30.0)
        domain, lease = domain_for_bench()
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain), PYTHONUNBUFFERED='1')
        ros = RosNode(domain, 'bench_camera_source')
        poses = ros.collect(PoseStamped, '/glory/pose')
        status = ros.collect(TrackerStatus, '/glory/tracker/status')
        cmd = [sys.executable, str(TRACKER), '--ros-args', '-p', f'source:={clip}']
        cmd += ['-p', f'source_rate:={args.rate}']
        log = open(Path(tmp) / 'tracker.log', 'wb')
        proc = subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT)
        try:
            wait_for(lambda: len(status) > 0, 60)
            t0 = time.monotonic()
            proc.wait(timeout=120 + args.frames / max(args.rate, 1.0))
            wall = time.monotonic() - t0
        finally:
            if proc.poll() is None:
                proc.kill()
            ros.close()
            if lease is not None:
                lease.release()
        got = poses.messages
        st = status.messages
        lat = np.array([m.latency for m in st]) * 1e3
        n = len(got)
        # Poses come in frame order; frames read before this reader matched are missing at
        # the start, so align by the offset that fits best.
        xy = np.array([[m.pose.position.x, m.pose.position.y] for m in got]).reshape(-1, 2)
        err = np.array([np.inf])
        for offset in range(0, max(args.frames - n, 0) + 1):
            e = np.hypot(*(xy - truth[offset : offset + n]).T)
            if n and np.sqrt(np.mean(e**2)) < np.sqrt(np.mean(err**2)):
                err = e
        err = np.array(err) * 1e3
        print(f'video file source (MJPG 800x600, {args.frames} frames, source_rate {args.rate}):')
        print(f'  poses published      {n} of {args.frames}, statuses {len(st)}')
        print(f'  frame rate kept      {len(st) / wall:.1f} frames/s over {wall:.1f} s')
        if len(lat):
            print(
                f'  latency (read->pose) median {np.median(lat):.2f} ms, '
                f'p95 {np.percentile(lat, 95):.2f} ms'
            )
        if n and np.isfinite(err).all():
            print(
                f'  position error       RMS {np.sqrt(np.mean(err**2)):.2f} mm, '
                f'max {err.max():.2f} mm (MJPG artefacts included)'
            )
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
