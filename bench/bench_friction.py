#!/usr/bin/env python3
"""The rolling-resistance estimate against the truth over a closed-loop cruise (in-process).

Runs the Sec. 6.2 mission and seeded `disturbed_spec` robots (glory_planner.mission: glory_sim's
model, the tracker noise model, the planner) and prints the planner's friction estimate / the
simulator's rolling resistance at a few times, per case, then the median and the mean
|error| per time. By default the planner's friction is the true one (--friction-factor 1, as
after `mission.py fit`), so any drift is the estimator's own; --friction-factor 0 keeps
disturbed_spec's +-50 %.

--state-jacobian is a diagnostic of the cause fixed on 2026-12-15 (docs/planner.md, State
estimation): the friction's Jacobian column taken at the velocity state again instead of the
estimated track's velocity (Sec. 6.2: about 0.93 for the true 0.77 after 4 s).

Usage: bench/bench_friction.py [--n 16] [--friction-factor 1] [--pos-noise 0.002]
[--latency-frames 1] [--times 1,2,3,4,6] [--set NAME=VALUE] [--state-jacobian]
(about 0.5 s per case).
"""

import argparse
from dataclasses import replace

from bench_faults import with_setting  # the one --set parser of the planner benches
from glory_planner.estimator import Estimator
from glory_planner.mission import MissionSpec, disturbed_spec, run_mission
from glory_planner.planner import PlannerConfig
import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--n', type=int, default=16, help='seeded disturbed robots')
    ap.add_argument(
        '--friction-factor',
        type=float,
        default=1.0,
        help="planner's friction / the true one (0: disturbed_spec's +-50 %%)",
    )
    ap.add_argument('--pos-noise', type=float, default=0.002, help='camera fix noise, m')
    ap.add_argument('--latency-frames', type=int, default=1, help='camera latency, frames')
    ap.add_argument('--times', default='1,2,3,4,6', help='report times, s')
    ap.add_argument(
        '--set', action='append', default=[], metavar='NAME=VALUE', help='an EstimatorConfig field'
    )
    ap.add_argument(
        '--state-jacobian',
        action='store_true',
        help='diagnostic: the friction Jacobian at the velocity state (before 2026-12-15)',
    )
    args = ap.parse_args()
    times = [float(t) for t in args.times.split(',')]
    cfg = PlannerConfig()
    for item in args.set:
        cfg = with_setting(cfg, f'estimator.{item}')
    if args.state_jacobian:
        Estimator.regressor_velocity = lambda self, v: v
    log: list[tuple[float, float]] = []
    predict = Estimator.predict

    def _predict(est: Estimator, dt: float, com_body_weights: np.ndarray) -> None:
        predict(est, dt, com_body_weights)
        log.append((est.t, est.friction))

    Estimator.predict = _predict
    over = {'friction_factor': args.friction_factor} if args.friction_factor > 0 else {}
    cases = [('Sec. 6.2', MissionSpec(goal=(1.6, 2.4)))]
    cases += [(f'disturbed {s}', disturbed_spec(s, **over)) for s in range(1, args.n + 1)]
    print(
        f'friction estimate / truth; fixes {args.pos_noise * 1000:g} mm, latency '
        f'{args.latency_frames} frame(s); Jacobian at the '
        + ('velocity state (diagnostic)' if args.state_jacobian else 'track velocity')
    )
    print(f'{"case":13s} {"prior/true":>10s} ' + ' '.join(f'{t:6g} s' for t in times))
    rows = []
    for name, spec in cases:
        log.clear()
        spec = replace(
            spec,
            duration=max(times) + 0.5,
            stop_when_settled=0,
            camera=replace(
                spec.camera, pos_noise=args.pos_noise, latency_frames=args.latency_frames
            ),
        )
        r = run_mission(spec, cfg)
        true_c = r.true_friction
        L = np.array(log)
        k = np.minimum(np.searchsorted(L[:, 0], times), len(L) - 1)
        ratio = L[k, 1] / true_c
        rows.append(ratio)
        print(f'{name:13s} {spec.friction_factor:10.2f} ' + ' '.join(f'{x:8.3f}' for x in ratio))
    R = np.array(rows)
    print(f'{"median":24s} ' + ' '.join(f'{x:8.3f}' for x in np.median(R, axis=0)))
    print(f'{"mean |error|":24s} ' + ' '.join(f'{x:8.3f}' for x in np.mean(np.abs(R - 1), 0)))


if __name__ == '__main__':
    main()
