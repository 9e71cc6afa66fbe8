#!/usr/bin/env python3
"""Decision time of the Glory planner per step (goal: median <= 100 us, p99 <= 1 ms).

Runs the Sec. 6.2 mission in-process (glory_sim model + 2 mm / 30 Hz tracker model) and
times every call of Planner.step (the whole step: estimator prediction, the 81-status
decision, bookkeeping and, for the paper strategy, stepping its internal glory_sim model),
the decision alone (Planner.decide), and Planner.on_pose, for both strategies. Prints
figures; not a pass/fail test.

Usage: bench/bench_planner.py [--steps N]
"""

import argparse
import time

from glory_planner.planner import Planner, PlannerConfig
from glory_sim.model import Model, make_params, preset_quaternion
import numpy as np


def bench(strategy: str, n: int) -> dict[str, np.ndarray]:
    p = make_params()
    q0 = preset_quaternion('paper_6_1')
    model = Model(p, quat=q0)
    pl = Planner(PlannerConfig(strategy=strategy, initial_steps=model.steps, initial_quat=q0), p)
    rng = np.random.default_rng(0)
    step_t, pose_t, decide_t = [], [], []
    inner = pl.decide

    def timed_decide(now):
        a = time.perf_counter()
        out = inner(now)
        decide_t.append(time.perf_counter() - a)
        return out

    pl.decide = timed_decide
    pl.on_pose(0.0, 0.0, 0.0, None, 0.0, 0.0)
    pl.set_goal(1.6, 2.4, 'map', 0.0)
    for k in range(n):
        t = k * 0.01
        if k % 3 == 0:
            x, y = model.position
            a = time.perf_counter()
            pl.on_pose(t - 0.033, x + rng.normal(0, 0.002), y + rng.normal(0, 0.002), None, 0, t)
            pose_t.append(time.perf_counter() - a)
        a = time.perf_counter()
        cmd = pl.step(t)
        step_t.append(time.perf_counter() - a)
        model.apply_command(tuple(int(c) for c in cmd))
        model.step()
    return {
        'step': np.array(step_t) * 1e6,
        'decide': np.array(decide_t) * 1e6,
        'on_pose': np.array(pose_t) * 1e6,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--steps', type=int, default=2000, help='steps per strategy (0.01 s each)')
    args = ap.parse_args()
    for strategy in ('closed_loop', 'paper'):
        res = bench(strategy, args.steps)
        for name, v in res.items():
            print(
                f'{strategy:12s} {name:8s} n={len(v):5d}  median {np.median(v):7.1f} us  '
                f'p99 {np.percentile(v, 99):7.1f} us  max {v.max():8.1f} us'
            )
    print('goal: decision median <= 100 us, p99 <= 1000 us (one core)')


if __name__ == '__main__':
    main()
