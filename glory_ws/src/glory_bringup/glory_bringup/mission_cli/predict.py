"""``mission.py predict BAG --robot fitted.yaml``: open-loop prediction of a recorded mission.

The recorded commands through the model alone (glory_sim.fit.predict), from the first
tracked state; prints the drift against the track over time, with the nominal model's beside
it. Exit codes: 0 ok, 2 unusable bag or robot file.
"""

from __future__ import annotations

import argparse
import sys

from .fit import EXIT_BAD, add_input_arguments, options


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        'predict', help='replay the recorded commands through the model, drift against the track'
    )
    add_input_arguments(p)
    p.add_argument('--robot', help='fitted override (or robot YAML); default: nominal robot')
    p.add_argument('--plot', help='also write the Fig. 6/7 figure (track, nominal, this robot)')
    p.add_argument(
        '--commands',
        action='store_true',
        help='replay the commands as sent (missed steps drawn) even with /glory/weights recorded',
    )
    p.set_defaults(func=run, command='predict')
    return p


def run(args: argparse.Namespace, _ros_argv: list[str] | None = None) -> int:
    from glory_common.params import ParamError
    from glory_sim.fit.api import load_plan
    from glory_sim.fit.bagio import FitInputError
    from glory_sim.fit.override import load_override
    from glory_sim.fit.predict import DRIFT_TIMES_S, predict
    from glory_sim.fit.replay import FitParams
    from glory_sim.model import load_params

    try:
        nominal_robot = load_params()
        robot, fp = load_override(args.robot, nominal_robot)
        opt = options(args)
        plan, warnings, _ = load_plan(args.bag, robot, opt)
    except (FitInputError, ParamError) as exc:
        print(f'mission predict: {exc}', file=sys.stderr)
        return EXIT_BAD
    for w in warnings:
        print(f'mission predict: note: {w}')
    mine = predict(plan, robot, fp, level=args.level, from_commands=args.commands)
    nom = predict(
        plan,
        nominal_robot,
        FitParams.nominal(nominal_robot),
        level=args.level,
        from_commands=args.commands,
    )
    src = 'commands as sent' if mine.from_commands else 'moves recorded on /glory/weights'
    print(
        f'mission predict: {args.bag}: open loop from the first tracked state ({src}), '
        f'robot {args.robot or "nominal"}'
    )
    print('  t (s)   drift (cm)   nominal model (cm)')
    times = [t for t in DRIFT_TIMES_S if t <= mine.t[-1] + 1e-9] + [float(mine.t[-1])]
    for t in times:
        print(f'  {t:6.1f}   {mine.drift_at(t) * 100:9.2f}   {nom.drift_at(t) * 100:9.2f}')
    if args.plot:
        from glory_sim.fit.report import plot_fit

        title = f'{args.bag}: open-loop prediction ({args.robot or "nominal"})'
        plot_fit(args.plot, plan.pose_t - plan.t0, plan.pose_xy, nom, mine, title=title)
        print(f'mission predict: wrote {args.plot}')
    return 0
