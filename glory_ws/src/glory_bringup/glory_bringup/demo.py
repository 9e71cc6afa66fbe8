"""``scripts/demo.py``: the paper's missions end to end in the simulated graph.

``--mission exp62`` (Sec. 6.2): start the recorder, start the ``sim-lockstep`` graph (or with
``--real-time`` the ``sim`` graph) with the runner (simulator + rendered camera + tracker +
planner + markers, closed loop through the camera), send the goal
(1.6, 2.4) m, print the planner's phase and distance remaining live, stop on REACHED (or
REJECTED / timeout), stop everything, write the report PNG from the bag, print the final
error (ground truth) and the mission time. Exit 0 only when the goal was reached within the
tolerance (2 cm).

``--mission arena`` (issue 26): three robots rotate their places in the ``arena-lockstep``
graph, with one report per robot (`glory_bringup.demo_arena`).

``--mission exp61`` (Sec. 6.1): the ``sim-free`` graph (no planner) with the weights fixed
at the scenario's positions; the ball rolls until its centre of mass is below its centre.
Prints the distance travelled; exit 0 when it has settled.

The processes (recorder, graph) run under ``supervisor.Supervisor``, as with bringup.py. The
mission clock starts at the goal's acceptance, ``PlannerStatus.goal_stamp`` (a planner that does
not fill it yet: the stamp of the first status naming the goal, said so in the output), and the
goal is sent only once this script's own status subscription has matched and received a status.
The mission time is the ground truth's (``/glory/sim/odom``) first entry within the tolerance
of the goal; after the run it is checked against the same figure from the bag. The closing
line gives the report's figures (``report.py``, from the bag: the same numbers, under the same
names, as the PNG's title): the final error (the last ground-truth sample), the mission time
(goal to within the tolerance) and when the planner said REACHED.

The parts: ``demo_watch`` (the missions followed live), ``mission_clock`` (the clock and the
ground truth), ``process_group`` (the recorder and the graph under a Supervisor), ``report``
and ``video``.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
import os
from pathlib import Path
import random
import sys
import threading
import time
from typing import Any

from glory_common.session import StopFlag, init_ros

from .bringup_cli import graph_commands
from .command_lines import Command
from .demo_watch import EXP61_START, wait_until, watch_free, watch_goal
from .mission_cli.goal import send_goal
from .mission_clock import Watcher, bag_truth_mission_time
from .process_group import LogSink, ProcessGroup
from .profiles import ProfileError, load_profiles
from .pty_pair import LinkedPtyPair
from .resources import script_file
from .scheduling import SchedClass

MISSION = script_file('mission.py')
# Sec. 6.1 weights shifted into the travel (docs/dynamic_model.md; glory_sim scenarios/exp61)
EXP61_WEIGHTS = '[0.16,0.21,0.14,0.08]'
MISSIONS = {
    'exp62': dict(profile='sim-lockstep', goal=(1.6, 2.4), timeout=60.0),
    'exp61': dict(profile='sim-free', goal=None, timeout=20.0),
    # three robots rotate their places in the lockstep arena (demo_arena.py)
    'arena': dict(profile='arena-lockstep', goal=None, timeout=90.0),
}


class DemoUsageError(ValueError):
    """Options the demo cannot run with (one line, exit 2)."""


def make_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='demo.py', description=__doc__.split('\n\n')[1])
    p.add_argument('--mission', choices=sorted(MISSIONS), default='exp62')
    p.add_argument(
        '--real-time',
        action='store_true',
        help='exp62 (arena) in the real-time sim (arena) profile instead of sim-lockstep '
        '(arena-lockstep), where every frame is tracked and every step commanded, whatever '
        'the CPU load',
    )
    p.add_argument('--out', default='', help='output dir (default out/<mission>-<time>)')
    p.add_argument(
        '--timeout',
        type=float,
        default=0.0,
        help='simulated seconds after the goal (exp62, default 60) or watched (exp61, default 20)',
    )
    p.add_argument(
        '--startup-timeout',
        type=float,
        default=90.0,
        help='seconds for the graph to come up (first tracked pose)',
    )
    p.add_argument(
        '--wall-timeout',
        type=float,
        default=600.0,
        help='wall-clock cap on the mission [s] (default 600)',
    )
    p.add_argument('--tolerance', type=float, default=0.02, help='goal tolerance [m]')
    p.add_argument('--goal', type=float, nargs=2, metavar=('X', 'Y'), help='override the goal')
    p.add_argument(
        '--param',
        action='append',
        default=[],
        metavar='NODE.KEY:=VALUE',
        help='passed to bringup.py',
    )
    p.add_argument(
        '--images', choices=['jpeg', 'png', 'raw', 'skip'], help='passed to the recorder'
    )
    p.add_argument('--no-record', action='store_true', help='no bag, no report')
    p.add_argument(
        '--video',
        action='store_true',
        help='also write the mission video (H.264 MP4, overlay) beside the report',
    )
    p.add_argument(
        '--no-viewer',
        action='store_true',
        help='no Foxglove live view (default: on, ws://127.0.0.1:8765)',
    )
    p.add_argument('--verbose', action='store_true', help='show the graph log live')
    p.add_argument(
        '--isolated',
        action='store_true',
        help='use a random ROS_DOMAIN_ID (no cross-talk with other graphs)',
    )
    return p


@dataclass(frozen=True)
class DemoPlan:
    """What the options make of a mission: the profile's spec, goal [m] (None: exp61),
    simulated seconds to watch, the output directory, the graph's commands and ptys."""

    spec: dict
    goal: tuple[float, float] | None
    timeout: float
    out: Path
    graph_cmds: list[Command]
    ptys: list[LinkedPtyPair]


