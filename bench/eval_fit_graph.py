"""The documented fit workflow through the real graph on hidden robots (issue 27 section 3).

For each hidden robot (glory_testing.fit_graph.hidden_robots: rolling resistance 0.9..1.1
N m s/rad, COM offset up to 3 mm per axis, a level floor or a slope up to 0.2 deg), written
as a robot file into the work directory, and each run: ``bringup.py sim-free --set
robot_file=HIDDEN``, ``mission.py record`` alongside, ``mission.py excite`` (60 s), then
``mission.py fit BAG --out fitted.yaml`` (docs/fit.md), on ROS_DOMAIN_ID ``--domain`` (5)
and localhost discovery. Prints per run and parameter: truth / claimed +- sigma / within
target / within 3 sigma (or why not claimed), and the counts. Not pass/fail.

    nice .venv/bin/python bench/eval_fit_graph.py --robots 5 --runs 3
    nice .venv/bin/python bench/eval_fit_graph.py --refit --dir DIR   # fit the kept bags again
    nice .venv/bin/python bench/eval_fit_graph.py --robots 1 --busy 2  # beside 2 busy processes

Each run takes ~1.5 to 3 min (60 s of mission, the graph's start and stop, the fit).
"""

from __future__ import annotations

import argparse
from collections import Counter
from dataclasses import replace
import os
from pathlib import Path
import subprocess
import sys
import tempfile
import time

from glory_testing import node_env
from glory_testing.fit_graph import (
    MISSION,
    UNITS,
    HiddenRobot,
    WorkflowRun,
    hidden_robots,
    judge,
    run_workflow,
)
from glory_testing.load import BusyLoad
import yaml


def _refit(robot, workdir: Path, env: dict[str, str]) -> WorkflowRun:
    """`mission.py fit` again on a kept bag."""
    bag, fitted = workdir / 'bag', workdir / 'fitted.yaml'
    t = time.monotonic()
    fit = subprocess.run(
        [sys.executable, str(MISSION), 'fit', str(bag), '--out', str(fitted)],
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
    )
    excite = (workdir / 'excite.log').read_text() if (workdir / 'excite.log').exists() else ''
    out = fit.stdout + fit.stderr
    kept = fitted if fitted.exists() else None
    return WorkflowRun(bag, kept, None, fit.returncode, excite, out, time.monotonic() - t)


def _line(text: str, key: str) -> str:
    return next((x.strip() for x in text.splitlines() if key in x), '')


def _report_run(
    robot: HiddenRobot, run: int, w: WorkflowRun, counts: Counter, reasons: Counter
) -> None:
    """Print one run's table (see the module docstring) and add it to the counts."""
    counts['runs'] += 1
    head = (
        f'  run {run}: {w.seconds:.0f} s, load {os.getloadavg()[0]:.1f}, excite exit '
        f'{w.excite_rc}, fit exit {w.fit_rc}'
    )
    print(head)
    for key in ('executed', 'dropped'):
        if line := _line(w.excite_out, key):
            print(f'    {line}')
    if w.fitted is None:
        counts['no file'] += 1
        print('    no fitted file:', w.fit_out.strip().splitlines()[-1:])
        return
    rec = yaml.safe_load(w.fitted.read_text())
    fit = rec['fit']
    print(
        f'    fit: {fit["convergence"]}; rms {fit["rms_mm"]} mm, inflation '
        f'{fit["residual_inflation"]}; moves executed {fit["moves_executed"]} of '
        f'{fit["moves_commanded"]}, commands not executed {fit["commands_not_executed"]}'
    )
    if fit.get('claims_withdrawn'):
        counts['withdrawn runs'] += 1
        print(f'    {fit["claims_withdrawn"]}')
    for v in judge(robot, rec):
        unit = UNITS[v.name]
        if v.claimed:
            counts['claimed'] += 1
            counts['within target'] += v.within_target
            counts['within 3 sigma'] += v.within_3_sigma
            n_sigma = abs(v.error) / max(v.error_sigma, 1e-12)
            print(
                f'    {v.name:19s} truth {v.truth:+9.4f} claimed {v.estimate:+9.4f} +- '
                f'{v.sigma:.4f}  error {v.error:+.4f} {unit} ({n_sigma:.2f} sigma)  '
                f'target {"yes" if v.within_target else "NO"}  3 sigma '
                f'{"yes" if v.within_3_sigma else "NO"}'
            )
        else:
            counts['not claimed'] += 1
            reasons[v.reason.split(':')[0][:60]] += 1
            print(
                f'    {v.name:19s} truth {v.truth:+9.4f} not claimed ({v.estimate:+.4f} '
                f'+- {v.sigma:.4f}): {v.reason[:150]}'
            )


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--robots', type=int, default=5)
    p.add_argument('--runs', type=int, default=3)
    p.add_argument('--first', type=int, default=0, help='first robot index')
    p.add_argument('--duration', type=float, default=60.0, help='excitation, s')
    p.add_argument('--domain', type=int, default=5, help='ROS_DOMAIN_ID (never 0)')
    p.add_argument('--dir', help='work directory (default: a new temporary one; kept)')
    p.add_argument('--refit', action='store_true', help='only fit the bags kept in --dir')
    p.add_argument(
        '--busy',
        type=int,
        default=0,
        help='busy processes beside each run (glory_testing.load.BusyLoad: a loaded machine)',
    )
    p.add_argument(
        '--lead',
        type=float,
        help="excite's --lead (s a command is sent before its step; small: stale commands)",
    )
    p.add_argument(
        '--rough',
        type=float,
        default=0.0,
        help="the simulator's floor field on top (floor_max_slope, rad): a floor the fit does "
        'not model',
    )
    args = p.parse_args()
    extra = () if args.lead is None else ('--lead', f'{args.lead:g}')
    if args.domain <= 0:
        p.error('--domain must be > 0 (0 is the default domain other graphs use)')
    root = Path(args.dir or tempfile.mkdtemp(prefix='eval_fit_graph_'))
    env = node_env(args.domain, root / 'home')
    robots = hidden_robots(args.first + args.robots)[args.first :]
    if args.rough:
        robots = [replace(r, floor_max_slope=args.rough) for r in robots]
    print(f'eval_fit_graph: {root}, domain {args.domain}, load {os.getloadavg()[0]:.1f}')
    counts: Counter = Counter()
    reasons: Counter = Counter()
    for robot in robots:
        print(
            f'{robot.name}: rolling resistance {robot.rolling_resistance} N m s/rad, COM '
            f'{[round(c * 1e3, 2) for c in robot.com_offset]} mm, slope '
            f'{list(robot.floor_slope)}',
            flush=True,
        )
        for run in range(args.runs):
            workdir = root / robot.name / f'run{run}'
            if args.refit:
                if not (workdir / 'bag').exists():
                    continue
                w = _refit(robot, workdir, env)
            else:
                with BusyLoad(args.busy):
                    w = run_workflow(
                        robot, workdir, env, duration=args.duration, excite_args=extra, log=print
                    )
            _report_run(robot, run, w, counts, reasons)
    print(
        f'eval_fit_graph: {counts["runs"]} runs on {len(robots)} robots, load '
        f'{os.getloadavg()[0]:.1f}: {counts["claimed"]} parameters claimed, '
        f'{counts["within target"]} within target, {counts["within 3 sigma"]} within 3 sigma; '
        f'{counts["not claimed"]} not claimed, {counts["withdrawn runs"]} runs with every '
        f'claim withdrawn, {counts["no file"]} without a file'
    )
    for why, n in reasons.most_common():
        print(f'  not claimed x{n}: {why}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
