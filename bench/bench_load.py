#!/usr/bin/env python3
"""The graph's figures on a loaded base station (issue 24 Sec. 2): busy processes beside it.

Starts ``--busy`` processes that spin on the CPU (glory_testing.load.BusyLoad: a browser, a
compiler; default 4 on this 2-core machine), then ``bringup.py PROFILE`` (default ``sim``,
with the profile's scheduling classes), sends the paper's Sec. 6.2 goal (1.6, 2.4) and waits
until the planner says REACHED (then 2 s more), ``--runs`` times, each on a fresh graph. Per
run it prints, from DDS source timestamps (the writers' clocks, so a late callback in this
process does not count):

- command period jitter: |period - 10 ms| of /glory/motor_cmd as the planner wrote them,
  p50 / p99 / max [ms], and the periods over 20 ms (a step late by a whole period);
- pose latency: /glory/pose written by the tracker minus /camera/camera_info of the same
  image written by the simulator (right after the image), p50 / p99 / max [ms];
- the mission's final error: ground truth (/glory/sim/odom) to the goal, 2 s after REACHED
  [cm] (target <= 1 cm), and the mission time (goal sent to REACHED) [s];
- the simulator's stale (dropped) commands during the run;

then the load: the machine's 1-min load average before the busy processes started (the
background, other users), at the end, and the CPU the busy processes got [cores]. With
``--busy 0`` the same figures idle. The stop targets under load are measured with the stop
physics (issue 24 Sec. 1), not here; respawn under load is ``bench_respawn.py --busy 4``.

Usage: .venv/bin/python bench/bench_load.py [--busy 4] [--runs 1] [--profile sim]
       [--timeout 120] [-- more bringup.py arguments]
Anything it starts is on ROS_DOMAIN_ID from the environment (else a random one), localhost.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import random
import signal
import struct
import subprocess
import sys
import threading
import time

from glory_testing import wait_for
from glory_testing.load import BusyLoad
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
BRINGUP = ROOT / 'glory_ws/src/glory_bringup/scripts/bringup.py'
GOAL = (1.6, 2.4)
STEP_S = 0.01


def header_stamp_ns(raw: bytes) -> int:
    """The header stamp [ns] of a serialized message whose first field is a std_msgs/Header."""
    end = '<' if raw[1] == 1 else '>'
    sec, nsec = struct.unpack_from(end + 'iI', raw, 4)
    return sec * 1_000_000_000 + nsec


class Recorder:
    """The topics the figures come from, with the DDS timestamps of each message."""

    def __init__(self, node) -> None:
        from geometry_msgs.msg import PoseStamped
        from glory_msgs.msg import MotorCommand, PlannerStatus
        from nav_msgs.msg import Odometry
        from rclpy.qos import qos_profile_sensor_data
        from sensor_msgs.msg import CameraInfo

        self.lock = threading.Lock()
        self.cmd_src: list[int] = []
        self.info_src: dict[int, int] = {}  # image stamp -> source timestamp
        self.pose_src: list[tuple[int, int]] = []  # (image stamp, source timestamp)
        self.odom = None
        self.status = None
        self.recording = False

        def cmd(_raw, info):
            if self.recording:
                with self.lock:
                    self.cmd_src.append(info['source_timestamp'])

        def camera_info(raw, info):
            if self.recording:
                with self.lock:
                    self.info_src[header_stamp_ns(raw)] = info['source_timestamp']

        def pose(raw, info):
            if self.recording:
                with self.lock:
                    self.pose_src.append((header_stamp_ns(raw), info['source_timestamp']))

        def odom(msg):
            self.odom = msg

        def status(msg):
            self.status = msg

        node.create_subscription(MotorCommand, '/glory/motor_cmd', cmd, 1000, raw=True)
        node.create_subscription(
            CameraInfo, '/camera/camera_info', camera_info, qos_profile_sensor_data, raw=True
        )
        node.create_subscription(PoseStamped, '/glory/pose', pose, 100, raw=True)
        node.create_subscription(Odometry, '/glory/sim/odom', odom, 10)
        node.create_subscription(PlannerStatus, '/glory/planner/status', status, 10)

    def figures(self) -> dict[str, float]:
        with self.lock:
            cmd = np.diff(np.array(self.cmd_src, dtype=np.int64)) * 1e-6  # ms
            lat = [
                (src - self.info_src[st]) * 1e-6
                for st, src in self.pose_src
                if st in self.info_src
            ]
        jitter = np.abs(cmd - STEP_S * 1e3)
        out = {'commands': float(len(cmd) + 1), 'poses': float(len(lat))}
        for name, values in (('jitter', jitter), ('latency', np.array(lat))):
            for q in (50, 99):
                out[f'{name}_p{q}'] = float(np.percentile(values, q)) if len(values) else np.nan
            out[f'{name}_max'] = float(values.max()) if len(values) else np.nan
        out['late_periods'] = float(np.sum(cmd > 2 * STEP_S * 1e3))
        return out


def run_once(args, env: dict[str, str], log_path: Path) -> dict[str, float]:
    """One graph, one Sec. 6.2 mission; the figures (module docstring)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    cmd = [sys.executable, str(BRINGUP), args.profile, *args.runner_args]
    log = log_path.open('w')
    runner = subprocess.Popen(
        cmd, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True
    )
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('bench_load', context=context)
    rec = Recorder(node)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    spinning = threading.Event()
    spinning.set()

    def spin() -> None:
        while spinning.is_set():
            executor.spin_once(timeout_sec=0.05)

    threading.Thread(target=spin, daemon=True).start()
    try:
        wait_for(lambda: rec.odom is not None and rec.status is not None, 240, 0.2)
        from glory_bringup.mission_cli.goal import send_goal

        rec.recording = True
        t0 = time.monotonic()
        ok, text = send_goal(node, *GOAL, subscribers=1, timeout=60.0)
        if not ok:
            raise RuntimeError(f'goal not sent: {text}')
        wait_for(lambda: rec.status.phase == 4 and rec.status.goal.x == GOAL[0], args.timeout)
        mission_s = time.monotonic() - t0
        time.sleep(2.0)
        rec.recording = False
        p = rec.odom.pose.pose.position
        out = rec.figures()
        out['final_error_cm'] = float(np.hypot(p.x - GOAL[0], p.y - GOAL[1])) * 100.0
        out['mission_s'] = mission_s
        out['stale'] = float(_stale(log_path))
        return out
    finally:
        spinning.clear()
        if runner.poll() is None:
            os.killpg(runner.pid, signal.SIGINT)
            try:
                runner.wait(30)
            except subprocess.TimeoutExpired:
                os.killpg(runner.pid, signal.SIGKILL)
        log.close()
        node.destroy_node()
        context.try_shutdown()


