#!/usr/bin/env python3
"""Fit benchmark (issue 17): hidden robots, their missions, the fit against the truth.

For each of N seeded hidden robots (glory_sim.fit.synth.hidden_robot: COM offset up to 4 mm in
any direction, rolling resistance x0.6..1.6, spin damping x0.5..2, missed steps 0..2 %, a
constant floor slope up to 0.5 deg, camera latency 0..2 frames at 30 Hz):

1. synthesize two bags in-process (glory_sim's model as the robot, 2 mm track noise):
   a Sec. 6.2-like mission (goal (1.6, 2.4), glory_planner's closed loop driving, the
   planner assuming the nominal robot), and the 60 s excitation mission (glory_sim.fit.excite);
2. fit each bag (glory_sim.fit, the code behind `mission.py fit`) and print per parameter the
   error against the truth, the stated standard deviation and error / sigma;
3. open-loop prediction of the UNSEEN Sec. 6.2 mission with the robot fitted on the
   excitation mission: drift after 10 s, beside the nominal model's;
4. with --planner N: N disturbed missions (glory_planner.mission.disturbed_spec seeds) on the
   hidden robots (COM offset, slope, rolling resistance, missed steps), the planner with the
   nominal assumptions vs the fitted override (friction and COM-bias prior): missions within
   2 cm, final error median / p95, max cross-track median / worst.

Also the fit time of the 60 s bag (goal <= 30 s on the 2-core machine).

Usage: bench/bench_fit.py [--robots 5] [--planner 50] [--out out/bench_fit]
"""

import argparse
from dataclasses import replace
import math
from pathlib import Path
import shutil
import time

from glory_planner.estimator import EstimatorConfig
from glory_planner.mission import WorldSpec, disturbed_spec, run_mission
from glory_planner.planner import Planner, PlannerConfig
from glory_sim.fit.api import load_plan
from glory_sim.fit.excite import excitation_commands
from glory_sim.fit.identify import GLOBAL_NAMES
from glory_sim.fit.override import adopted_params, override_dict
from glory_sim.fit.predict import predict
from glory_sim.fit.replay import FitParams
from glory_sim.fit.shooting import to_vector
from glory_sim.fit.solver import fit_plan
from glory_sim.fit.synth import OpenLoop, hidden_robot, record_mission
from glory_sim.model import load_params, preset_quaternion
import numpy as np

GOAL = (1.6, 2.4)
QUAT0 = preset_quaternion('paper_6_1')


class PlannerController:
    """glory_planner's closed loop (nominal assumptions) as a synth controller."""

    def __init__(self, robot, goal, friction=-1.0):
        cfg = PlannerConfig(strategy='closed_loop', friction=friction, initial_quat=QUAT0)
        self.planner = Planner(cfg, robot)
        self.goal = goal
        self.sent = False

    def on_pose(self, stamp, x, y, t):
        self.planner.on_pose(stamp, x, y, None, 0.0, t)

    def command(self, t):
        if not self.sent and self.planner.inputs.pose_ever:
            self.planner.set_goal(self.goal[0], self.goal[1], 'map', t)
            self.sent = True
        return tuple(int(c) for c in self.planner.step(t))


