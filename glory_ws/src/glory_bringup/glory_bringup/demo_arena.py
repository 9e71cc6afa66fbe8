"""``demo.py --mission arena`` (``make demo-arena``): three robots rotate their places.

Issue 26: start the recorder (``mission.py record BAG --robots 3``: every robot's mission
topics and the arena's camera), the ``arena-lockstep`` graph with three robots (``--real-time``:
the ``arena`` graph) under the same `ProcessGroup` and `Supervisor` as ``demo.py``, wait for
every robot's tracked pose and an idle planner, then send each robot the start of the next
one (robot1 to robot2's, robot2 to robot3's, robot3 to robot1's) on ``/robotK/goal_pose``.
Each robot's phase and distance remaining are printed live; the mission ends when every
robot is REACHED (then 1.5 s of simulated time are still recorded), or one is REJECTED, or
at the timeout (simulated s after the goals, or the wall-clock cap). Then everything stops,
and from the one bag: one report per robot (``report.py``, as ``mission.py report BAG --robot
robotK``) and, with ``--video``, one video of the arena camera (``video.py``, no overlay).
The figures: per robot the final error (its ground truth ``/robotK/glory/sim/odom``, the
last sample) and the mission time (the goal's acceptance to the truth within the
tolerance), the closest approach of any two centres (the truth, step by step) and the wall
time. Exit 0 only when every goal was reached within the tolerance (2 cm).

The starts are the demo's arena file (config/arena_demo.yaml, `demo_arena`): the three
robots on one line down the middle of the floor, 0.9 m apart. The rotation then sends robot3
the whole line back against robot1 and robot2, who move up it: the paths meet in the middle,
and the planners let robot3 pass the other two there (its plan a detour round them, theirs
delayed where it passes). A ``--param arena_sim.arena_file:=FILE`` of the user's comes after
the demo's and wins (``''``: the simulator's default starts, a rectangle's corners, whose
rotation drives a triangle's sides that meet only at the starts).

The parts reused: `mission_clock.Watcher` (one per robot), `demo_watch.GoalFollower` (one per
robot), `process_group`, and demo.py's recorder and stop.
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
from .demo_watch import GoalFollower, progress, wait_until
from .mission_clock import Watcher
from .planner_phase import PlannerPhase, phase_name
from .process_group import LogSink, ProcessGroup
from .profiles import ProfileError, find_src_root, package_dir

ROBOTS = ('robot1', 'robot2', 'robot3')
DEMO_ARENA = 'arena_demo.yaml'  # in glory_bringup's config directory
PROFILE, REAL_TIME_PROFILE = 'arena-lockstep', 'arena'
TIMEOUT_S = 90.0  # simulated seconds after the goals (the rotation takes about 16 s)
IDLE = (PlannerPhase.HOLDING, PlannerPhase.REACHED)  # a robot of the arena without a goal
#: a REACHED counts once the robot was seen in one of these after its goal: an idle robot of
#: the arena says REACHED (its hold) until the planner sets it off, the new goal named already
MOVING = (PlannerPhase.ACCELERATING, PlannerPhase.CRUISING, PlannerPhase.DECELERATING)


def rotation_goals(starts: dict[str, tuple[float, float]]) -> dict[str, tuple[float, float]]:
    """Each robot's goal [m]: the start of the next one (the last one's: the first's)."""
    names = list(starts)
    return {r: starts[names[(k + 1) % len(names)]] for k, r in enumerate(names)}


def closest_approach(
    truths: dict[str, list[tuple[float, float, float]]],
) -> tuple[float, str, str, float] | None:
    """The smallest centre distance of two robots at one stamp [m], the pair and the stamp
    [s], over the ground-truth samples (stamp, x, y) every robot has; None without one."""
    by_stamp = {r: {round(t, 6): (x, y) for t, x, y in rows} for r, rows in truths.items()}
    common = set.intersection(*(set(v) for v in by_stamp.values())) if by_stamp else set()
    best = None
    names = list(by_stamp)
    for t in common:
        for i, a in enumerate(names):
            for b in names[i + 1 :]:
                d = math.dist(by_stamp[a][t], by_stamp[b][t])
                if best is None or d < best[0]:
                    best = (d, a, b, t)
    return best