def _plan(args: argparse.Namespace) -> DemoPlan:
    """The mission's plan from the options; DemoUsageError when it cannot run."""
    spec = dict(MISSIONS[args.mission])
    if args.real_time and args.mission == 'exp62':
        spec['profile'] = 'sim'
    out = Path(args.out or f'out/{args.mission}-{time.strftime("%Y%m%d-%H%M%S")}')
    if out.exists() and any(out.iterdir()):
        raise DemoUsageError(f'{out} exists and is not empty; choose another --out')
    params = list(args.param)
    if args.mission == 'exp61':
        params = [
            f'sim.initial_weights:={EXP61_WEIGHTS}',
            'sim.initial_orientation:=paper_6_1',
            *params,
        ]
    variables = {} if args.no_viewer else {'viewer': 'on'}
    try:
        graph_cmds, ptys = graph_commands(spec['profile'], params, variables)
    except ProfileError as exc:
        raise DemoUsageError(str(exc)) from None
    goal = tuple(args.goal) if args.goal else spec['goal']
    return DemoPlan(spec, goal, args.timeout or spec['timeout'], out, graph_cmds, ptys)


def main(argv: list[str] | None = None) -> int:
    args = make_parser().parse_args(argv)
    if args.mission == 'arena':
        from .demo_arena import run_arena

        return run_arena(args, [sys.executable, str(MISSION), 'record'])
    try:
        plan = _plan(args)
    except DemoUsageError as exc:
        print(f'demo: {exc}', file=sys.stderr)
        return 2
    spec, goal, out = plan.spec, plan.goal, plan.out
    out.mkdir(parents=True, exist_ok=True)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('RCUTILS_COLORIZED_OUTPUT', '0')
    if args.isolated:
        # 1..19: outside the range the test harness leases (20..229, testing/glory_testing).
        os.environ['ROS_DOMAIN_ID'] = str(random.randint(1, 19))
    print(
        f'demo: mission {args.mission}, profile {spec["profile"]}, output {out}, '
        f'ROS_DOMAIN_ID={os.environ.get("ROS_DOMAIN_ID", "0")}',
        flush=True,
    )

    interrupted = StopFlag().event
    # with the Glory DDS profile, which the children inherit (large frames via shared memory)
    rclpy = init_ros()
    py = sys.executable
    bag = out / 'bag'
    groups: dict[str, ProcessGroup] = {}
    watcher = None
    run = None
    try:
        watcher = Watcher(rclpy)
        run = _run(
            args, plan, watcher, groups, interrupted, [py, str(MISSION), 'record', str(bag)]
        )
    finally:
        stop_groups(groups, watcher, interrupted)
        rclpy.try_shutdown()
    if run is None:
        return 1
    ok, result = run
    if interrupted.is_set():
        print('demo: interrupted', file=sys.stderr)
    if 'recorder' in groups and (bag / 'metadata.yaml').exists():
        result.update(_report(bag, out, args, goal))
    _print_result(result, out)
    return 0 if ok and not interrupted.is_set() else 1