def errors(truth: FitParams, res) -> list[tuple[str, float, float, str, bool, str]]:
    """(name, error, sigma, unit, identifiable, target) per parameter, display units."""
    fp, sd, ok = res.params, res.std, res.identifiable
    out = []
    for i, axis in enumerate('xyz'):
        e = (fp.com_offset[i] - truth.com_offset[i]) * 1e3
        out.append((f'com_{axis}', e, sd[f'com_{axis}'] * 1e3, 'mm', ok[f'com_{axis}'], '0.5'))
    rel = fp.rolling_resistance / truth.rolling_resistance - 1.0
    out.append(
        (
            'rolling_resistance',
            rel * 100,
            sd['rolling_resistance'] / truth.rolling_resistance * 100,
            '%',
            ok['rolling_resistance'],
            '5',
        )
    )
    rel = fp.spin_damping / truth.spin_damping - 1.0
    out.append(
        (
            'spin_damping',
            rel * 100,
            sd['spin_damping'] / truth.spin_damping * 100,
            '%',
            ok['spin_damping'],
            '-',
        )
    )
    out.append(
        (
            'camera_latency',
            (fp.camera_latency - truth.camera_latency) * 1e3,
            sd['camera_latency'] * 1e3,
            'ms',
            ok['camera_latency'],
            '5',
        )
    )
    for i, axis in enumerate('xy'):
        e = math.degrees(fp.floor_slope[i] - truth.floor_slope[i])
        out.append(
            (
                f'slope_{axis}',
                e,
                math.degrees(sd[f'slope_{axis}']),
                'deg',
                ok[f'slope_{axis}'],
                '0.1',
            )
        )
    out.append(
        (
            'missed_step_prob',
            (fp.missed_step_prob - truth.missed_step_prob) * 100,
            res.missed.std * 100,
            '%',
            ok['missed_step_prob'],
            '-',
        )
    )
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--robots', type=int, default=5)
    ap.add_argument('--planner', type=int, default=0, help='disturbed missions per variant')
    ap.add_argument('--out', default='out/bench_fit')
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    robot = load_params()
    cmds, _ = excitation_commands(robot, duration=60.0)
    summary = []
    fit_times = []
    table = []
    combos = []
    for seed in range(args.robots):
        truth = hidden_robot(seed, robot)
        hidden = truth.robot(robot)
        print(
            f'\n=== hidden robot {seed}: COM {np.round(np.array(truth.com_offset) * 1e3, 2)} '
            f'mm, rr {truth.rolling_resistance:.3f} (x{truth.rolling_resistance / 0.77:.2f}), '
            f'spin {truth.spin_damping:.3f}, missed {truth.missed_step_prob * 100:.2f} %, '
            f'latency {truth.camera_latency * 1e3:.1f} ms, slope '
            f'{math.degrees(math.hypot(*truth.floor_slope)):.3f} deg',
            flush=True,
        )
        bags = {}
        for kind in ('sec62', 'excite'):
            path = out / f'robot{seed}_{kind}'
            shutil.rmtree(path, ignore_errors=True)
            if kind == 'excite':
                ctrl, dur, goal, strat = OpenLoop(cmds), 60.0, None, ''
            else:
                ctrl, dur, goal, strat = PlannerController(robot, GOAL), 25.0, GOAL, 'closed_loop'
            syn = record_mission(
                path, hidden, truth, ctrl, dur, quat0=QUAT0, seed=seed, goal=goal, strategy=strat
            )
            bags[kind] = path
            d = np.hypot(*(syn.xy[-1] - syn.xy[0]))
            print(
                f'{kind}: {dur:.0f} s, {syn.missed} missed steps, {syn.refused} refused, '
                f'end {d:.2f} m from the start',
                flush=True,
            )
        fitted = {}
        for kind, path in bags.items():
            plan, _, _ = load_plan(str(path), robot)
            t0, c0 = time.perf_counter(), time.process_time()
            res = fit_plan(plan, robot)
            dt, cpu = time.perf_counter() - t0, time.process_time() - c0
            if kind == 'excite':
                fit_times.append((dt, cpu))
            fitted[kind] = res
            print(
                f'{kind}: fit {dt:.1f} s wall ({cpu:.1f} s CPU), {res.iterations} '
                f'iterations, {res.rollouts} rollouts, rms {res.rms_mm:.2f} mm '
                f'(nominal {res.rms_nominal_mm:.1f} mm)'
            )
            for name, e, s, unit, ok, target in errors(truth, res):
                ratio = abs(e) / s if s > 0 else math.inf
                tag = '' if ok else '  (not identifiable: ' + res.reasons.get(name, '') + ')'
                print(
                    f'  {name:19s} error {e:+9.4f} {unit:3s} sigma {s:8.4f} '
                    f'|e|/sigma {ratio:5.2f}  target {target}{tag}'
                )
                table.append((seed, kind, name, e, s, ok, target))
            ref = to_vector(truth, res.nominal)
            for c in res.combinations:  # of confounded parameters (a straight mission)
                idx = [GLOBAL_NAMES.index(n) for n in c.names]
                e = c.value - float(np.dot(c.coefficients, ref[idx]))
                print(f'  combination {c.text()}: error {e:+.4g}, |e|/sigma {abs(e) / c.std:.2f}')
                combos.append((kind, abs(e) / c.std))
        # unseen mission: fitted on the excitation, predict the Sec. 6.2 mission
        plan, _, _ = load_plan(str(bags['sec62']), robot)
        fx = adopted_params(fitted['excite'])  # what the written override holds
        pf = predict(plan, fx.robot(robot), fx)
        pn = predict(plan, robot, FitParams.nominal(robot))
        pt = predict(plan, hidden, truth)
        print(
            f'unseen Sec. 6.2 mission, open loop: drift after 10 s: fitted '
            f'{pf.drift_at(10.0) * 100:.2f} cm, nominal {pn.drift_at(10.0) * 100:.2f} cm, '
            f'true robot {pt.drift_at(10.0) * 100:.2f} cm; after 20 s: fitted '
            f'{pf.drift_at(20.0) * 100:.2f} cm, nominal {pn.drift_at(20.0) * 100:.2f} cm',
            flush=True,
        )
        summary.append((seed, pf.drift_at(10.0), pn.drift_at(10.0), truth, fitted['excite']))
    print('\n=== summary')
    wall = [w for w, _ in fit_times]
    cpu = [c for _, c in fit_times]
    print(
        f'fit time of the 60 s excitation bag: CPU median {np.median(cpu):.1f} s, max '
        f'{max(cpu):.1f} s; wall median {np.median(wall):.1f} s, max {max(wall):.1f} s on '
        f'the shared machine (goal <= 30 s)'
    )
    for kind in ('excite', 'sec62'):
        print(f'{kind}:')
        for name in dict.fromkeys(r[2] for r in table):
            rows = [r for r in table if r[1] == kind and r[2] == name]
            errs = np.array([abs(r[3]) for r in rows])
            ratios = np.array([abs(r[3]) / r[4] if r[4] > 0 else np.inf for r in rows])
            idn = sum(r[5] for r in rows)
            print(
                f'  {name:19s} max |error| {errs.max():8.4f} (target {rows[0][6]}), max '
                f'|e|/sigma {ratios.max():5.2f}, '
                f'identifiable in {idn} of {len(rows)}'
            )
    for kind in ('excite', 'sec62'):
        rs = [r for k, r in combos if k == kind]
        if rs:
            n3 = sum(r <= 3 for r in rs)
            print(
                f'{kind}: {len(rs)} combinations of confounded parameters, max |e|/sigma '
                f'{max(rs):.2f}, {n3} of {len(rs)} within 3 sigma'
            )
    d10 = np.array([s[1] for s in summary]) * 100
    n10 = np.array([s[2] for s in summary]) * 100
    print(
        f'unseen mission drift after 10 s: fitted max {d10.max():.2f} cm (median '
        f'{np.median(d10):.2f}), nominal max {n10.max():.2f} cm '
        f'(median {np.median(n10):.2f})'
    )
    if args.planner:
        planner_eval(summary, robot, args.planner)


