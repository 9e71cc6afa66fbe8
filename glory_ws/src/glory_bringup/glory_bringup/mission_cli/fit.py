"""``mission.py fit BAG --out FILE``: fit the robot's parameters to a recorded mission.

``--robot`` is a robot of an arena bag (``robot2``: its topics under ``/robot2``) when it is a
robot's name (``robot1`` .. ``robot9``), else the robot YAML the fit starts from (as before the
arena); ``--robot-file FILE`` is always the YAML (both: ``--robot robot2 --robot-file f.yaml``).
The same for ``predict`` (its YAML: the fitted override).

Verb module of the mission CLI (``add_parser(subparsers)``, ``run(args, ros_argv) -> int``);
the work is glory_sim.fit (no rclpy). Exit codes: 0 ok, 1 nothing claimed (the fit did not
converge, or its residuals are a systematic misfit: the file is still written, with the
nominal values and the reason in its ``fit:`` record), 2 unusable bag or arguments.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
import sys

EXIT_FAIL = 1
EXIT_BAD = 2


def add_input_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments shared by fit and predict: how the bag is read."""
    p.add_argument('bag', help='mission bag (rosbag2 directory or .mcap)')
    p.add_argument('--until', type=float, help='use only the first S s of the track')
    p.add_argument(
        '--initial-orientation',
        default='paper_6_1',
        help="initial orientation: a glory_sim preset (default paper_6_1, the simulator's and "
        "the planner's) or 'track' (the first pose's, when the stripes were resolved)",
    )
    p.add_argument(
        '--allow-goal-change',
        action='store_true',
        help='accept a goal change mid-way (the replay does not depend on goals)',
    )
    p.add_argument('--allow-paper', action='store_true', help='accept a bag of the paper strategy')
    p.add_argument(
        '--level',
        choices=['static', 'complete'],
        default='static',
        help='model level (default static, as the simulator)',
    )
    p.add_argument(
        '--robot-file',
        default=None,
        metavar='FILE',
        help='the robot YAML (the same as --robot FILE; use it with --robot robotK)',
    )


def split_robot(args: argparse.Namespace) -> tuple[str, str | None]:
    """(arena robot, robot YAML) from ``--robot`` and ``--robot-file`` (module doc); ParamError
    for a name that is also a file, or two files."""
    from glory_common.arena_names import ROBOT_NAME
    from glory_common.params import ParamError

    value, file = args.robot, args.robot_file
    if value is None or not ROBOT_NAME.match(value):
        if value is not None and file is not None:
            raise ParamError(f'--robot {value} and --robot-file {file}: give one robot YAML')
        return '', file if value is None else value
    if Path(value).exists():
        raise ParamError(
            f'--robot {value}: both an arena robot and a file here; give the file as '
            f'--robot-file ./{value}'
        )
    return value, file


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        'fit',
        help='fit COM offset, rolling resistance, spin damping, missed steps, camera latency '
        'and floor slope to a recorded mission',
    )
    add_input_arguments(p)
    p.add_argument('--out', required=True, help='YAML override to write (robot.yaml format)')
    p.add_argument('--report', help='report PNG (default: --out with .png)')
    p.add_argument(
        '--robot',
        help="robot YAML the fit starts from (default glory_sim's), or robotK: that robot of an "
        'arena bag',
    )
    p.add_argument('--segment', type=float, default=2.5, help='shooting segment, s (2.5)')
    p.add_argument('--pos-noise', type=float, default=0.002, help='track noise, m (0.002)')
    p.add_argument(
        '--process-noise',
        type=float,
        default=1e-4,
        help='unmodelled acceleration the model may leave between segments, m/s^2/sqrt(Hz) '
        '(1e-4: a floor level to ~0.01 deg besides the fitted slope; larger on a rough floor)',
    )
    p.add_argument(
        '--max-iter',
        type=int,
        default=None,
        help='Levenberg-Marquardt iterations before the fit says NOT CONVERGED (default 60)',
    )
    p.set_defaults(func=run, command='fit')
    return p


def options(args: argparse.Namespace, arena_robot: str = ''):
    from glory_sim.fit.api import LoadOptions

    return LoadOptions(
        robot=arena_robot,
        initial_orientation=args.initial_orientation,
        until=args.until,
        allow_goal_change=args.allow_goal_change,
        allow_paper=args.allow_paper,
    )


