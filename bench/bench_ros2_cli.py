#!/usr/bin/env python3
"""`ros2 topic pub --once /goal_pose ...` (glory_cli): time from start to the goal acknowledged.

A subscriber process (RELIABLE, like the planner's /goal_pose subscription) runs on a domain of
its own; the bench then runs the user's command line 10 times (each a fresh process through
.venv/bin/ros2) and prints the median and range of:
- start -> received: the subscriber's receive time (wall clock, same machine) minus the start;
- start -> exit with `--keep-alive 0.001`: the command returns only after every matched
  subscriber acknowledged the message, so this bounds start -> acknowledged from above;
- start -> exit at ros2cli's defaults (keep-alive 0.1 s), what a user waits for.
Usage: .venv/bin/python bench/bench_ros2_cli.py [--runs N]
"""

import argparse
import os
from pathlib import Path
import statistics
import subprocess
import sys
import time

ROOT = Path(__file__).resolve().parents[1]
ROS2 = Path(sys.executable).parent / 'ros2'
GOAL = '{header: {frame_id: map}, pose: {position: {x: 0.6, y: -0.4}}}'
SUBSCRIBER = """
import time, rclpy
from geometry_msgs.msg import PoseStamped
from rclpy.qos import QoSProfile, ReliabilityPolicy
rclpy.init(); n = rclpy.create_node('bench_goal_subscriber')
def cb(msg):
    print(f'received {time.time():.6f}', flush=True)
n.create_subscription(PoseStamped, '/goal_pose', cb,
                      QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
print('ready', flush=True)
while True: rclpy.spin_once(n, timeout_sec=0.1)
"""


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--runs', type=int, default=10)
    args = parser.parse_args()
    if not ROS2.is_file():
        print(f'{ROS2} is missing: run `make setup`', file=sys.stderr)
        return 1
    from glory_testing import domain_for_bench

    domain, lease = domain_for_bench()
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    sub = subprocess.Popen(
        [sys.executable, '-c', SUBSCRIBER], env=env, stdout=subprocess.PIPE, text=True
    )
    try:
        assert sub.stdout.readline().strip() == 'ready'
        results = {
            'received': [],
            'acked (exit, keep-alive 0.001 s)': [],
            'exit at defaults (keep-alive 0.1 s)': [],
        }
        for i in range(args.runs):
            for keep_alive, key in (
                ('0.001', 'acked (exit, keep-alive 0.001 s)'),
                (None, 'exit at defaults (keep-alive 0.1 s)'),
            ):
                extra = ['--keep-alive', keep_alive] if keep_alive else []
                cmd = [
                    str(ROS2),
                    'topic',
                    'pub',
                    '--once',
                    *extra,
                    '/goal_pose',
                    'geometry_msgs/msg/PoseStamped',
                    GOAL,
                ]
                start = time.time()
                res = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=120)
                end = time.time()
                if res.returncode != 0:
                    print(f'run {i}: exit {res.returncode}: {res.stderr}', file=sys.stderr)
                    return 1
                line = sub.stdout.readline().split()
                results[key].append(end - start)
                if keep_alive:
                    results['received'].append(float(line[1]) - start)
        print(f'ros2 topic pub --once /goal_pose geometry_msgs/msg/PoseStamped "{GOAL}"')
        print(f'({args.runs} runs, fresh process each, subscriber already running)')
        for key, values in results.items():
            print(
                f'  start -> {key}: median {statistics.median(values):.3f} s '
                f'(min {min(values):.3f}, max {max(values):.3f})'
            )
        return 0
    finally:
        sub.kill()
        sub.wait()
        if lease is not None:
            lease.release()


if __name__ == '__main__':
    raise SystemExit(main())