def planner_eval(summary, robot, n):
    """Disturbed missions (disturbed_spec seeds: goal, heading error) on the hidden robots
    (each one's COM offset, constant slope, rolling resistance, spin damping, missed steps):
    the planner with the nominal assumptions vs the fitted override's glory_planner block
    (friction, COM-bias prior mean and std), as the planner node takes it from robot_params."""
    print('\n=== planner: disturbed missions (disturbed_spec seeds) on the hidden robots')
    rows = {'nominal': [], 'fitted': []}
    for i in range(n):
        seed, _, _, truth, res = summary[i % len(summary)]
        hidden = truth.robot(robot)
        hx, hy = truth.floor_slope
        spec = disturbed_spec(
            i,
            'closed_loop',
            world=WorldSpec(
                com_offset=truth.com_offset,
                missed_step_prob=truth.missed_step_prob,
                floor_max_slope=0.0,
                floor_tilt=(math.atan(math.hypot(hx, hy)), math.atan2(-hy, -hx)),
            ),
        )
        over = override_dict(res, 'bench')['glory_planner']
        prior = EstimatorConfig(
            bias_prior_mean=tuple(over['bias_prior_mean']), bias_prior=over['bias_prior']
        )
        fitted_cfg = PlannerConfig(estimator=prior)
        for variant, fr, cfg in (
            ('nominal', robot.rolling_resistance, None),
            ('fitted', over['friction'], fitted_cfg),
        ):
            r = run_mission(
                replace(spec, friction_factor=fr / truth.rolling_resistance),
                planner_config=cfg,
                params=hidden,
            )
            rows[variant].append(r)
        a, b = rows['nominal'][-1], rows['fitted'][-1]
        print(
            f'mission {i:2d} robot {seed}: final error nominal {a.final_error * 100:.2f} cm, '
            f'fitted {b.final_error * 100:.2f} cm; cross-track nominal '
            f'{a.max_cross_track * 100:.2f} cm, fitted {b.max_cross_track * 100:.2f} cm',
            flush=True,
        )
    for variant, rs in rows.items():
        fe = np.array([r.final_error for r in rs]) * 100
        ct = np.array([r.max_cross_track for r in rs]) * 100
        t2 = np.array([r.time_to_2cm for r in rs])
        fin = t2[np.isfinite(t2)]
        print(
            f'{variant:8s} assumptions: within 2 cm {int((fe <= 2).sum())} of {len(rs)}, final '
            f'error median {np.median(fe):.2f} cm p95 {np.percentile(fe, 95):.2f} cm, max '
            f'cross-track median {np.median(ct):.2f} cm worst {ct.max():.2f} cm, time to 2 cm '
            f'median {np.median(fin) if len(fin) else math.inf:.2f} s worst '
            f'{fin.max() if len(fin) else math.inf:.2f} s'
        )


if __name__ == '__main__':
    main()
