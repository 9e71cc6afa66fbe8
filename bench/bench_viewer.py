#!/usr/bin/env python3
"""The Foxglove viewer: CPU, frame latency, the graph's rates with it on/off, video export.

Runs the real-time simulated graph (simulator + rendered 800x600 camera at 30 Hz, tracker,
planner, markers; the ``sim`` profile's nodes) as processes on a private ROS domain, first
without the viewer, then with it and one protocol client (glory_testing.foxglove_client, subscribed
to the camera, scene, transforms and planner status), and prints:
- the viewer's CPU [% of one core] over the window (/proc utime + stime; goal <= 10 %);
- latency of a camera frame: stamp -> JPEG handed to the server (the viewer's own figure, on
  its clock), and the frame's arrival at a ROS subscriber -> its JPEG's arrival at the
  WebSocket client (both wall clock, this process): median and p95 [ms];
- the rates of /camera/image_raw, /glory/tracker/status, /glory/planner/status [Hz] with the
  viewer off and on, and what the client received;
- mission video export speed [frames/s] on a bag of rendered 800x600 frames.
``--synthetic``: instead of the graph, this process feeds the viewer at full rate (issue 24
Sec. 2: "the viewer at full camera rate with one client <= 10 % of a core"): a rendered
800x600 frame (glory_sim's renderer, the ball at (1.0, 2.0)) at 30 Hz with a pose each,
/glory/weights and /glory/sim/odom at 100 Hz, /glory/planner/status at 10 Hz; prints the
viewer's CPU with one client and what it sent, independent of how fast a loaded machine runs
the real graph. ``--synthetic --arena N``: the same for an arena's viewer of N robots
(``arena_robots``): every robot's pose, weights, odometry and status at those rates on
``/robotK/...``, the client subscribed to robot1's status.
Usage: .venv/bin/python bench/bench_viewer.py [--seconds 20] [--video-frames 90] [--synthetic
[--arena N]]
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import random
import re
import subprocess
import sys
import tempfile
import threading
import time

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / 'glory_ws' / 'src'

TICK = os.sysconf('SC_CLK_TCK')


def _cpu_s(pid: int) -> float:
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICK


def _start(script: Path, params: dict, env: dict, log: Path) -> subprocess.Popen:
    args = [sys.executable, str(script), '--ros-args']
    for k, v in params.items():
        args += ['-p', f'{k}:={str(v).lower() if isinstance(v, bool) else v}']
    return subprocess.Popen(
        args, env=env, stdout=open(log, 'wb'), stderr=subprocess.STDOUT, start_new_session=True
    )


def _graph(env: dict, tmp: Path) -> list[subprocess.Popen]:
    st = {'use_sim_time': True}
    return [
        _start(SRC / 'glory_sim/scripts/sim_node.py', {}, env, tmp / 'sim.log'),
        _start(SRC / 'glory_vision/scripts/tracker_node.py', st, env, tmp / 'tracker.log'),
        _start(SRC / 'glory_planner/scripts/planner_node.py', st, env, tmp / 'planner.log'),
        _start(SRC / 'glory_bringup/scripts/markers_node.py', st, env, tmp / 'markers.log'),
    ]


class Rates:
    """Counts messages on the graph's topics (raw) and records camera arrival times."""

    def __init__(self, node) -> None:
        from glory_msgs.msg import PlannerStatus, TrackerStatus
        from rclpy.qos import qos_profile_sensor_data
        from rclpy.serialization import deserialize_message
        from sensor_msgs.msg import Image

        self.counts = {
            '/camera/image_raw': 0,
            '/glory/tracker/status': 0,
            '/glory/planner/status': 0,
        }
        self.arrival: dict[int, float] = {}  # camera stamp ns -> wall arrival
        self._lock = threading.Lock()

        def image(raw):
            msg = deserialize_message(raw, Image)
            ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            with self._lock:
                self.counts['/camera/image_raw'] += 1
                self.arrival[ns] = time.monotonic()

        def count(topic):
            def cb(_raw):
                with self._lock:
                    self.counts[topic] += 1

            return cb

        node.create_subscription(
            Image, '/camera/image_raw', image, qos_profile_sensor_data, raw=True
        )
        node.create_subscription(
            TrackerStatus, '/glory/tracker/status', count('/glory/tracker/status'), 10, raw=True
        )
        node.create_subscription(
            PlannerStatus, '/glory/planner/status', count('/glory/planner/status'), 10, raw=True
        )

    def window(self, seconds: float) -> dict[str, float]:
        with self._lock:
            c0 = dict(self.counts)
        time.sleep(seconds)
        with self._lock:
            return {k: (self.counts[k] - c0[k]) / seconds for k in c0}


