#!/usr/bin/env python3
"""Benchmark of the planner nodes in an arena (issue 26 phase B): N planner processes under
/robot1 .. /robotN through real DDS, the tracker and the simulator played by
glory_testing.arena_feed (ideal followers of the reservations: the planners' protocol on a
real clock, not the balls' dynamics), rotation goals (each robot to the next one's start).
Prints per robot: plans, re-plans, brakes, late conflicts, planning CPU, deferred ticks,
slow plans, the gaps between its reservations (max, 99th percentile), and whether every
robot reached its goal, in how long; with the load average (the figures depend on it).

Run under nice: nice .venv/bin/python bench/bench_arena_planners.py [--robots 3]
[--commit-delay 0.6] [--timeout 60]   (a DDS domain is leased unless ROS_DOMAIN_ID is set)
"""

import argparse
import os
from pathlib import Path
import tempfile
import time

from glory_msgs.msg import Reservation as ReservationMsg
from glory_testing import RosNode, domain_for_bench, launch, node_env, script_path, wait_for
from glory_testing.arena_feed import ArenaFeed
import numpy as np

NODE = script_path('glory_planner', 'planner_node.py')
STARTS = [(0.6, 0.6), (1.8, 0.6), (1.2, 1.9), (1.2, 2.7)]  # >= 0.8 m apart, in the arena
KEYS = (
    'arena_plans',
    'arena_replans',
    'arena_brakes',
    'arena_late_conflicts',
    'arena_plan_cpu_ms',
    'arena_ticks_deferred',
    'arena_slow_plans',
)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--robots', type=int, default=3, choices=(2, 3, 4))
    ap.add_argument('--commit-delay', type=float, default=0.6)
    ap.add_argument('--timeout', type=float, default=60.0)
    a = ap.parse_args()
    roster = [f'robot{k + 1}' for k in range(a.robots)]
    starts = dict(zip(roster, STARTS, strict=False))
    domain, lease = domain_for_bench()
    tmp = Path(tempfile.mkdtemp(prefix='bench_arena_planners_'))
    env = node_env(domain, tmp / 'home')
    params = {
        'arena_robots': roster,
        'commit_delay': a.commit_delay,
        'diagnostics_period': 0.5,
    }
    procs = [
        launch(
            NODE,
            env=env,
            log_path=tmp / f'{r}.log',
            params=params,
            ros_args=['-r', f'__ns:=/{r}'],
            name=r,
        )
        for r in roster
    ]
    ros = None
    try:
        ros = RosNode(domain)
        feed = ArenaFeed(ros, starts)
        wait_for(feed.matched, 90)
        for r in roster:
            wait_for(lambda r=r: feed.newest(r, ReservationMsg.HOLDING) is not None, 60)
        goals = {r: starts[roster[(k + 1) % len(roster)]] for k, r in enumerate(roster)}
        t0 = time.monotonic()
        for r, g in goals.items():
            feed.send_goal(r, *g)

        def arrived() -> bool:
            return all(
                feed.newest(r).state == ReservationMsg.HOLDING
                and np.hypot(*np.subtract(feed.pos[r], goals[r])) < 0.01
                for r in roster
            )

        try:
            wait_for(arrived, a.timeout)
            outcome = f'every robot at its goal after {time.monotonic() - t0:.1f} s'
        except TimeoutError:
            outcome = f'not every robot at its goal within {a.timeout:g} s'
        time.sleep(1.0)  # one more /diagnostics of each
        print(
            f'{a.robots} planner nodes, commit_delay {a.commit_delay:g} s, rotation goals: '
            f'{outcome}; load average {"/".join(f"{x:.1f}" for x in os.getloadavg())}'
        )
        print(
            '| robot | '
            + ' | '.join(k.removeprefix('arena_') for k in KEYS)
            + ' | gap max s | gap p99 s |'
        )
        print('|---' * (len(KEYS) + 3) + '|')
        for r in roster:
            v = feed.diag_values(r)
            g = feed.gaps(r)
            cells = ' | '.join(v.get(k, '?') for k in KEYS)
            print(f'| {r} | {cells} | {g.max():.2f} | {np.percentile(g, 99):.2f} |')
    finally:
        for p in procs:
            p.stop()
        if ros is not None:
            ros.close()
        if lease is not None:
            lease.release()


if __name__ == '__main__':
    main()
