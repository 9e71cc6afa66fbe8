"""``mission.py predict BAG --robot fitted.yaml``: open-loop prediction of a recorded mission.

The recorded commands through the model alone (glory_sim.fit.predict), from the first
tracked state; prints the drift against the track over time, with the nominal model's beside
it, and compares the two (rms and final drift): a model that predicts worse than the nominal
one says so, and with a fitted file, why (the fit's claimed values against the nominal ones,
in its sigmas). Exit codes: 0 ok, 2 unusable bag or robot file.
"""

from __future__ import annotations

import argparse
import sys

from .fit import EXIT_BAD, add_input_arguments, options, say, split_robot


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        'predict', help='replay the recorded commands through the model, drift against the track'
    )
    add_input_arguments(p)
    p.add_argument(
        '--robot',
        help='fitted override (or robot YAML; default: nominal robot), or robotK: that robot of '
        'an arena bag',
    )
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
    from glory_sim.fit.predict import DRIFT_TIMES_S, compare, predict
    from glory_sim.fit.replay import FitParams
    from glory_sim.model import load_params

    try:
        nominal_robot = load_params()
        arena_robot, robot_file = split_robot(args)
        robot, fp = load_override(robot_file, nominal_robot)
        opt = options(args, arena_robot)
        plan, warnings, _ = load_plan(args.bag, robot, opt)
    except (FitInputError, ParamError) as exc:
        print(f'mission predict: {exc}', file=sys.stderr)
        return EXIT_BAD
    for w in warnings:
        say(f'mission predict: note: {w}')
    mine = predict(plan, robot, fp, level=args.level, from_commands=args.commands)
    nom = predict(
        plan,
        nominal_robot,
        FitParams.nominal(nominal_robot),
        level=args.level,
        from_commands=args.commands,
    )
    src = 'commands as sent' if mine.from_commands else 'moves recorded on /glory/weights'
    say(
        f'mission predict: {args.bag}: open loop from the first tracked state ({src}), '
        f'robot {args.robot or "nominal"}'
    )
    print('  t (s)   drift (cm)   nominal model (cm)')
    times = [t for t in DRIFT_TIMES_S if t <= mine.t[-1] + 1e-9] + [float(mine.t[-1])]
    for t in times:
        print(f'  {t:6.1f}   {mine.drift_at(t) * 100:9.2f}   {nom.drift_at(t) * 100:9.2f}')
    if args.robot:
        for line in comparison_lines(args.robot, args.bag, compare(mine, nom), nominal_robot):
            say(f'mission predict: {line}')
    if args.plot:
        from glory_sim.fit.report import plot_fit

        title = f'{args.bag}: open-loop prediction ({args.robot or "nominal"})'
        plot_fit(args.plot, plan.pose_t - plan.t0, plan.pose_xy, nom, mine, title=title)
        say(f'mission predict: wrote {args.plot}')
    return 0


def comparison_lines(robot_file: str, bag: str, cmp, nominal_robot) -> list[str]:
    """The comparison with the nominal model and, when this model predicts worse, why: on
    the mission the file was fitted to, or another; the claimed values against the nominal
    ones in the fit's own sigmas (glory_sim.fit.override.shifts_from_nominal)."""
    from pathlib import Path

    from glory_sim.fit.override import read_record, shifts_from_nominal

    lines = [cmp.text()]
    if not cmp.worse:
        return lines
    record = read_record(robot_file)
    if not record:
        return lines + ['(the robot file carries no fit: record to say why)']
    same = Path(str(record.get('bag', ''))).resolve() == Path(bag).resolve()
    where = 'the mission it was fitted to' if same else 'a mission it was not fitted to'
    shifts = shifts_from_nominal(record, nominal_robot)
    far = [(n, k) for n, k in shifts if k > 3.0]
    if not shifts:
        why = 'it claims nothing (the nominal values), so the two should agree: report this'
    elif not far:
        worst = max(shifts, key=lambda s: s[1])
        why = (
            f'every claimed value is within 3 of its sigmas of the nominal one (the largest: '
            f'{worst[0]}, {worst[1]:.1f} sigma): the fit cannot tell this robot from the '
            'nominal one, and its small estimation errors grow open loop; here the nominal '
            'robot is the better model'
        )
    else:
        names = ', '.join(f'{n} ({k:.0f} sigma)' for n, k in far)
        why = (
            f'it differs from the nominal robot in {names} and still predicts worse: it does '
            'not describe the robot of this mission (another robot, another floor, or a fit '
            'to distrust)'
        )
    return lines + [f'on {where}: {why}']