def demo_arena() -> Path:
    """The demo's arena file (config/arena_demo.yaml: source tree, else the share directory)."""
    return package_dir('glory_bringup', find_src_root())[1] / DEMO_ARENA


def run_arena(args: argparse.Namespace, record_argv: list[str]) -> int:
    """The arena demo (module docstring); ``record_argv``: ``mission.py record`` and its
    python. Returns the exit code: 0 every goal within the tolerance, 1 not, 2 bad usage."""
    from .demo import start_recorder, stop_groups

    if args.goal:
        print('demo: --goal does not apply to --mission arena (the rotation)', file=sys.stderr)
        return 2
    out = Path(args.out or f'out/arena-{time.strftime("%Y%m%d-%H%M%S")}')
    if out.exists() and any(out.iterdir()):
        print(f'demo: {out} exists and is not empty; choose another --out', file=sys.stderr)
        return 2
    profile = REAL_TIME_PROFILE if args.real_time else PROFILE
    variables = {'robots': str(len(ROBOTS)), 'viewer': 'off' if args.no_viewer else 'on'}
    try:
        # the demo's starts first: a user's --param arena_sim.arena_file comes later and wins
        params = [f'arena_sim.arena_file:={demo_arena()}', *args.param]
        graph_cmds, ptys = graph_commands(profile, params, variables)
    except ProfileError as exc:
        print(f'demo: {exc}', file=sys.stderr)
        return 2
    out.mkdir(parents=True, exist_ok=True)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('RCUTILS_COLORIZED_OUTPUT', '0')
    if args.isolated:
        os.environ['ROS_DOMAIN_ID'] = str(random.randint(1, 19))  # outside the tests' range
    print(
        f'demo: mission arena ({len(ROBOTS)} robots rotate their places), profile {profile}, '
        f'output {out}, ROS_DOMAIN_ID={os.environ.get("ROS_DOMAIN_ID", "0")}',
        flush=True,
    )
    interrupted = StopFlag().event
    rclpy = init_ros()
    bag = out / 'bag'
    groups: dict[str, ProcessGroup] = {}
    watchers: dict[str, Watcher] = {}
    t_wall0 = time.monotonic()
    result: dict[str, Any] | None = None
    try:
        watchers = {r: Watcher(rclpy, r) for r in ROBOTS}
        if not args.no_record:
            argv = [*record_argv, str(bag), '--robots', str(len(ROBOTS))]
            if args.images:
                argv += ['--images', args.images]
            rec = groups['recorder'] = start_recorder(argv, out, args.verbose)
            wait_until(
                lambda: rec.saw('mission record: ready') or not rec.alive(), 60, interrupted
            )
            if not rec.alive():
                print(f'demo: the recorder failed:\n{rec.tail()}', file=sys.stderr)
                return 1
        runner = groups['graph'] = ProcessGroup(
            'graph', graph_cmds, LogSink(out / 'graph.log', args.verbose), ptys
        )
        print(f'demo: graph starting (log: {runner.log.path})', flush=True)
        result = _mission(args, runner, watchers, 'recorder' in groups, interrupted)
    finally:
        stop_groups(groups, None, interrupted)
        for w in watchers.values():
            w.close()
        rclpy.try_shutdown()
    if result is None:
        return 1
    result['wall_s'] = time.monotonic() - t_wall0
    if 'recorder' in groups and (bag / 'metadata.yaml').exists():
        result['reports'] = _reports(bag, out, args, result['goals'])
    _print_result(result, args.tolerance)
    if interrupted.is_set():
        print('demo: interrupted', file=sys.stderr)
    return 0 if result['ok'] and not interrupted.is_set() else 1