def _pct(values, q):
    import numpy as np

    return float(np.percentile(values, q)) if len(values) else float('nan')


def bench_graph(seconds: float) -> None:
    from diagnostic_msgs.msg import DiagnosticArray
    from glory_testing.foxglove_client import FoxgloveClient
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    domain = int(os.environ.get('ROS_DOMAIN_ID') or random.randint(150, 229))
    env = dict(
        os.environ,
        ROS_DOMAIN_ID=str(domain),
        ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
        PYTHONUNBUFFERED='1',
    )
    os.environ.update(ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    tmp = Path(tempfile.mkdtemp(prefix='bench_viewer_'))
    rclpy.init()
    node = rclpy.create_node('bench_viewer')
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    spin = threading.Thread(target=lambda: ex.spin(), daemon=True)
    spin.start()
    rates = Rates(node)
    diag: dict[str, str] = {}

    def on_diag(msg):
        for st in msg.status:
            if st.name == 'glory_viewer':
                diag.update({kv.key: kv.value for kv in st.values})

    node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 50)
    procs = _graph(env, tmp)
    viewer = None
    try:
        deadline = time.monotonic() + 180
        while rates.counts['/glory/tracker/status'] < 30 and time.monotonic() < deadline:
            time.sleep(0.2)
        from geometry_msgs.msg import PoseStamped

        goal_pub = node.create_publisher(PoseStamped, '/goal_pose', 10)
        while goal_pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            time.sleep(0.1)
        goal = PoseStamped()
        goal.header.frame_id = 'map'
        goal.pose.position.x, goal.pose.position.y = 1.6, 2.4
        goal_pub.publish(goal)
        time.sleep(2.0)
        off = rates.window(seconds)
        viewer = _start(
            SRC / 'glory_bringup/scripts/viewer_node.py',
            {'use_sim_time': True, 'port': 0},
            env,
            tmp / 'viewer.log',
        )
        url = None
        while url is None and time.monotonic() < deadline + 60:
            m = re.search(r'viewer ready: (ws://[0-9.]+:\d+)', (tmp / 'viewer.log').read_text())
            url = m.group(1) if m else None
            time.sleep(0.2)
        c = FoxgloveClient(url)
        topics = ['/camera/image_jpeg', '/scene', '/tf', '/glory/planner/status']
        while not all(c.channel(t) for t in topics):
            time.sleep(0.1)
        subs = {t: c.subscribe(t) for t in topics}
        time.sleep(3.0)  # settle: first frames, JIT-free steady state
        n0 = {t: len(c.messages(s)) for t, s in subs.items()}
        cpu0, t0 = _cpu_s(viewer.pid), time.monotonic()
        on = rates.window(seconds)
        cpu = (_cpu_s(viewer.pid) - cpu0) / (time.monotonic() - t0) * 100.0
        got = {t: (len(c.messages(s)) - n0[t]) / seconds for t, s in subs.items()}
        # Client-side latency: ROS arrival of a frame -> arrival of its JPEG at the client.
        lat = []
        with rates._lock:
            arrival = dict(rates.arrival)
        for ts, _payload, wall in c.messages(subs['/camera/image_jpeg']):
            if ts in arrival:
                lat.append((wall - arrival[ts]) * 1e3)
        time.sleep(1.5)  # one more diagnostics period
        print(f'machine load average: {os.getloadavg()[0]:.1f} (2 cores shared)')
        print(f'viewer CPU with one client: {cpu:.1f} % of one core (goal <= 10 %)')
        print(
            f'latency stamp -> JPEG out (viewer clock): median '
            f'{float(diag.get("latency_median_s", "nan")) * 1e3:.1f} ms, p95 '
            f'{float(diag.get("latency_p95_s", "nan")) * 1e3:.1f} ms'
        )
        print(
            f'latency ROS arrival -> client arrival (wall, {len(lat)} frames): median '
            f'{_pct(lat, 50):.1f} ms, p95 {_pct(lat, 95):.1f} ms'
        )
        print('graph rates [Hz]        viewer off   viewer on')
        for k in off:
            print(f'  {k:<22} {off[k]:9.1f}   {on[k]:9.1f}')
        print('client received [Hz]: ' + ', '.join(f'{t} {v:.1f}' for t, v in got.items()))
        print(
            f'viewer counts: sent {diag.get("frames_sent")}, skipped (rate) '
            f'{diag.get("skipped_rate")}, received {diag.get("frames_received")}'
        )
        c.close()
    finally:
        for p in ([viewer] if viewer else []) + procs:
            try:
                os.killpg(p.pid, 2)
            except ProcessLookupError:
                pass
        for p in ([viewer] if viewer else []) + procs:
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, 9)
        ex.shutdown()
        rclpy.try_shutdown()