def run(args: argparse.Namespace, _ros_argv: list[str] | None = None) -> int:
    from glory_common.params import ParamError
    from glory_sim.fit.api import load_plan
    from glory_sim.fit.bagio import FitInputError
    from glory_sim.fit.override import adopted_params, write_override
    from glory_sim.fit.predict import predict
    from glory_sim.fit.report import plot_fit
    from glory_sim.fit.solver import fit_plan
    from glory_sim.model import load_params

    try:
        if not (args.segment > 0 and args.pos_noise > 0 and args.process_noise > 0):
            raise ParamError('--segment, --pos-noise and --process-noise must be > 0')
        if args.max_iter is not None and args.max_iter < 1:
            raise ParamError(f'--max-iter {args.max_iter}: give at least 1 iteration')
        arena_robot, robot_file = split_robot(args)
        robot = load_params(robot_file)
        plan, warnings, _rec = load_plan(args.bag, robot, options(args, arena_robot))
    except (FitInputError, ParamError) as exc:
        print(f'mission fit: {exc}', file=sys.stderr)
        return EXIT_BAD
    for w in warnings:
        say(f'mission fit: note: {w}')
    span = plan.pose_t[-1] - plan.pose_t[0]
    moves = int(abs(plan.moves).sum())
    say(f'mission fit: {args.bag}: {span:.1f} s, {len(plan.pose_t)} poses, {moves} motor moves')
    say(f'mission fit: {executed_line(plan)}')
    extra = {} if args.max_iter is None else {'max_iter': args.max_iter}
    try:
        res = fit_plan(
            plan,
            robot,
            segment_s=args.segment,
            pos_noise_mm=args.pos_noise * 1e3,
            level=args.level,
            process_noise=args.process_noise,
            log=lambda s: print(f'mission {s}', flush=True),
            **extra,
        )
    except FitInputError as exc:
        print(f'mission fit: {exc}', file=sys.stderr)
        return EXIT_BAD
    out = Path(args.out)
    write_override(out, res, args.bag)
    print_result(res)
    report = Path(args.report) if args.report else out.with_suffix('.png')
    nominal = predict(plan, robot, res.nominal, level=args.level)
    use = adopted_params(res)  # what the override holds: identifiable estimates, else nominal
    fitted = predict(plan, use.robot(robot), use, level=args.level)
    plot_fit(
        report,
        plan.pose_t - plan.t0,
        plan.pose_xy,
        nominal,
        fitted,
        title=f'{args.bag}: experiment vs model (open loop)',
    )
    say(
        f'mission fit: wrote {out} and {report} ({res.seconds:.1f} s, '
        f'{res.iterations} iterations, {res.rollouts} rollouts)'
    )
    if res.withdrawn:
        print(
            f'mission fit: {out} claims nothing (the nominal values; the estimates and the '
            f'reason are in its fit: record): {res.withdrawn}',
            file=sys.stderr,
        )
        return EXIT_FAIL
    say(
        'mission fit: load it with the line below (the simulator takes robot: and glory_sim:, '
        'the planner robot: and glory_planner:)'
    )
    print(f'  bringup.py sim --set robot_file={out}')  # a command: never wrapped
    return 0


def executed_line(plan) -> str:
    """What the replay replays: the executed moves against the commanded ones, and the
    commands the simulator did not execute (its diagnostics), when known."""
    cmd, exe = int(abs(plan.commanded).sum()), int(abs(plan.moves).sum())
    if not plan.exact_moves:
        return (
            f'replaying the {cmd} commanded moves (no /glory/weights: what the robot executed '
            'is not known)'
        )
    if plan.dropped is None:
        drops = 'no simulator diagnostics recorded: how many commands it dropped is not known'
    else:
        n = sum(plan.dropped.values())
        kinds = ', '.join(f'{v} {k}' for k, v in plan.dropped.items())
        drops = f'{n} commands not executed by the simulator ({kinds})'
    return (
        f'replaying the {exe} executed moves (/glory/weights) of {cmd} commanded '
        f'({cmd - exe} not executed); {drops}'
    )


def print_result(res) -> None:
    """Per parameter: estimate, std, identifiable (and why not)."""
    fp, sd, ok = res.params, res.std, res.identifiable
    rows = [
        ('com_x', fp.com_offset[0] * 1e3, sd['com_x'] * 1e3, 'mm'),
        ('com_y', fp.com_offset[1] * 1e3, sd['com_y'] * 1e3, 'mm'),
        ('com_z', fp.com_offset[2] * 1e3, sd['com_z'] * 1e3, 'mm'),
        ('rolling_resistance', fp.rolling_resistance, sd['rolling_resistance'], 'N m s/rad'),
        ('spin_damping', fp.spin_damping, sd['spin_damping'], 'N m s/rad'),
        ('camera_latency', fp.camera_latency * 1e3, sd['camera_latency'] * 1e3, 'ms'),
        ('slope_x', math.degrees(fp.floor_slope[0]), math.degrees(sd['slope_x']), 'deg'),
        ('slope_y', math.degrees(fp.floor_slope[1]), math.degrees(sd['slope_y']), 'deg'),
        ('missed_step_prob', fp.missed_step_prob * 100, res.missed.std * 100, '%'),
    ]
    from glory_sim.fit.solver import INFLATION_WIDEN

    say(f'mission fit: {res.convergence}')
    widened = (
        f' (> {INFLATION_WIDEN:g}: the residuals are correlated, the sigmas are widened by it)'
        if res.inflation > INFLATION_WIDEN
        else ''
    )
    say(
        f'mission fit: residual rms {res.rms_mm:.2f} mm (nominal model '
        f'{res.rms_nominal_mm:.2f} mm), inflation {res.inflation:.2f}{widened}'
    )
    if res.withdrawn:
        _wrapped(f'mission fit: NOTHING CLAIMED: {res.withdrawn}', '', '  ')
    for name, v, s, unit in rows:
        line = f'  {name:19s} {v:+10.4f} +- {s:8.4f} {unit}'
        if res.withdrawn:
            print(f'{line}  not claimed (see above)')
        elif ok.get(name, True):
            print(line)
        else:
            print(f'{line}  NOT IDENTIFIABLE:')
            _wrapped(res.reasons.get(name, ''), '      ', '      ')
    for c in res.combinations:
        _wrapped(f'identifiable combination: {c.text()}', '  ', '      ')


def _wrapped(text: str, first: str, rest: str) -> None:
    """Print `text` in lines under 100 characters: the first indented by `first`, the others
    by `rest`."""
    import textwrap

    for line in textwrap.wrap(
        text,
        width=99,
        initial_indent=first,
        subsequent_indent=rest,
        break_on_hyphens=False,
        break_long_words=False,
    ):
        print(line)


def say(text: str) -> None:
    """Print a line of the verb's output in lines under 100 characters (continuations
    indented)."""
    _wrapped(text, '', '  ')