def _mission(
    args: argparse.Namespace,
    runner: ProcessGroup,
    watchers: dict[str, Watcher],
    recording: bool,
    interrupted: threading.Event,
) -> dict[str, Any] | None:
    """Graph up, the goals sent, followed until done; the figures, or None (said why)."""
    from .mission_cli.goal import send_goal

    def up() -> bool:
        return all(
            w.pose is not None and w.odom is not None and w.status is not None
            for w in watchers.values()
        ) and all(w.status.phase in IDLE for w in watchers.values())

    ready = wait_until(lambda: up() or not runner.alive(), args.startup_timeout, interrupted)
    if not runner.alive() or not ready:
        why = 'stopped during start-up' if not runner.alive() else 'not up in time'
        print(f'demo: the graph {why}:\n{runner.tail()}', file=sys.stderr)
        return None
    print(f'demo: graph up, every robot tracked and idle ({runner.log.path})', flush=True)
    if not args.no_viewer and wait_until(lambda: runner.saw('viewer ready'), 10, interrupted):
        print('demo: live view ws://127.0.0.1:8765, open it in Foxglove', flush=True)
    starts = {r: w.truth_xy() for r, w in watchers.items()}
    goals = rotation_goals(starts)
    for r, (x, y) in goals.items():
        watchers[r].expect_goal((x, y))
        sent, text = send_goal(
            watchers[r].node,
            x,
            y,
            topic=f'/{r}/goal_pose',
            subscribers=1 + recording,
            timeout=30.0,
            stop=interrupted,
        )
        if not sent:
            print(f'demo: {r}: goal: {text}', file=sys.stderr)
            return None
        print(f'demo: {r}: goal {text}', flush=True)
    timeout = args.timeout or TIMEOUT_S
    ok, followers = _follow(args, runner, watchers, timeout, interrupted)
    figures = _figures(watchers, followers, goals, args)
    return {'ok': ok and figures['all_reached'], 'goals': goals, 'starts': starts, **figures}


def _follow(
    args: argparse.Namespace,
    runner: ProcessGroup,
    watchers: dict[str, Watcher],
    timeout: float,
    interrupted: threading.Event,
) -> tuple[bool, dict[str, GoalFollower]]:
    """Every robot followed until all are done; (no failure, the followers)."""
    t0 = time.monotonic()
    followers = {r: GoalFollower(timeout, args.wall_timeout, t0) for r in watchers}
    done: dict[str, str | None] = {}  # robot -> its failure (None: reached)
    moved: set[str] = set()  # robots seen rolling towards their goal
    last_print = 0.0
    while not interrupted.is_set() and len(done) < len(watchers):
        now = time.monotonic()
        if not runner.alive():
            progress('demo: the graph stopped', final=True)
            print(runner.tail(), file=sys.stderr)
            return False, followers
        for r, w in watchers.items():
            if r in done:
                continue
            status = w.status
            if status is not None and w.goal_start is not None and status.phase in MOVING:
                moved.add(r)
            if status is not None and status.phase == PlannerPhase.REACHED and r not in moved:
                status = None  # still the REACHED of its idle hold, before it set off
            step = followers[r].step(status, w.goal_start, now)
            if step.reached:
                progress(f'demo: {r} REACHED', final=True)
            if step.failure is not None:
                progress(f'demo: {r}: {step.failure}', final=True)
            if step.done:
                done[r] = step.failure
        if any(f is not None for f in done.values()):
            break  # one REJECTED or out of time: the mission has failed
        if now - last_print >= (0.25 if sys.stdout.isatty() else 1.0):
            last_print = now
            progress(_live_line(watchers, followers, now - t0))
        time.sleep(0.05)
    ok = len(done) == len(watchers) and all(f is None for f in done.values())
    return ok, followers