class FullRateFeed:
    """The viewer's inputs at full rate, published from this process (--synthetic); per robot
    of ``robots`` in its namespace (an arena), or at the root (``robots`` ('',))."""

    def __init__(self, node, robots: tuple[str, ...] = ('',)) -> None:
        from geometry_msgs.msg import PoseStamped
        from glory_msgs.msg import PlannerStatus, WeightState
        from glory_sim.render import OverheadRenderer
        from glory_vision.camera import load_camera
        from glory_vision.imageconv import bgr_to_fields
        from nav_msgs.msg import Odometry
        import numpy as np
        from rclpy.qos import qos_profile_sensor_data
        from sensor_msgs.msg import Image

        frame = OverheadRenderer(load_camera()).render(np.array([1.0, 2.0, 0.29]), np.eye(3))
        self.image = Image(**bgr_to_fields(frame))
        self.image.header.frame_id = 'camera_optical_frame'
        self.pose, self.weights, self.odom = PoseStamped(), WeightState(), Odometry()
        self.pose.header.frame_id = 'map'
        self.pose.pose.position.x, self.pose.pose.position.y = 1.0, 2.0
        self.pose.pose.position.z, self.pose.pose.orientation.w = 0.29, 1.0
        self.weights.position = [0.1, 0.1, 0.1, 0.1]
        self.weights.steps = [300, 300, 300, 300]
        self.odom.pose.pose.position.x, self.odom.pose.pose.position.y = 1.0, 2.0
        self.odom.pose.pose.orientation.w = 1.0
        self.status = PlannerStatus()
        reliable = 10
        self.image_pub = node.create_publisher(Image, '/camera/image_raw', qos_profile_sensor_data)
        self.pubs = [
            {
                'pose': node.create_publisher(PoseStamped, f'{ns}/glory/pose', reliable),
                'weights': node.create_publisher(WeightState, f'{ns}/glory/weights', reliable),
                'odom': node.create_publisher(Odometry, f'{ns}/glory/sim/odom', reliable),
                'status': node.create_publisher(PlannerStatus, f'{ns}/glory/planner/status', 10),
            }
            for ns in (f'/{r}' if r else '' for r in robots)
        ]
        self.node = node
        self.sent = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        k, t0 = 0, time.monotonic()
        while not self._stop.is_set():
            stamp = self.node.get_clock().now().to_msg()
            self.weights.header.stamp = self.odom.header.stamp = stamp
            self.image.header.stamp = self.pose.header.stamp = stamp
            frame = k % 10 in (0, 3, 7)  # 30 Hz
            for pubs in self.pubs:
                pubs['weights'].publish(self.weights)
                pubs['odom'].publish(self.odom)
                if k % 10 == 0:
                    pubs['status'].publish(self.status)
                if frame:
                    pubs['pose'].publish(self.pose)
            if frame:
                self.image_pub.publish(self.image)
                self.sent += 1
            k += 1
            self._stop.wait(max(0.0, t0 + k * 0.01 - time.monotonic()))

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(2.0)