def _stale(log_path: Path) -> int:
    """The simulator's last count of stale commands in the runner's log (0 without one)."""
    import re

    found = re.findall(r'(\d+) stale \(stamped', log_path.read_text(errors='replace'))
    return int(found[-1]) if found else 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--busy', type=int, default=4, help='busy processes beside the graph')
    ap.add_argument('--runs', type=int, default=1)
    ap.add_argument('--profile', default='sim')
    ap.add_argument('--timeout', type=float, default=120.0, help='s from goal to REACHED')
    ap.add_argument('--log', type=Path, default=Path('/tmp/bench_load_runner.log'))
    ap.add_argument('runner_args', nargs='*', help='more bringup.py arguments (after --)')
    args = ap.parse_args()
    env = dict(os.environ)
    env.setdefault('ROS_DOMAIN_ID', str(random.randint(150, 229)))
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.update(env)
    from glory_common.dds import apply_dds_profile

    apply_dds_profile()
    background = os.getloadavg()[0]
    rows = []
    with BusyLoad(args.busy) as load:
        for k in range(args.runs):
            try:
                row = run_once(args, env, args.log)
            except (TimeoutError, RuntimeError) as exc:
                print(f'run {k + 1}: FAILED: {exc} (runner log: {args.log})', flush=True)
                continue
            rows.append(row)
            print(
                f'run {k + 1}: jitter p50/p99/max {row["jitter_p50"]:.2f}/{row["jitter_p99"]:.2f}'
                f'/{row["jitter_max"]:.1f} ms ({row["late_periods"]:.0f} periods > 20 ms of '
                f'{row["commands"]:.0f}), pose latency p50/p99/max {row["latency_p50"]:.1f}/'
                f'{row["latency_p99"]:.1f}/{row["latency_max"]:.1f} ms ({row["poses"]:.0f} '
                f'poses), final error {row["final_error_cm"]:.2f} cm, mission '
                f'{row["mission_s"]:.1f} s, stale commands {row["stale"]:.0f}',
                flush=True,
            )
        share = load.share()
    end = os.getloadavg()[0]
    print(
        f'{len(rows)} of {args.runs} runs completed, {args.profile}, {args.busy} busy processes '
        f'(they got {share:.2f} cores); load average 1 min: {background:.1f} before the busy '
        f'processes (background), {end:.1f} at the end; 2 cores'
    )
    if rows:
        for key in ('jitter_p99', 'latency_p99', 'final_error_cm'):
            values = [r[key] for r in rows]
            print(f'  {key}: median {np.median(values):.2f}, max {max(values):.2f}')
    return 0 if len(rows) == args.runs else 1


if __name__ == '__main__':
    raise SystemExit(main())
