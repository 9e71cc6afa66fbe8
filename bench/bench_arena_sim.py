#!/usr/bin/env python3
"""The arena simulator's cost (issue 26 phase B): CPU of the node, frame render time.

1. CPU: the arena simulator (``arena_sim_node.py``, ``--robots`` robots, default 3, no
   commands, camera at 30 Hz) and, beside it, the one-robot simulator (``sim_node.py``, the
   same camera), each started alone as a real process and measured over ``--seconds``
   (default 30) from its "ready" line: user + system CPU from /proc, as a share of one core.
2. Frame render time in-process: ``ArenaSim.render`` (``OverheadRenderer.render_balls`` of
   every ball) for 1 and ``--robots`` robots at their arena-file starts, ``--frames`` frames
   (default 200), CPU (process time) and wall median / p95 per frame [ms].

Usage: nice .venv/bin/python bench/bench_arena_sim.py [--robots 3] [--seconds 30]
Anything it starts is on ROS_DOMAIN_ID from the environment (else a leased one), localhost.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
import os
from pathlib import Path
import sys
import tempfile
import time

from glory_testing import domain_for_bench, launch, node_env, script_path, wait_for
from glory_testing.load import cpu_seconds
import numpy as np

ROBOTS = ['robot1', 'robot2', 'robot3', 'robot4']


def node_cpu(script: str, params: dict, seconds: float, env: dict, tmp: Path) -> dict:
    """CPU share [cores] of one node over ``seconds`` from its ready line."""
    proc = launch(
        script_path('glory_sim', script), env=env, log_path=tmp / f'{script}.log', params=params
    )
    try:
        wait_for(lambda: 'ready' in proc.log() or not proc.alive(), 120)
        if not proc.alive():
            raise SystemExit(f'{script} ended: {proc.log()[-2000:]}')
        c0, w0 = cpu_seconds(proc.pid), time.monotonic()
        time.sleep(seconds)  # a measuring window, not a wait for a condition
        c1, w1 = cpu_seconds(proc.pid), time.monotonic()
    finally:
        proc.stop(20.0)
    return {'cpu': (c1 - c0) / (w1 - w0), 'wall': w1 - w0}


def render_times(n: int, frames: int) -> tuple[np.ndarray, np.ndarray]:
    """CPU and wall ms per ``ArenaSim.render`` of n balls at their starts (turning)."""
    from glory_sim.arena_sim import ArenaIO, ArenaSim, ArenaSimConfig

    io = ArenaIO(lambda *a: None, lambda t: None, lambda r: None, lambda c: None, print)
    sim = ArenaSim(ArenaSimConfig(arena_robots=ROBOTS[:n], camera_rate=30.0), io)
    cpu, wall = [], []
    for k in range(frames):
        for r in sim.robots:  # a new orientation each frame (as when rolling)
            s = r.core.model.state
            a = 0.05 * k
            q = (np.cos(a / 2), np.sin(a / 2) * 0.6, np.sin(a / 2) * 0.8, 0.0)
            r.core.model.set_state(replace(s, quat=q))
        c0, w0 = time.process_time(), time.perf_counter()
        sim.render()
        cpu.append(time.process_time() - c0)
        wall.append(time.perf_counter() - w0)
    return 1e3 * np.array(cpu), 1e3 * np.array(wall)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--robots', type=int, default=3, choices=(2, 3, 4))
    ap.add_argument('--seconds', type=float, default=30.0)
    ap.add_argument('--frames', type=int, default=200)
    a = ap.parse_args()
    domain, lease = domain_for_bench()
    print(f'load average before: {os.getloadavg()[0]:.1f} (2 cores shared)')
    try:
        with tempfile.TemporaryDirectory() as d:
            tmp = Path(d)
            env = node_env(domain, tmp / 'home')
            arena = node_cpu(
                'arena_sim_node.py', {'arena_robots': ROBOTS[: a.robots]}, a.seconds, env, tmp
            )
            one = node_cpu('sim_node.py', {}, a.seconds, env, tmp)
    finally:
        if lease is not None:
            lease.release()
    print(f'CPU over {a.seconds:.0f} s, no commands, camera 30 Hz, real time:')
    print(f'  arena simulator, {a.robots} robots: {100 * arena["cpu"]:.1f} % of one core')
    print(f'  sim_node, 1 robot:                {100 * one["cpu"]:.1f} % of one core')
    for n in (1, a.robots):
        cpu, wall = render_times(n, a.frames)
        print(
            f'render {n} ball(s), {a.frames} frames: CPU median {np.median(cpu):.2f} / p95 '
            f'{np.percentile(cpu, 95):.2f} ms, wall median {np.median(wall):.2f} / p95 '
            f'{np.percentile(wall, 95):.2f} ms'
        )
    print(f'load average after: {os.getloadavg()[0]:.1f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
