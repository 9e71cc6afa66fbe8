#!/usr/bin/env python3
"""Respawn of the tracker in the real graph (issue 13 Sec. 2: "back within 2 s").

Starts ``bringup.py PROFILE --respawn tracker`` (default ``sim``; ``--profile sim-radio``), waits
until poses flow, then kills the tracker with SIGKILL ``--kills`` times, ``--interval`` s
apart, and prints per kill, in s after the kill (wall clock):

- ``restart``: the runner's "respawned tracker" line (its respawn_delay, then a standby told
  to go or a cold start; the line says which),
- ``ready``: the new tracker's "tracker ready" log line (imports, rclpy init, node built),
- ``frame``: its first /glory/tracker/status (DDS discovery and matching with the simulator's
  image publisher, then the first frame processed),
- ``pose``: its first /glory/pose (the first detection: a fresh tracker searches the full frame
  and needs no prior),

then the median and the maximum of each, and the load average before and after. Messages are
told apart by their DDS source timestamp (published after the kill = the new tracker) and timed
by their DDS reception timestamp, so a late callback in this process does not count.
``--goal X Y`` sends a goal first (the kills fall mid-mission while it lasts). Kills are at
least ``--interval`` s apart; below the respawn_reset (10 s) the backoff doubles the delay.
``--busy N`` runs N busy processes beside the graph the whole time (glory_testing.load: a
loaded base station, issue 24 Sec. 2) and prints the CPU they got.

Usage: .venv/bin/python bench/bench_respawn.py [--kills 5] [--interval 11] [--profile sim]
       [--goal 1.6 2.4] [--busy 4] [--log FILE] [-- more bringup.py arguments]
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import random
import re
import signal
import statistics
import subprocess
import sys
import threading
import time

ROOT = Path(__file__).resolve().parents[1]
from glory_testing import wait_for  # noqa: E402 - the tests' polling helper
from glory_testing.load import BusyLoad  # noqa: E402 - the load generator

BRINGUP = ROOT / 'glory_ws/src/glory_bringup/scripts/bringup.py'
STAGES = ('restart', 'ready', 'frame', 'pose')
TIMEOUT_S = 120.0


class RunnerLog:
    """The runner's merged output, each line with its arrival time (wall clock, ns)."""

    def __init__(self, popen: subprocess.Popen, copy_to: Path | None) -> None:
        self.lines: list[tuple[int, str]] = []
        self._lock = threading.Lock()
        self._copy = copy_to.open('w') if copy_to else None
        self._thread = threading.Thread(target=self._read, args=(popen,), daemon=True)
        self._thread.start()

    def _read(self, popen: subprocess.Popen) -> None:
        for raw in iter(popen.stdout.readline, b''):
            line = raw.decode(errors='replace').rstrip('\n')
            now = time.time_ns()
            with self._lock:
                self.lines.append((now, line))
            if self._copy:
                self._copy.write(f'{now * 1e-9:.3f} {line}\n')
                self._copy.flush()

    def first(self, pattern: str, after_ns: int) -> tuple[int, re.Match] | None:
        """Arrival time and match of the first line matching ``pattern`` after ``after_ns``."""
        rx = re.compile(pattern)
        with self._lock:
            for t, line in self.lines:
                if t >= after_ns and (m := rx.search(line)):
                    return t, m
        return None

    def last(self, pattern: str) -> re.Match | None:
        rx = re.compile(pattern)
        with self._lock:
            found = [m for _, line in self.lines if (m := rx.search(line))]
        return found[-1] if found else None

    def tail(self, n: int = 40) -> str:
        with self._lock:
            return '\n'.join(line for _, line in self.lines[-n:])


class Arrivals:
    """(source, reception) DDS timestamps [ns] of every message on a topic."""

    def __init__(self, node, msg_type, topic: str) -> None:
        self._lock = threading.Lock()
        self.items: list[tuple[int, int]] = []
        node.create_subscription(msg_type, topic, self._cb, 50)

    def _cb(self, _msg, info) -> None:
        with self._lock:
            self.items.append((info['source_timestamp'], info['received_timestamp']))

    def first_published_after(self, t_ns: int) -> int | None:
        """Reception time of the first message published after ``t_ns``."""
        with self._lock:
            return next((rx for src, rx in self.items if src > t_ns), None)

    def count_after(self, t_ns: int) -> int:
        with self._lock:
            return sum(1 for src, _ in self.items if src > t_ns)