def bench_synthetic(seconds: float, arena: int = 0) -> None:
    """The viewer fed at full rate from this process, one client (module docstring); ``arena``
    robots (0: the one-robot viewer)."""
    from diagnostic_msgs.msg import DiagnosticArray
    from glory_testing.foxglove_client import FoxgloveClient
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    domain = int(os.environ.get('ROS_DOMAIN_ID') or random.randint(150, 229))
    env = dict(
        os.environ,
        ROS_DOMAIN_ID=str(domain),
        ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
        PYTHONUNBUFFERED='1',
    )
    os.environ.update(ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    tmp = Path(tempfile.mkdtemp(prefix='bench_viewer_'))
    rclpy.init()
    node = rclpy.create_node('bench_viewer_feed')
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    threading.Thread(target=lambda: ex.spin(), daemon=True).start()
    diag: dict[str, str] = {}

    def on_diag(msg):
        for st in msg.status:
            if st.name == 'glory_viewer':
                diag.update({kv.key: kv.value for kv in st.values})

    node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 50)
    robots = tuple(f'robot{k}' for k in range(1, arena + 1))
    feed = FullRateFeed(node, robots or ('',))
    params = {'port': 0, **({'arena_robots': list(robots)} if robots else {})}
    viewer = _start(SRC / 'glory_bringup/scripts/viewer_node.py', params, env, tmp / 'viewer.log')
    try:
        url, deadline = None, time.monotonic() + 120
        while url is None and time.monotonic() < deadline:
            m = re.search(r'viewer ready: (ws://[0-9.]+:\d+)', (tmp / 'viewer.log').read_text())
            url = m.group(1) if m else None
            time.sleep(0.2)
        c = FoxgloveClient(url)
        status = f'/{robots[0]}/glory/planner/status' if robots else '/glory/planner/status'
        topics = ['/camera/image_jpeg', '/scene', '/tf', status]
        while not all(c.channel(t) for t in topics):
            time.sleep(0.1)
        subs = {t: c.subscribe(t) for t in topics}
        time.sleep(3.0)
        n0 = {t: len(c.messages(s)) for t, s in subs.items()}
        cpu0, t0, fed0 = _cpu_s(viewer.pid), time.monotonic(), feed.sent
        time.sleep(seconds)
        dt = time.monotonic() - t0
        cpu = (_cpu_s(viewer.pid) - cpu0) / dt * 100.0
        got = {t: (len(c.messages(s)) - n0[t]) / dt for t, s in subs.items()}
        print(f'machine load average: {os.getloadavg()[0]:.1f} (2 cores shared)')
        print(
            f'synthetic full rate: camera {(feed.sent - fed0) / dt:.1f} Hz fed (800x600 '
            f'rendered), weights and odom 100 Hz, {len(robots) or "one"} robot(s)'
        )
        print(f'viewer CPU with one client: {cpu:.1f} % of one core (goal <= 10 %)')
        print('client received [Hz]: ' + ', '.join(f'{t} {v:.1f}' for t, v in got.items()))
        print(
            f'viewer counts: sent {diag.get("frames_sent")}, received '
            f'{diag.get("frames_received")}, skipped (rate) {diag.get("skipped_rate")}'
        )
        c.close()
    finally:
        feed.stop()
        try:
            os.killpg(viewer.pid, 2)
            viewer.wait(10)
        except (ProcessLookupError, subprocess.TimeoutExpired):
            os.killpg(viewer.pid, 9)
        ex.shutdown()
        rclpy.try_shutdown()


def bench_video(frames: int) -> None:
    from glory_bringup.video import write_mission_video
    import test_video as tv

    tmp = Path(tempfile.mkdtemp(prefix='bench_video_'))
    tv.SECONDS = frames / tv.FPS
    tv._write_bag(tmp / 'bag')
    for suffix in ('.mp4', '.webm'):
        res = write_mission_video(tmp / 'bag', tmp / f'mission{suffix}')
        size = (tmp / f'mission{suffix}').stat().st_size / 1e6
        print(
            f'video export {res["codec"]}: {res["frames"]} frames 800x600 in '
            f'{res["frames"] / res["export_fps"]:.1f} s = {res["export_fps"]:.1f} frames/s '
            f'({size:.1f} MB, PNG frames decoded from the bag included)'
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--seconds', type=float, default=20.0)
    ap.add_argument('--video-frames', type=int, default=90)
    ap.add_argument('--skip-graph', action='store_true')
    ap.add_argument('--synthetic', action='store_true', help='feed the viewer at full rate')
    ap.add_argument(
        '--arena', type=int, default=0, choices=range(5), help='--synthetic: N arena robots'
    )
    args = ap.parse_args()
    if args.synthetic:
        bench_synthetic(args.seconds, args.arena)
        return
    if not args.skip_graph:
        bench_graph(args.seconds)
    bench_video(args.video_frames)


if __name__ == '__main__':
    main()
