#!/usr/bin/env python3
"""Command-period jitter of the planner node with and without its stop-sequence thread.

The planner node (a real process, wall clock) follows a synthetic ball: fixes on /glory/pose
at 30 Hz of a centre rolling at 0.2 m/s toward the goal (the ball does not answer the
commands: what is measured is the node, not the loop), so its estimate moves and it computes
a stop sequence every ``stop_sequence_period`` in its worker thread (stop_worker.py). The
period of its commands is read from their stamps (``header.stamp`` = the node clock when its
step timer fired: the tick's own timing, no transport in it). Compared: the default 0.2 s
renewal against 5 s (nearly no computation), idle and with ``--load N`` busy processes
(glory_testing.load.BusyLoad). Figures per setting: the tick period's median / p99 / max, the
share of ticks more than 5 ms late, the refreshes per second and their CPU time (the node's
``stop_sequence_cpu_ms`` on /diagnostics: the thread's CPU per refresh) and their wall time
(``stop_sequence_compute_ms``: from the snapshot to the sequence published, the age a
sequence has when it leaves the node; the robot runs one computed 1.3 s ago or less).

The DDS domain is ROS_DOMAIN_ID from the environment if set, else one leased as the test
harness does; discovery stays on localhost.

Usage: bench/bench_stop_jitter.py [--seconds 20] [--load 0] [--periods 0.2,5.0]
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
from pathlib import Path
import subprocess
import sys
import tempfile
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from glory_common.qos import COMMANDS, RELIABLE
from glory_msgs.msg import MotorCommand
from glory_testing import RosNode, domain_for_bench, script_path, wait_for
from glory_testing.load import BusyLoad
import numpy as np

GOAL = (1.6, 2.4)
SPEED = 0.2  # m/s of the synthetic ball
STEP = 0.01  # s, the planner's step period (100 steps/s)


def _stamp(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def _diag(arr: DiagnosticArray, key: str) -> str | None:
    for st in arr.status:
        if st.name.startswith('glory_planner'):
            for kv in st.values:
                if kv.key == key:
                    return kv.value
    return None


def measure(domain: int, env: dict, period: float, seconds: float, log: Path) -> dict:
    """One run of the planner node with ``stop_sequence_period`` = ``period`` s."""
    ros = RosNode(domain, 'glory_bench_jitter')
    cmds = ros.collect(MotorCommand, '/glory/motor_cmd', COMMANDS)
    diags = ros.collect(DiagnosticArray, '/diagnostics', 50)
    pose_pub = ros.node.create_publisher(PoseStamped, '/glory/pose', RELIABLE)
    goal_pub = ros.node.create_publisher(PoseStamped, '/goal_pose', RELIABLE)
    script = script_path('glory_planner', 'planner_node.py')
    cmd = [sys.executable, str(script), '--ros-args', '-p', f'stop_sequence_period:={period}']
    with open(log, 'wb') as out:
        proc = subprocess.Popen(cmd, env=env, stdout=out, stderr=subprocess.STDOUT)
    try:
        wait_for(lambda: pose_pub.get_subscription_count() > 0, 60)
        wait_for(lambda: goal_pub.get_subscription_count() > 0, 60)
        u = np.array(GOAL) / math.hypot(*GOAL)
        t0 = time.monotonic()
        sent_goal = False
        cpu: list[float] = []
        while time.monotonic() - t0 < seconds + 4.0:
            t = time.monotonic() - t0
            p = PoseStamped()
            p.header.stamp = ros.node.get_clock().now().to_msg()
            p.header.frame_id = 'map'
            p.pose.position.x, p.pose.position.y = (float(v) for v in SPEED * t * u)
            p.pose.orientation.w = 1.0
            pose_pub.publish(p)
            if not sent_goal and t > 0.5:
                g = PoseStamped()
                g.header.frame_id = 'map'
                g.pose.position.x, g.pose.position.y = GOAL
                goal_pub.publish(g)
                sent_goal = True
            if t > 4.0 and len(cmds) and not cpu:
                cmds.clear()
                diags.clear()
                cpu.append(0.0)  # measuring from here
            time.sleep(1.0 / 30.0)
        msgs = cmds.messages
        arrs = diags.messages
    finally:
        proc.send_signal(2)
        with contextlib.suppress(subprocess.TimeoutExpired):
            proc.wait(20)
        if proc.poll() is None:
            proc.kill()
        ros.close()
    stamps = np.array([_stamp(m) for m in msgs])
    d = np.diff(stamps) * 1e3
    pub = [int(v) for v in (_diag(a, 'stop_sequence_published') for a in arrs) if v]
    cpus = [float(v) for v in (_diag(a, 'stop_sequence_cpu_ms') for a in arrs) if v]
    walls = [float(v) for v in (_diag(a, 'stop_sequence_compute_ms') for a in arrs) if v]
    return {
        'ticks': len(msgs),
        'p50': float(np.median(d)) if len(d) else math.nan,
        'p99': float(np.percentile(d, 99)) if len(d) else math.nan,
        'max': float(d.max()) if len(d) else math.nan,
        'late': float(np.mean(d > STEP * 1e3 + 5.0)) if len(d) else math.nan,
        'refresh_hz': (pub[-1] - pub[0]) / seconds if len(pub) > 1 else 0.0,
        'cpu_med': float(np.median(cpus)) if cpus else math.nan,
        'cpu_max': float(max(cpus)) if cpus else math.nan,
        'wall_med': float(np.median(walls)) if walls else math.nan,
        'wall_max': float(max(walls)) if walls else math.nan,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--seconds', type=float, default=20.0, help='measured per setting')
    ap.add_argument('--load', type=int, default=0, help='busy processes beside the node')
    ap.add_argument('--periods', default='0.2,5.0', help='stop_sequence_period values, s')
    args = ap.parse_args()
    domain, lease = domain_for_bench()
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    logdir = Path(tempfile.mkdtemp(prefix='bench_stop_jitter_'))
    print(f'domain {domain}, load {args.load} busy processes, {args.seconds:g} s per setting')
    print(
        '\n| stop_sequence_period s | ticks | tick period median / p99 / max ms | '
        'late > 5 ms | refreshes /s | CPU per refresh median / max ms | '
        'wall per refresh median / max ms | load average |'
    )
    print('|---|---|---|---|---|---|---|---|')
    try:
        with BusyLoad(args.load):
            for period in (float(v) for v in args.periods.split(',')):
                r = measure(domain, env, period, args.seconds, logdir / f'planner_{period}.log')
                la = open('/proc/loadavg').read().split()[0]
                print(
                    f'| {period:g} | {r["ticks"]} | {r["p50"]:.2f} / {r["p99"]:.2f} / '
                    f'{r["max"]:.1f} | {r["late"]:.1%} | {r["refresh_hz"]:.1f} | '
                    f'{r["cpu_med"]:.1f} / {r["cpu_max"]:.1f} | '
                    f'{r["wall_med"]:.0f} / {r["wall_max"]:.0f} | {la} |',
                    flush=True,
                )
    finally:
        if lease is not None:
            lease.release()
    print(f'\nnode logs: {logdir}')


if __name__ == '__main__':
    main()
