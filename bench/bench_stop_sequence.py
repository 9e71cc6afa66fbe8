#!/usr/bin/env python3
"""The stop sequence on planner or link loss, in-process (issue 13 §1): figures, not pass/fail.

Target (ground truth, from cruise at the top speed): at rest (speed < 1 cm/s) within 0.35 m
and 5 s of the loss, displacement after rest < 2 cm.

The mission runner (glory_planner.mission) plays ``PlannerDies(t)``: from then on no
command reaches the robot, which does what the microcontroller does (glory_sim's
OnboardStop, the rule of docs/radio_protocol.md section 7): the last stop sequence the planner
published (every ``stop_sequence_period``) runs after ``watchdog_timeout``, then a hold. The
loss times are spread over the refresh period (the sequence is up to one period old). For
each case the same mission with no stop sequence (a plain hold, protocol v1) is the baseline.

Sections: 1. the Sec. 6.2 mission, loss at several times in the cruise (and two at the end of
the acceleration); 1b. the same with each sequence reaching the robot ``--delay`` s after
its snapshot (default 0.3 s: the node's sliced computation on a busy machine, a slice per
step tick; the worker process of before took 0.6 s and more), predicted for it; 2. disturbed
robots (``disturbed_spec``: COM offset, floor slopes, missed steps, heading and friction
errors); 3. compute time of one refresh (the node runs it in slices between its step ticks).

Usage: bench/bench_stop_sequence.py [--quick]
"""

from __future__ import annotations

import argparse
from dataclasses import replace
import math
import time

from bench_faults import with_setting  # the one --set parser of the planner benches
from glory_planner.mission import MissionSpec, PlannerDies, disturbed_spec, run_mission
from glory_planner.mission_figures import DeathFigures
from glory_planner.planner import PlannerConfig
from glory_planner.stop_sequence import StopSequenceConfig
import numpy as np

CONFIG: PlannerConfig | None = None
DELAY = 0.3  # s, section 1b


def one(spec: MissionSpec, t_loss: float, stop: bool, delay: float = 0.0) -> DeathFigures:
    s = replace(
        spec,
        onboard=replace(spec.onboard, stop_compute_delay=delay, stop_sequences=stop),
        duration=t_loss + 8.0,
        stop_when_settled=0.0,
        events=(PlannerDies(t_loss),),
    )
    return run_mission(s, CONFIG).death


def row(name: str, f: DeathFigures, base: DeathFigures) -> str:
    ok = f.rest_distance <= 0.35 and f.rest_time <= 5.0 and f.after_rest < 0.02
    return (
        f'| {name} | {f.speed_dead:.3f} | {f.rest_time:.2f} | {f.rest_distance:.3f} '
        f'| {f.after_rest:.3f} | {f.max_distance:.3f} | {f.counters["steps"]} '
        f'| {"yes" if ok else "**no**"} | {base.rest_time:.2f} | {base.rest_distance:.3f} '
        f'| {base.after_rest:.3f} |'
    )


HEAD = (
    '| case | speed at loss m/s | rest after s | rest at m | moved after rest m | max m '
    '| stop steps | target met | hold: rest after s | hold: rest at m | hold: after m |\n'
    '|---|---|---|---|---|---|---|---|---|---|---|'
)