def _run(
    args: argparse.Namespace,
    plan: DemoPlan,
    watcher: Watcher,
    groups: dict[str, ProcessGroup],
    interrupted: threading.Event,
    record_argv: list[str],
) -> tuple[bool, dict] | None:
    """Recorder, graph, mission; (ok, figures), or None when it could not run (said why)."""
    t_wall0 = time.monotonic()
    if not args.no_record:
        if args.images:
            record_argv = [*record_argv, '--images', args.images]
        recorder = groups['recorder'] = start_recorder(record_argv, plan.out, args.verbose)
        wait_until(
            lambda: recorder.saw('mission record: ready') or not recorder.alive(), 60, interrupted
        )
        if not recorder.alive():
            print(f'demo: the recorder failed:\n{recorder.tail()}', file=sys.stderr)
            return None
    log = LogSink(plan.out / 'graph.log', args.verbose)
    runner = groups['graph'] = ProcessGroup('graph', plan.graph_cmds, log, plan.ptys)
    print(f'demo: graph starting (log: {runner.log.path})', flush=True)
    if not _graph_up(args, runner, watcher, interrupted, t_wall0):
        return None
    if plan.goal is None:
        return watch_free(watcher, runner, plan.timeout, interrupted)
    # The goal only once this script hears the planner: its clock starts on the planner's
    # statuses, so the status subscription must have matched first.
    if not wait_until(watcher.status_matched, 30, interrupted):
        print('demo: no /glory/planner/status within 30 s', file=sys.stderr)
        return None
    watcher.expect_goal(plan.goal)
    need = 2 + ('recorder' in groups)  # planner, markers, recorder
    x, y = plan.goal
    sent, text = send_goal(watcher.node, x, y, subscribers=need, timeout=30.0, stop=interrupted)
    if not sent:
        print(f'demo: goal: {text}', file=sys.stderr)
        return None
    print(f'demo: goal {text}', flush=True)
    return watch_goal(
        watcher, runner, plan.goal, plan.timeout, args.tolerance, interrupted, args.wall_timeout
    )


def start_recorder(argv: list[str], out: Path, verbose: bool) -> ProcessGroup:
    """``mission.py record`` under a Supervisor, logging to ``out/recorder.log``, in the
    profiles' ``display`` scheduling class (below the control path, as the viewer)."""
    display = next(iter(load_profiles().values())).classes.get('display', SchedClass())
    rec = Command('recorder', tuple(argv), {}, 'fail', scheduling=display)
    return ProcessGroup('recorder', [rec], LogSink(out / 'recorder.log', verbose))


def _graph_up(
    args: argparse.Namespace,
    runner: ProcessGroup,
    watcher: Watcher,
    interrupted: threading.Event,
    t_wall0: float,
) -> bool:
    """Wait for the first tracked pose (and say whether the live view came up)."""
    up = wait_until(
        lambda: watcher.pose is not None or not runner.alive(), args.startup_timeout, interrupted
    )
    if not runner.alive():
        print(f'demo: the graph stopped during start-up:\n{runner.tail()}', file=sys.stderr)
        return False
    if not up:
        print(
            f'demo: no tracked pose on /glory/pose within {args.startup_timeout:g} s',
            file=sys.stderr,
        )
        return False
    print(f'demo: graph up after {time.monotonic() - t_wall0:.1f} s', flush=True)
    if not args.no_viewer:
        if wait_until(lambda: runner.saw('viewer ready'), 10, interrupted):
            print('demo: live view ws://127.0.0.1:8765, open it in Foxglove', flush=True)
        else:
            print('demo: no live view (the viewer did not start; see the graph log)', flush=True)
    return True