def kill_once(log: RunnerLog, poses: Arrivals, frames: Arrivals) -> tuple[dict, str]:
    """SIGKILL the current tracker; the stages of its comeback [s] and the respawn line."""
    pid = int(log.last(r'bringup: (?:started|respawned) tracker \(pid (\d+)').group(1))
    t_kill = time.time_ns()
    os.kill(pid, signal.SIGKILL)
    restart = wait_for(lambda: log.first(r'bringup: respawned tracker \(.*\)', t_kill), TIMEOUT_S)
    ready = wait_for(lambda: log.first(r'\[tracker\].*tracker ready', t_kill), TIMEOUT_S)
    frame = wait_for(lambda: frames.first_published_after(t_kill), TIMEOUT_S)
    pose = wait_for(lambda: poses.first_published_after(t_kill), TIMEOUT_S)
    stages = {'restart': restart[0], 'ready': ready[0], 'frame': frame, 'pose': pose}
    return {k: (v - t_kill) * 1e-9 for k, v in stages.items()}, f'pid {pid}: {restart[1][0]}'


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--kills', type=int, default=5)
    ap.add_argument('--interval', type=float, default=11.0, help='s between kills')
    ap.add_argument('--profile', default='sim')
    ap.add_argument('--goal', type=float, nargs=2, metavar=('X', 'Y'))
    ap.add_argument('--log', type=Path, help="write the runner's output here")
    ap.add_argument('--busy', type=int, default=0, help='busy processes beside the graph')
    ap.add_argument('runner_args', nargs='*', help='more bringup.py arguments (after --)')
    args = ap.parse_args()

    env = dict(os.environ)
    env.setdefault('ROS_DOMAIN_ID', str(random.randint(150, 229)))
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.update(env)
    from glory_common.dds import apply_dds_profile

    apply_dds_profile()  # this process's participant as the graph's (glory_common/fastdds.xml)
    from geometry_msgs.msg import PoseStamped
    from glory_msgs.msg import TrackerStatus
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    load_before = os.getloadavg()
    busy = BusyLoad(args.busy).__enter__()
    cmd = [sys.executable, str(BRINGUP), args.profile, '--respawn', 'tracker', *args.runner_args]
    runner = subprocess.Popen(
        cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True
    )
    log = RunnerLog(runner, args.log)
    rclpy.init()
    node = rclpy.create_node('bench_respawn')
    poses = Arrivals(node, PoseStamped, '/glory/pose')
    frames = Arrivals(node, TrackerStatus, '/glory/tracker/status')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    spinning = threading.Event()
    spinning.set()

    def spin() -> None:
        while spinning.is_set():
            executor.spin_once(timeout_sec=0.05)

    threading.Thread(target=spin, daemon=True).start()
    rows: list[dict[str, float]] = []
    try:
        wait_for(lambda: poses.count_after(0) > 0, 240)
        print(f'graph up: {args.profile}, ROS_DOMAIN_ID {env["ROS_DOMAIN_ID"]}', flush=True)
        if args.goal:
            from glory_bringup.mission_cli.goal import send_goal

            _ok, text = send_goal(node, *args.goal, subscribers=1, timeout=60.0)
            print(f'goal {args.goal}: {text}', flush=True)
        for k in range(args.kills):
            since = time.time_ns()
            wait_for(lambda s=since: poses.count_after(s) >= 10, TIMEOUT_S)
            time.sleep(max(0.0, args.interval - (time.time_ns() - since) * 1e-9))
            row, what = kill_once(log, poses, frames)
            rows.append(row)
            print(
                f'kill {k + 1}: {what}: ' + ', '.join(f'{s} {row[s]:.2f} s' for s in STAGES),
                flush=True,
            )
            if runner.poll() is not None:
                raise RuntimeError('the runner ended')
    except (TimeoutError, RuntimeError) as exc:
        print(f'bench_respawn: {exc}\n{log.tail()}', file=sys.stderr)
        return 1
    finally:
        spinning.clear()
        if runner.poll() is None:
            os.killpg(runner.pid, signal.SIGINT)
            try:
                runner.wait(30)
            except subprocess.TimeoutExpired:
                os.killpg(runner.pid, signal.SIGKILL)
        node.destroy_node()
        rclpy.try_shutdown()
        share = busy.share()
        busy.__exit__(None, None, None)
    load_after = os.getloadavg()
    print(f'{len(rows)} kills of the tracker ({args.profile}), s after the kill: median / max')
    for s in STAGES:
        values = [r[s] for r in rows]
        print(f'  {s:8s} {statistics.median(values):5.2f} / {max(values):5.2f}')
    if args.busy:
        print(f'{args.busy} busy processes beside the graph (they got {share:.2f} cores)')
    print(
        'load average (1/5/15 min) before: '
        + ' '.join(f'{v:.2f}' for v in load_before)
        + '; after: '
        + ' '.join(f'{v:.2f}' for v in load_after)
    )
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
