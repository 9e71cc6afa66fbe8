"""``scripts/demo.py``: the paper's missions end to end in the simulated graph.

``--mission exp62`` (Sec. 6.2): start the recorder, start the ``sim-lockstep`` graph (or with
``--real-time`` the ``sim`` graph) with the runner (simulator + rendered camera + tracker +
planner + markers, closed loop through the camera), send the goal
(1.6, 2.4) m, print the planner's phase and distance remaining live, stop on REACHED (or
REJECTED / timeout), stop everything, write the report PNG from the bag, print the final
error (ground truth) and the mission time. Exit 0 only when the goal was reached within the
tolerance (2 cm).

``--mission exp61`` (Sec. 6.1): the ``sim-free`` graph (no planner) with the weights fixed
at the scenario's positions; the ball rolls until its centre of mass is below its centre.
Prints the distance travelled; exit 0 when it has settled.

The processes (recorder, graph) run under ``supervisor.Supervisor``, as with bringup.py. The
mission clock starts at the goal's acceptance, ``PlannerStatus.goal_stamp`` (a planner that does
not fill it yet: the stamp of the first status naming the goal, said so in the output), and the
goal is sent only once this script's own status subscription has matched and received a status.
The mission time is the ground truth's (``/glory/sim/odom``) first entry within the tolerance
of the goal; after the run it is checked against the same figure from the bag.

Over 500 lines: both missions' whole script (options, the graph, the live progress, the
clock, the report) reads top to bottom in one place; the parts with logic of their own are
already out (``mission_clock``, ``supervisor``, ``report``, ``video``).
"""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path
import random
import sys
import threading
import time
from typing import Any

from glory_common.session import StopFlag, init_ros

from .bringup_cli import graph_commands
from .mission_cli.goal import send_goal
from .mission_clock import Watcher, bag_truth_mission_time, stamp_s
from .profiles import Command, ProfileError
from .resources import script_file
from .supervisor import Outcome, Supervisor, SupervisorOptions

MISSION = script_file('mission.py')
PHASES = ['IDLE', 'ACCELERATING', 'CRUISING', 'DECELERATING', 'REACHED', 'HOLDING', 'REJECTED']
REACHED, REJECTED = 4, 6
# Sec. 6.1 weights shifted into the travel (docs/dynamic_model.md; glory_sim scenarios/exp61)
EXP61_WEIGHTS = '[0.16,0.21,0.14,0.08]'
EXP61_START = (0.0, 0.0)  # the simulator's initial_position [m]
MISSIONS = {
    'exp62': dict(profile='sim-lockstep', goal=(1.6, 2.4), timeout=60.0),
    'exp61': dict(profile='sim-free', goal=None, timeout=20.0),
}