def main() -> None:
    global CONFIG, DELAY
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--quick', action='store_true', help='fewer cases')
    ap.add_argument(
        '--delay',
        type=float,
        default=DELAY,
        help=f'section 1b: computation delay, s (default {DELAY})',
    )
    ap.add_argument(
        '--set',
        nargs='*',
        default=[],
        metavar='NAME=VALUE',
        help='StopSequenceConfig fields, e.g. stop_settle_time=2.0',
    )
    ap.add_argument(
        '--planner-set',
        action='append',
        default=[],
        metavar='NAME=VALUE',
        help='a PlannerConfig field (estimator.x, closed_loop.x), e.g. '
        'estimator.disturbance_prior=0.002 (bench_faults.with_setting)',
    )
    ap.add_argument(
        '--no-disturbed',
        action='store_true',
        help='only the Sec. 6.2 sections (e.g. with a planner told the floor is level)',
    )
    args = ap.parse_args()
    DELAY = args.delay
    over = {k: float(v) if '.' in v else int(v) for k, v in (a.split('=') for a in args.set)}
    CONFIG = PlannerConfig(stop_sequence=StopSequenceConfig(**over))
    for item in args.planner_set:
        CONFIG = with_setting(CONFIG, item)
    print(f'stop sequence settings: {CONFIG.stop_sequence}')
    print(f'planner settings changed: {", ".join(args.planner_set) or "none"}\n')
    t0 = time.time()
    results = []
    print('## 1. Sec. 6.2 mission, loss in the cruise\n')
    print(HEAD)
    # 2.5 and 3.0 s: the end of the acceleration (the COM still ahead), not yet the cruise
    times = (
        (3.0, 5.0, 6.2, 7.4)
        if args.quick
        else (2.5, 3.0, 4.6, 5.0, 5.35, 6.2, 6.45, 7.4, 8.1, 9.25)
    )
    computes: list[float] = []
    cpus: list[float] = []
    for tl in times:
        f = one(MissionSpec(), tl, True)
        b = one(MissionSpec(), tl, False)
        computes += f.compute_s
        cpus += f.cpu_s
        results.append(f)
        print(row(f'Sec. 6.2, loss at {tl:.2f} s', f, b), flush=True)
    print(
        f'\n## 1b. The same, each sequence on the robot {DELAY} s after its snapshot (the '
        'computation spread over the step ticks on a busy machine)\n'
    )
    print(HEAD)
    for tl in times[1::2] if args.quick else times[2:]:
        f = one(MissionSpec(), tl, True, DELAY)
        b = one(MissionSpec(), tl, False)
        results.append(f)
        print(row(f'Sec. 6.2, loss at {tl:.2f} s, delay {DELAY} s', f, b), flush=True)
    print('\n## 2. Disturbed robots (disturbed_spec, goals at least 1.5 m away), loss at 6 s\n')
    print(HEAD)
    seeds = [s for s in range(40) if math.hypot(*disturbed_spec(s).goal) > 1.5]
    for seed in [] if args.no_disturbed else seeds[: 2 if args.quick else 6]:
        spec = disturbed_spec(seed)
        f = one(spec, 6.0, True)
        b = one(spec, 6.0, False)
        computes += f.compute_s
        cpus += f.cpu_s
        results.append(f)
        print(row(f'disturbed seed {seed}', f, b), flush=True)
    c = np.asarray(computes) * 1e3
    cpu = np.asarray(cpus) * 1e3
    met = sum(
        r.rest_distance <= 0.35 and r.rest_time <= 5.0 and r.after_rest < 0.02 for r in results
    )
    print(
        f'\ntarget met in {met} of {len(results)}; worst rest distance '
        f'{max(r.rest_distance for r in results):.3f} m, worst rest time '
        f'{max(r.rest_time for r in results):.2f} s, worst displacement after rest '
        f'{max(r.after_rest for r in results):.3f} m'
    )
    print(
        f'\n## 3. Compute per refresh ({len(c)} refreshes): CPU time median '
        f'{np.median(cpu):.0f} ms, p95 {np.percentile(cpu, 95):.0f} ms, max {np.max(cpu):.0f} '
        f'ms; wall time median {np.median(c):.0f} ms, max {np.max(c):.0f} ms (machine load '
        f'average {_load():.1f}); bench wall {time.time() - t0:.0f} s'
    )


def _load() -> float:
    try:
        return float(open('/proc/loadavg').read().split()[0])
    except OSError:
        return math.nan


if __name__ == '__main__':
    main()
