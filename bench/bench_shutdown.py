#!/usr/bin/env python3
"""SIGINT benchmark (issue 13 §4): the simulator and the tracker stopped while they work.

Each run starts the node (on ROS_DOMAIN_ID when set, else a domain leased from
glory_testing; the runs are one after the other), waits until it
works (the simulator stepping, in real time and in lockstep by turns; the tracker processing
frames fed at ~200 Hz and publishing its overlay), sends SIGINT and checks the exit: code 0
and none of ``Traceback``, ``Failed to publish``, ``context is invalid``, ``[ERROR]``,
``Exception`` in the log. Prints per node the clean runs of N and the time from SIGINT to the
exit. The tests (glory_sim/test/test_sim_node.py, glory_vision/test/test_node_shutdown.py) do
a few runs; this is the many-run figure (the race it guards was seen 3 times in 14).

Usage: bench/bench_shutdown.py [--runs 20] [--node sim|tracker|both]
"""

from __future__ import annotations

import argparse
from pathlib import Path
import signal
import statistics
import tempfile
import threading
import time

import cv2
from glory_msgs.msg import TrackerStatus
from glory_testing import RosNode, domain_for_bench, launch, node_env, script_path, wait_for
from glory_vision.ball import load_ball
from glory_vision.camera import load_camera
from glory_vision.imageconv import bgr_to_fields
import numpy as np
from rclpy.qos import qos_profile_sensor_data
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image

BAD = ('Traceback', 'Failed to publish', 'context is invalid', '[ERROR]', 'Exception')


def _frame_msg() -> Image:
    cam, ball = load_camera(), load_ball()
    frame = np.full((cam.height, cam.width, 3), 90, np.uint8)
    u, v = cam.project(np.array([[0.8, 1.2, ball.radius]]))[0]
    cv2.circle(frame, (int(u), int(v)), 54, ball.shell_bgr, -1, cv2.LINE_AA)
    return Image(**bgr_to_fields(frame))


def _one_run(node: str, run: int, tmp: Path) -> tuple[bool, float, str]:
    """(clean, seconds from SIGINT to the exit, why not clean) of one start and SIGINT."""
    domain, lease = domain_for_bench()
    ros = RosNode(domain, name='bench_shutdown')
    stop = threading.Event()
    feeder = None
    proc = None
    try:
        env = node_env(domain, tmp / f'home{run}')
        log = tmp / f'{node}{run}.log'
        if node == 'sim':
            clock = ros.collect(Clock, '/clock', 10)
            params = {'lockstep': run % 2 == 1, 'startup_delay': 0.0, 'real_time_factor': 4.0}
            proc = launch(
                script_path('glory_sim', 'sim_node.py'), env=env, log_path=log, params=params
            )
            proc.wait_log('simulator ready', 60)
            stamp = lambda m: m.clock.sec + m.clock.nanosec * 1e-9  # noqa: E731
            wait_for(lambda: clock.messages and stamp(clock.messages[-1]) > 0.1, 60)
        else:
            status = ros.collect(TrackerStatus, '/glory/tracker/status')
            pub = ros.node.create_publisher(Image, 'camera/image_raw', qos_profile_sensor_data)
            msg = _frame_msg()

            def feed() -> None:
                k = 0
                while not stop.wait(0.005):
                    k += 1
                    msg.header.stamp.sec, ns = divmod(k, 200)
                    msg.header.stamp.nanosec = ns * 5_000_000
                    pub.publish(msg)

            feeder = threading.Thread(target=feed, daemon=True)
            feeder.start()
            proc = launch(
                script_path('glory_vision', 'tracker_node.py'),
                env=env,
                log_path=log,
                params={'publish_overlay': True},
            )
            proc.wait_log('tracker ready', 60)
            wait_for(lambda: len(status) >= 5, 60)
        t0 = time.monotonic()
        proc.signal(signal.SIGINT)
        wait_for(lambda: not proc.alive(), 30)
        dt = time.monotonic() - t0
        text = proc.log()
        bad = [b for b in BAD if b in text]
        code = proc.popen.returncode
        why = '' if code == 0 and not bad else f'exit {code}, {bad}: {text[-300:]!r}'
        return not why, dt, why
    finally:
        stop.set()
        if feeder is not None:
            feeder.join(2.0)
        if proc is not None:
            proc.stop()
        ros.close()
        if lease is not None:
            lease.release()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--runs', type=int, default=20)
    ap.add_argument('--node', choices=('sim', 'tracker', 'both'), default='both')
    args = ap.parse_args()
    nodes = ['sim', 'tracker'] if args.node == 'both' else [args.node]
    with tempfile.TemporaryDirectory(prefix='bench_shutdown_') as d:
        for node in nodes:
            results = [_one_run(node, i, Path(d)) for i in range(args.runs)]
            clean = sum(ok for ok, _, _ in results)
            times = [dt for _, dt, _ in results]
            print(
                f'{node}: clean {clean} of {args.runs}; SIGINT to exit median '
                f'{statistics.median(times):.2f} s, max {max(times):.2f} s'
            )
            for i, (ok, _, why) in enumerate(results):
                if not ok:
                    print(f'  run {i}: {why}')


if __name__ == '__main__':
    main()