def _live_line(watchers: dict[str, Watcher], followers: dict, wall: float) -> str:
    sim = max(followers[r].sim_time(w.status, w.goal_start) for r, w in watchers.items())
    parts = [
        f'{r} {phase_name(w.status.phase)} {w.status.distance_remaining:5.3f} m'
        for r, w in watchers.items()
        if w.status is not None
    ]
    return f'[{sim:5.1f} s sim, {wall:5.1f} s wall] ' + ' | '.join(parts)


def _figures(
    watchers: dict[str, Watcher], followers: dict[str, GoalFollower], goals: dict, args: Any
) -> dict[str, Any]:
    """Per robot: final error (truth), mission time, planner REACHED; the closest approach."""
    robots: dict[str, dict[str, Any]] = {}
    for r, w in watchers.items():
        f, goal, truth = followers[r], goals[r], w.truth_xy()
        fig: dict[str, Any] = {'goal': goal, 'final_error_m': math.dist(truth, goal)}
        entered = w.truth_reached(args.tolerance)
        if entered is not None and w.goal_start is not None:
            fig['mission_time_sim_s'] = entered - w.goal_start
        if f.reached_stamp is not None and w.goal_start is not None:
            fig['planner_reached_sim_s'] = f.reached_stamp - w.goal_start
        fig['reached'] = f.reached_wall is not None and fig['final_error_m'] < args.tolerance
        robots[r] = fig
    with_truth = {r: list(w.truth) for r, w in watchers.items()}
    ok = all(fig['reached'] for fig in robots.values())
    return {'robots': robots, 'closest': closest_approach(with_truth), 'all_reached': ok}


def _reports(bag: Path, out: Path, args: Any, goals: dict) -> dict[str, str]:
    """One report PNG per robot from the bag (and the arena camera's video): their lines."""
    from glory_bag import BagError

    from .report import headline, load_mission, plot_mission
    from .video import VideoError, write_mission_video

    lines: dict[str, str] = {}
    for r, (x, y) in goals.items():
        png = out / f'report_{r}.png'
        try:
            data = load_mission(bag, r)
            title = f'arena rotation: {r} to ({x:.2f}, {y:.2f}) m, lockstep'
            metrics = plot_mission(data, png, title=title, tolerance=args.tolerance)
            lines[r] = f'{png}: {headline(metrics, args.tolerance)}'
        except BagError as exc:
            lines[r] = f'no report: {exc}'
    if args.video:
        try:
            v = write_mission_video(bag, out / 'arena.mp4')
            lines['video'] = f'{out / "arena.mp4"} (H.264, {v["frames"]} frames, {v["fps"]} fps)'
        except VideoError as exc:
            lines['video'] = f'not written: {exc}'
    return lines


def _print_result(res: dict[str, Any], tol: float) -> None:
    print('demo: result')
    for r, fig in res.get('robots', {}).items():
        parts = [
            f'goal ({fig["goal"][0]:.3f}, {fig["goal"][1]:.3f}) m',
            f'final error {fig["final_error_m"] * 100:.2f} cm (truth)',
        ]
        if 'mission_time_sim_s' in fig:
            parts.append(f'mission time {fig["mission_time_sim_s"]:.2f} s simulated')
        if 'planner_reached_sim_s' in fig:
            parts.append(f'planner REACHED after {fig["planner_reached_sim_s"]:.2f} s')
        parts.append('reached' if fig['reached'] else f'NOT reached within {tol * 100:g} cm')
        print(f'  {r}: ' + ', '.join(parts))
    closest = res.get('closest')
    if closest is not None:
        d, a, b, t = closest
        print(f'  closest approach: {d:.3f} m between centres ({a}-{b} at t = {t:.2f} s)')
    print(f'  wall time: {res["wall_s"]:.1f} s')
    for k, line in res.get('reports', {}).items():
        print(f'  report {k}: {line}')
    verdict = 'every goal reached' if res.get('ok') else 'NOT every goal reached'
    print(f'demo: {verdict} within {tol * 100:g} cm', flush=True)