def stop_groups(
    groups: dict[str, ProcessGroup], watcher: Watcher | None, interrupted: threading.Event
) -> None:
    """Stop the graph, then the recorder (closing the bag), then the watcher."""
    runner = groups.get('graph')
    if runner is not None:
        outcome = runner.stop()
        if outcome.exit_code and not interrupted.is_set():
            print(f'demo: the graph ended: {outcome.reason}:\n{runner.tail(8)}', file=sys.stderr)
    if 'recorder' in groups:
        groups['recorder'].stop()
    if watcher is not None:
        watcher.close()


def _report(bag: Path, out: Path, args: argparse.Namespace, goal: Any) -> dict:
    from glory_bag import BagError, summarize

    from .report import load_mission, plot_mission
    from .video import VideoError, write_mission_video

    res: dict[str, Any] = {}
    try:
        summary = summarize(bag, verify=False)
        res['bag'] = f'{bag} ({summary.size_bytes / 1e6:.1f} MB, {summary.message_count} msgs)'
        data = load_mission(bag)
        title = (
            f'Sec. 6.2: (0, 0) -> ({goal[0]:.2f}, {goal[1]:.2f}) m, closed loop'
            if goal
            else 'Sec. 6.1: fixed weights, motors steady'
        )
        start = None if goal else EXP61_START
        metrics = plot_mission(
            data, out / 'report.png', title=title, start=start, tolerance=args.tolerance
        )
        res['report'] = str(out / 'report.png')
        res['report_metrics'] = metrics
        if goal:
            bag_time = bag_truth_mission_time(data, goal, args.tolerance)
            if bag_time is not None:
                res['bag_truth_mission_time_s'] = bag_time
        if args.video:
            try:
                v = write_mission_video(bag, out / 'mission.mp4')
                res['video'] = (
                    f'{out / "mission.mp4"} (H.264, {v["frames"]} frames, {v["fps"]:.1f} fps)'
                )
            except VideoError as exc:
                res['video'] = f'not written: {exc}'
    except BagError as exc:
        res['report_error'] = str(exc)
    return res


def _print_result(res: dict, out: Path) -> None:
    print('demo: result')
    for key in (
        'goal',
        'final_position_m',
        'final_error_m',
        'tracked_distance_remaining_m',
        'mission_time_sim_s',
        'planner_reached_sim_s',
        'bag_truth_mission_time_s',
        'clock_start',
        'mission_time_wall_s',
        'distance_from_start_m',
        'simulated_s',
        'final_speed_mps',
        'settled',
        'reached',
        'tolerance_m',
        'failure',
        'bag',
        'report',
        'video',
        'report_error',
    ):
        if key in res:
            v = res[key]
            if isinstance(v, float):
                v = f'{v:.4f}'
            elif isinstance(v, tuple):
                v = '(' + ', '.join(f'{x:.4f}' for x in v) + ')'
            print(f'  {key}: {v}')
    report = res.get('report_metrics') or {}
    if report.get('final_error_m') is not None:
        from .report import headline

        line = headline(report, res.get('tolerance_m', 0.02))
        print(f'demo: {line} (from the bag, as in report.png)', flush=True)
    elif 'final_error_m' in res:  # no bag: the live figures
        print(f'demo: final error {res["final_error_m"] * 100:.2f} cm (live)', end='')
        if 'mission_time_sim_s' in res:
            print(f', mission time {res["mission_time_sim_s"]:.2f} s (simulated, live)', end='')
        elif 'mission_time_wall_s' in res:
            print(f', mission time {res["mission_time_wall_s"]:.2f} s (wall)', end='')
        print(flush=True)
    if 'mission_time_sim_s' in res and 'bag_truth_mission_time_s' in res:
        printed, bag = res['mission_time_sim_s'], res['bag_truth_mission_time_s']
        print(
            f"demo: the bag's ground truth entered {res['tolerance_m'] * 100:g} cm of the goal "
            f'{bag:.2f} s after the goal; printed mission time {printed:.2f} s '
            f'(difference {printed - bag:+.2f} s)',
            flush=True,
        )
