#!/usr/bin/env python3
"""The stop targets over consecutive graph runs (issue 24 §1): N runs per loss kind and profile.

Each run is the Sec. 6.2 mission in a real graph (``bringup.py sim`` or ``sim-radio``),
killed at cruise with SIGKILL (glory_testing.graph_stops: ``cruise_after`` s of simulated time
after the planner reports CRUISING), watched on ground truth (/glory/sim/odom):

- ``camera``: the tracker killed; the planner brakes on dead reckoning. Target (issue 24): at
  rest within 1.1 x the fastest brake the steppers allow from the speed at the loss
  (bench_brake_bound.bound: worst slew, the cruise COM 4.5 mm low, 0.15 s reaction) and 4 s,
  moved less than 2 cm after rest;
- ``planner``: the planner killed; the robot runs its stop sequence (the simulator in
  ``sim``, the microcontroller emulator in ``sim-radio``). Target: at rest within 0.35 m and
  5 s, moved less than 2 cm after rest;
- ``bridge`` (``sim-radio`` only): the radio bridge killed; the same target.

Prints one row per run (the figures beside the bound) and one summary line per kind and
profile ("k of N within the target"). ``--load N`` runs N busy processes beside the graph
(glory_testing.load.BusyLoad, as bench_load.py). The DDS domain is
ROS_DOMAIN_ID from the environment if set, else one leased as the test harness does.

Usage: bench/series_stops.py [--n 20] [--kinds camera,planner,bridge]
                             [--profiles sim,sim-radio] [--load 0] [--out DIR]
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import subprocess
import sys
import tempfile
import time

from bench_brake_bound import bound  # the fastest brake the steppers allow (worst slew)
from glory_testing import NodeProcess, RosNode, domain_for_bench
from glory_testing.graph_stops import LossRun, loss_at_cruise
from glory_testing.load import BusyLoad

VICTIM = {'camera': 'tracker', 'planner': 'planner', 'bridge': 'radio_bridge'}
RATIO = 1.1  # camera loss: within 1.1 x the bound
CAMERA_TIME = 4.0  # s
LOSS_DISTANCE, LOSS_TIME = 0.35, 5.0  # m, s: planner or bridge loss
DRIFT = 0.02  # m after rest


def target(kind: str, r: LossRun) -> tuple[float, float, bool]:
    """(distance bound m, time bound s, met) for a run of ``kind``."""
    if kind == 'camera':
        dist, t = RATIO * float(bound(r.speed_at_kill)[0]), CAMERA_TIME
    else:
        dist, t = LOSS_DISTANCE, LOSS_TIME
    met = r.distance_to_rest <= dist and r.time_to_rest <= t and r.moved_after_rest < DRIFT
    if kind != 'camera':
        met = met and r.largest <= dist and bool(r.ran_sequence)
    return dist, t, met


class Starter:
    """Starts entry scripts as processes on the series' domain, logs in ``logdir``."""

    def __init__(self, env: dict[str, str], logdir: Path) -> None:
        self.env, self.logdir = env, logdir
        self.procs: list[NodeProcess] = []

    def __call__(self, script: Path, *args: str, name: str = 'node') -> NodeProcess:
        log = self.logdir / f'{name}-{len(self.procs)}.log'
        with open(log, 'wb') as out:
            popen = subprocess.Popen(
                [sys.executable, str(script), *args],
                env=self.env,
                stdin=subprocess.DEVNULL,
                stdout=out,
                stderr=subprocess.STDOUT,
                start_new_session=True,
            )
        proc = NodeProcess(name, popen, log)
        self.procs.append(proc)
        return proc

    def stop_all(self) -> None:
        for p in self.procs:
            p.stop()


def one(env: dict, domain: int, logdir: Path, profile: str, kind: str) -> LossRun | str:
    """One run: its figures, or why it did not complete (a string)."""
    start = Starter(env, logdir)
    ros = RosNode(domain, 'glory_series_stops')
    try:
        return loss_at_cruise(start, ros, logdir, profile, VICTIM[kind])
    except Exception as exc:  # a run that could not be made is reported, not hidden
        return f'{type(exc).__name__}: {exc}'
    finally:
        start.stop_all()
        ros.close()


def series(env: dict, domain: int, out: Path, profile: str, kind: str, n: int) -> str:
    """``n`` runs of one loss kind in one profile, a row each; the summary line."""
    met = done = 0
    for k in range(1, n + 1):
        logdir = out / f'{profile}-{kind}-{k}'
        logdir.mkdir(parents=True, exist_ok=True)
        r = one(env, domain, logdir, profile, kind)
        la = open('/proc/loadavg').read().split()[0]
        head = f'| {profile} | {kind} | {k} |'
        if isinstance(r, str):
            print(f'{head} run failed: {r} | | | | | | no | {la} |', flush=True)
            continue
        done += 1
        d, t, ok = target(kind, r)
        met += ok
        ran = '' if r.ran_sequence is None else ('yes' if r.ran_sequence else 'NO')
        ran += f' ({r.onboard}; age {r.sequence_age:.2f} s)' if r.ran_sequence is not None else ''
        print(
            f'{head} {r.speed_at_kill:.3f} | {r.distance_to_rest:.3f} ({d:.3f}) | '
            f'{r.time_to_rest:.2f} ({t:g}) | {r.moved_after_rest * 100:.1f} | '
            f'{r.largest:.3f} | {ran} | {"yes" if ok else "no"} | {la} |',
            flush=True,
        )
        time.sleep(1.0)  # the last graph's processes gone
    return f'{profile}, {kind} loss: {met} of {n} within the target ({n - done} not completed)'


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--n', type=int, default=20, help='runs per loss kind and profile')
    ap.add_argument('--kinds', default='camera,planner,bridge')
    ap.add_argument('--profiles', default='sim,sim-radio')
    ap.add_argument('--load', type=int, default=0, help='busy processes beside the graph')
    ap.add_argument('--out', default='', help='directory for the node logs (default: a temp)')
    args = ap.parse_args()
    domain, lease = domain_for_bench()
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix='series_stops_'))
    out.mkdir(parents=True, exist_ok=True)
    print(f'domain {domain}, {args.n} runs per kind, load {args.load} busy processes, logs {out}')
    print(
        '\n| profile | loss | run | speed at loss m/s | distance to rest m (bound) | '
        'time to rest s (bound) | moved after rest cm | largest m | sequence ran | '
        'within target | load average |'
    )
    print('|---|---|---|---|---|---|---|---|---|---|---|')
    summary = []
    try:
        with BusyLoad(args.load):
            for profile in args.profiles.split(','):
                for kind in args.kinds.split(','):
                    if kind == 'bridge' and profile != 'sim-radio':
                        continue
                    summary.append(series(env, domain, out, profile, kind, args.n))
    finally:
        if lease is not None:
            lease.release()
    print()
    for line in summary:
        print(line)


if __name__ == '__main__':
    main()