def make_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='demo.py', description=__doc__.split('\n\n')[1])
    p.add_argument('--mission', choices=sorted(MISSIONS), default='exp62')
    p.add_argument(
        '--real-time',
        action='store_true',
        help='exp62 in the real-time sim profile instead of sim-lockstep (where every frame '
        'is tracked and every step commanded, whatever the CPU load)',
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


class LogSink:
    """Where a supervisor's prefixed lines go: a log file, kept in memory, echoed if asked."""

    def __init__(self, path: Path, echo: bool) -> None:
        self.path = path
        self.lines: list[str] = []
        self._file = open(path, 'w')  # noqa: SIM115 - closed in close()
        self._echo = echo

    def write(self, text: str) -> None:
        if self._file.closed:  # a log thread still draining after stop()
            return
        self._file.write(text)
        for line in text.splitlines():
            self.lines.append(line)
            if self._echo:
                print(f'  | {line}', flush=True)

    def write_line(self, text: str) -> None:
        self.write(text + '\n')
        self.flush()

    def flush(self) -> None:
        if not self._file.closed:
            self._file.flush()

    def saw(self, text: str) -> bool:
        return any(text in line for line in list(self.lines))

    def tail(self, n: int = 15) -> str:
        return '\n'.join(self.lines[-n:])

    def close(self) -> None:
        self._file.close()


class Group:
    """Processes run by a Supervisor (polled from the main thread), with their log."""

    def __init__(self, name: str, commands: list, log: LogSink, relays: list = ()) -> None:
        self.name = name
        self.log = log
        self.relays = list(relays)
        self.outcome: Outcome | None = None
        self.supervisor = Supervisor(
            commands,
            SupervisorOptions(sigint_grace=10.0, sigterm_grace=2.0),
            out=log,
            err=log.write_line,
        )
        self.supervisor.start()

    def alive(self) -> bool:
        if self.outcome is None:
            self.outcome = self.supervisor.poll()
        return self.outcome is None

    def stop(self) -> Outcome:
        results = self.supervisor.stop_all()
        for relay in self.relays:
            relay.close()
        outcome = self.outcome or Outcome(0, 'stopped by the demo')
        outcome.results = results
        self.log.close()
        return outcome

    def saw(self, text: str) -> bool:
        return self.log.saw(text)

    def tail(self, n: int = 15) -> str:
        return self.log.tail(n)


def main(argv: list[str] | None = None) -> int:
    args = make_parser().parse_args(argv)
    spec = dict(MISSIONS[args.mission])
    if args.real_time and args.mission == 'exp62':
        spec['profile'] = 'sim'
    goal = tuple(args.goal) if args.goal else spec['goal']
    timeout = args.timeout or spec['timeout']
    out = Path(args.out or f'out/{args.mission}-{time.strftime("%Y%m%d-%H%M%S")}')
    if out.exists() and any(out.iterdir()):
        print(f'demo: {out} exists and is not empty; choose another --out', file=sys.stderr)
        return 2
    params = list(args.param)
    if args.mission == 'exp61':
        params = [
            f'sim.initial_weights:={EXP61_WEIGHTS}',
            'sim.initial_orientation:=paper_6_1',
            *params,
        ]
    try:
        graph_cmds, relays = graph_commands(
            spec['profile'], params, {} if args.no_viewer else {'viewer': 'on'}
        )
    except ProfileError as exc:
        print(f'demo: {exc}', file=sys.stderr)
        return 2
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
    recorder: Group | None = None
    runner: Group | None = None
    watcher = None
    ok = False
    result: dict[str, Any] = {}
    t_wall0 = time.monotonic()
    try:
        watcher = Watcher(rclpy)
        if not args.no_record:
            rec_argv = [py, str(MISSION), 'record', str(bag)]
            if args.images:
                rec_argv += ['--images', args.images]
            rec = Command('recorder', tuple(rec_argv), {}, 'fail')
            recorder = Group('recorder', [rec], LogSink(out / 'recorder.log', args.verbose))
            _wait(
                lambda: recorder.saw('mission record: ready') or not recorder.alive(),
                60,
                interrupted,
            )
            if not recorder.alive():
                print(f'demo: the recorder failed:\n{recorder.tail()}', file=sys.stderr)
                return 1
        runner = Group('graph', graph_cmds, LogSink(out / 'graph.log', args.verbose), relays)
        print(f'demo: graph starting (log: {runner.log.path})', flush=True)
        up = _wait(
            lambda: watcher.pose is not None or not runner.alive(),
            args.startup_timeout,
            interrupted,
        )
        if not runner.alive():
            print(f'demo: the graph stopped during start-up:\n{runner.tail()}', file=sys.stderr)
            return 1
        if not up:
            print(
                f'demo: no tracked pose on /glory/pose within {args.startup_timeout:g} s',
                file=sys.stderr,
            )
            return 1
        print(f'demo: graph up after {time.monotonic() - t_wall0:.1f} s', flush=True)
        if not args.no_viewer:
            if _wait(lambda: runner.saw('viewer ready'), 10, interrupted):
                print('demo: live view ws://127.0.0.1:8765, open it in Foxglove', flush=True)
            else:
                print(
                    'demo: no live view (the viewer did not start; see the graph log)', flush=True
                )
        if goal is None:
            ok, result = _watch_free(watcher, runner, timeout, interrupted)
        else:
            # The goal only once this script hears the planner: its clock starts on the
            # planner's statuses, so the status subscription must have matched first.
            if not _wait(watcher.status_matched, 30, interrupted):
                print('demo: no /glory/planner/status within 30 s', file=sys.stderr)
                return 1
            watcher.expect_goal(goal)
            need = 2 + (recorder is not None)  # planner, markers, recorder
            sent, text = send_goal(
                watcher.node, goal[0], goal[1], subscribers=need, timeout=30.0, stop=interrupted
            )
            if not sent:
                print(f'demo: goal: {text}', file=sys.stderr)
                return 1
            print(f'demo: goal {text}', flush=True)
            ok, result = _watch_goal(
                watcher, runner, goal, timeout, args.tolerance, interrupted, args.wall_timeout
            )
    finally:
        if runner is not None:
            outcome = runner.stop()
            if outcome.exit_code and not interrupted.is_set():
                print(
                    f'demo: the graph ended: {outcome.reason}:\n{runner.tail(8)}', file=sys.stderr
                )
        if recorder is not None:
            recorder.stop()
        if watcher is not None:
            watcher.close()
        rclpy.try_shutdown()
    if interrupted.is_set():
        print('demo: interrupted', file=sys.stderr)
    if recorder is not None and (bag / 'metadata.yaml').exists():
        result.update(_report(bag, out, args, goal))
    _print_result(result, out)
    return 0 if ok and not interrupted.is_set() else 1


def _wait(pred: Any, timeout: float, interrupted: threading.Event) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and not interrupted.is_set():
        if pred():
            return True
        time.sleep(0.05)
    return bool(pred())


def _progress(text: str, final: bool = False) -> None:
    if sys.stdout.isatty():
        print('\r' + text.ljust(100), end='\n' if final else '', flush=True)
    else:
        print(text, flush=True)


def _watch_goal(
    watcher: Watcher,
    runner: Group,
    goal: tuple,
    timeout: float,
    tol: float,
    interrupted: threading.Event,
    wall_timeout: float = 600.0,
) -> tuple[bool, dict]:
    """Follow the planner until REACHED (+1.5 s simulated to settle), REJECTED or timeout.

    The clock starts at the goal's acceptance (``Watcher.goal_start``); ``timeout`` is
    simulated time since then, so a slow machine in lockstep only takes longer;
    ``wall_timeout`` caps the wall time.
    """
    t0 = time.monotonic()
    reached_at = None
    reached_stamp = None
    last_print = 0.0
    said_source = False
    period = 0.25 if sys.stdout.isatty() else 1.0
    result: dict[str, Any] = {'goal': goal}
    while not interrupted.is_set():
        now = time.monotonic()
        st = watcher.status
        start = watcher.goal_start
        if start is not None and not said_source:
            said_source = True
            _progress(
                f'demo: mission clock starts at {start:.3f} s (simulated), from '
                f'{watcher.goal_start_source}',
                final=True,
            )
        sim_t = stamp_s(st) - start if st is not None and start is not None else 0.0
        if not runner.alive():
            _progress('demo: the graph stopped', final=True)
            print(runner.tail(), file=sys.stderr)
            result['failure'] = 'graph stopped'
            break
        if st is not None and now - last_print >= period:
            last_print = now
            name = PHASES[st.phase] if st.phase < len(PHASES) else str(st.phase)
            _progress(
                f'[{sim_t:5.1f} s sim, {now - t0:5.1f} s wall] {name:<13} distance remaining '
                f'{st.distance_remaining:6.3f} m  speed {st.speed:5.3f} m/s  '
                f'cross-track {st.cross_track:+.3f} m'
            )
        if st is not None and st.phase == REJECTED and start is None:
            _progress(f'demo: goal rejected: {st.text}', final=True)
            result['failure'] = f'rejected: {st.text}'
            break
        if st is not None and start is not None and st.phase == REACHED and reached_at is None:
            reached_at, reached_stamp = now, stamp_s(st)
            _progress(f'[{sim_t:5.1f} s sim, {now - t0:5.1f} s wall] REACHED', final=True)
        if reached_at is not None and (
            stamp_s(st) - reached_stamp >= 1.5 or now - reached_at >= 10.0
        ):  # record the settled ball
            break
        if sim_t > timeout or now - t0 > wall_timeout:
            what = f'{timeout:g} s simulated' if sim_t > timeout else f'{wall_timeout:g} s wall'
            _progress(f'demo: goal not reached within {what}', final=True)
            result['failure'] = f'timeout {what}'
            break
        time.sleep(0.05)
    truth = watcher.truth_xy()
    if truth is not None:
        result['final_error_m'] = math.hypot(truth[0] - goal[0], truth[1] - goal[1])
        result['final_position_m'] = truth
    if watcher.status is not None:
        result['tracked_distance_remaining_m'] = watcher.status.distance_remaining
    start = watcher.goal_start
    if start is not None:
        result['clock_start'] = watcher.goal_start_source
        entered = watcher.truth_reached(tol)
        if entered is not None:
            result['mission_time_sim_s'] = entered - start
        if reached_stamp is not None:
            result['planner_reached_sim_s'] = reached_stamp - start
    if reached_at is not None:
        result['mission_time_wall_s'] = reached_at - t0
    err = result.get('final_error_m', result.get('tracked_distance_remaining_m', math.inf))
    ok = reached_at is not None and err < tol
    result['reached'] = ok
    result['tolerance_m'] = tol
    return ok, result


def _watch_free(
    watcher: Watcher, runner: Group, duration: float, interrupted: threading.Event
) -> tuple[bool, dict]:
    """Watch ``duration`` s of SIMULATED time (odometry stamps); wall cap 4x + 30 s."""
    t0 = time.monotonic()
    wall_cap = 4 * duration + 30.0
    speeds: list[tuple[float, float]] = []  # (sim time, speed)
    last_print = 0.0
    sim_t = 0.0
    while not interrupted.is_set() and time.monotonic() - t0 < wall_cap:
        if not runner.alive():
            print(runner.tail(), file=sys.stderr)
            return False, {'failure': 'graph stopped'}
        now = time.monotonic()
        odom = watcher.odom
        if odom is not None and watcher.odom_first is not None:
            sim_t = stamp_s(odom) - stamp_s(watcher.odom_first)
            speeds.append((sim_t, watcher.truth_speed()))
            if sim_t >= duration:
                break
            if now - last_print >= (0.25 if sys.stdout.isatty() else 1.0):
                last_print = now
                b = odom.pose.pose.position
                dist = math.hypot(b.x - EXP61_START[0], b.y - EXP61_START[1])
                _progress(
                    f'[{sim_t:6.1f} s simulated] distance from start {dist:.3f} m  '
                    f'speed {watcher.truth_speed():.3f} m/s'
                )
        time.sleep(0.05)
    _progress('', final=True)
    if watcher.odom_first is None or watcher.odom is None:
        return False, {'failure': 'no ground truth odometry'}
    b = watcher.odom.pose.pose.position
    travelled = math.hypot(b.x - EXP61_START[0], b.y - EXP61_START[1])
    recent = [v for t, v in speeds if t > sim_t - 1.0]
    settled = bool(recent) and max(recent) < 0.005
    result = {
        'distance_from_start_m': travelled,
        'final_position_m': (b.x, b.y),
        'settled': settled,
        'final_speed_mps': watcher.truth_speed(),
        'simulated_s': sim_t,
    }
    if sim_t < duration:
        result['failure'] = f'only {sim_t:.1f} s simulated within {wall_cap:g} s'
    return settled and travelled > 0.05, result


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
    if 'final_error_m' in res:
        print(f'demo: final error {res["final_error_m"] * 100:.2f} cm', end='')
        if 'mission_time_sim_s' in res:
            print(f', mission time {res["mission_time_sim_s"]:.2f} s (simulated)', end='')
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
