#!/usr/bin/env python3
"""Several robots in one arena, in-process (issue 26, Proof): prints the tables.

Three robots (glory_sim models, each with its own disturbances: a 3 mm COM offset in a random
body direction, the 0.5 deg floor field, 1 % missed steps, its rolling resistance x0.8-1.25
that the planner does not know, +-5 deg heading error, the camera's noise: rendered image
noise through the tracker, or 2 mm with --truth-poses; one frame of latency), each with its
planner and its arena member (glory_planner.arena_plan), the reservations exchanged with
50 ms latency, contact from the truth (glory_sim.contact).
20 seeded goal sets whose paths cross, in turn:

- swap+cross: robots 1 and 2 swap, robot 3 crosses their line through its middle to the far
  side;
- rotation: each robot goes to the next one's start (a triangle);
- through the middle: the three starts on a circle, each goal the opposite point (all three
  through the centre).

Per set: contacts and the closest approach of two centres (truth), goals reached within
2 cm, the time until every goal is held within 2 cm against the same goals driven one robot
at a time (each alone in the arena, at the full single-robot cruise; their times summed),
the largest distance of a true centre from its reservation (the tracking margin e of the
proof) and the brakes and re-plans. Faults (on unless --no-faults): robot 2's planner lost
6 s after the goals in three of the sets (its stop sequence runs; the others treat it as an
obstacle and finish, or, where it rests in the way of their goals, end with the reason), and
in a set where it fails in nobody's goal (robot 2 along the top row, robot 1 crossing it);
the camera lost 6 s after the goals for 1.5 s in three sets (every robot must stop); each
stop distance beside the stop capsule L of its speed.

Identities (issue 26's Proof: swaps 0, unidentified frames counted): by default every camera
frame (30 Hz) is rendered as the arena graph renders it (glory_sim's OverheadRenderer: every
ball in one 800x600 image in its robot's stripes from glory_vision's arena_balls.yaml, image
noise 3 grey levels and a 3 px blur unless --image-noise / --image-blur) and run through
glory_vision's ArenaTracker (the core of arena_tracker_node.py); each robot's planner and the
others' members get the pose the tracker gave that robot one frame later, a robot it gave none
gets LOST (glory_planner.mission_arena_camera.TrackerIdentities). Scored frame by frame against
the truth of the capture: swaps (a pose given to robot i nearest the true centre of robot
j != i), unidentified frames (a robot given no pose) per robot, COASTING frames, the worst
distance of a pose from its robot's true centre. ``--truth-poses``: the old path for
comparison (each robot its true centre plus 2 mm of noise; nothing rendered). The camera's CPU
(rendering, tracking) is printed per frame.

Usage: bench/eval_arena.py [--sets N] [--start SEED] [--no-faults] [--no-alone] [--truth-poses]
       [--image-noise G] [--image-blur PX]
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, replace
import math
import statistics
import time

from glory_planner.arena import default_arena
from glory_planner.arena_plan.bounds import ArenaPlanConfig, SeparationBounds
from glory_planner.mission import MissionSpec, WorldSpec, run_mission
from glory_planner.mission_arena import (
    ArenaRobotSpec,
    ArenaSpec,
    CameraLost,
    PlannerLost,
    RobotGoal,
    run_arena,
)
from glory_planner.mission_arena_camera import (
    CameraFigures,
    IdentitySpec,
    NoiseModelIdentities,
    TrackerIdentities,
)
from glory_planner.mission_figures import stop_figures
from glory_sim.model import make_params
import numpy as np

KINDS = ('swap+cross', 'rotation', 'through the middle')
GOAL_TIME = 1.0  # s
NAMES = ('robot1', 'robot2', 'robot3')


@dataclass(frozen=True)
class GoalSet:
    seed: int
    kind: str
    starts: tuple[tuple[float, float], ...]
    goals: tuple[tuple[float, float], ...]


def _rot(a: float) -> np.ndarray:
    return np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])


def goal_set(seed: int) -> GoalSet:
    """A seeded set of crossing goals (module docstring), every point inside the arena with
    0.1 m to spare, starts >= 1.2 m and goals >= 0.9 m apart."""
    kind = KINDS[seed % len(KINDS)]
    rng = np.random.default_rng(7000 + seed)
    arena = default_arena(make_params().shell_radius, 0.05, '')
    while True:
        c = np.array([0.8, 1.2]) + rng.uniform(-0.15, 0.15, 2)
        R = _rot(rng.uniform(0.0, 2.0 * math.pi))
        if kind == 'swap+cross':
            a, b = rng.uniform(1.0, 1.2), rng.uniform(1.1, 1.4)
            s = [c + R @ (-a, 0.0), c + R @ (a, 0.0), c + R @ (0.0, b)]
            g = [s[1], s[0], c + R @ (0.0, -b)]
        elif kind == 'rotation':
            rho = rng.uniform(1.1, 1.3)
            s = [
                c + R @ (rho * math.cos(k * 2.0944), rho * math.sin(k * 2.0944)) for k in range(3)
            ]
            g = [s[1], s[2], s[0]]
        else:
            rho = rng.uniform(1.1, 1.3)
            ang = [k * 2.0944 + rng.uniform(-0.25, 0.25) for k in range(3)]
            s = [c + R @ (rho * math.cos(t), rho * math.sin(t)) for t in ang]
            g = [2.0 * c - p for p in s]
        pts = s + g
        if not all(arena.contains(p, 0.1) for p in pts):
            continue
        if min(_gaps(s)) < 1.2 or min(_gaps(g)) < 0.9:
            continue
        as_t = lambda ps: tuple((float(p[0]), float(p[1])) for p in ps)  # noqa: E731
        return GoalSet(seed, kind, as_t(s), as_t(g))


def _gaps(ps: list[np.ndarray]) -> list[float]:
    return [math.hypot(*(ps[i] - ps[j])) for i in range(len(ps)) for j in range(i + 1, len(ps))]


@dataclass(frozen=True)
class Disturbed:
    world: WorldSpec
    rr: float  # rolling resistance factor of the truth
    heading: float  # rad
    seed: int


def disturbed(seed: int, i: int) -> Disturbed:
    """Robot i's disturbances in set ``seed`` (module docstring)."""
    rng = np.random.default_rng(100 * seed + i)
    az = rng.uniform(0.0, 2.0 * math.pi)
    el = rng.uniform(-1.0, 1.0)
    h = math.sqrt(1.0 - el * el)
    off = 0.003 * np.array([math.cos(az) * h, math.sin(az) * h, el])
    world = WorldSpec(
        com_offset=tuple(float(v) for v in off),
        floor_max_slope=math.radians(0.5),
        missed_step_prob=0.01,
    )
    rr = float(rng.uniform(0.8, 1.25))
    heading = math.radians(float(rng.choice([-5.0, 5.0])))
    return Disturbed(world, rr, heading, 100 * seed + i)


def arena_spec(
    gs: GoalSet,
    events=(),
    duration: float = 150.0,
    identify: IdentitySpec | None = None,
) -> ArenaSpec:
    """Set ``gs`` as an arena mission; ``identify``: who gets which pose (None: the truth)."""
    robots = []
    for i, name in enumerate(NAMES):
        d = disturbed(gs.seed, i)
        robots.append(
            ArenaRobotSpec(
                name,
                gs.starts[i],
                gs.goals[i],
                world=d.world,
                rolling_resistance_factor=d.rr,
                heading_error=d.heading,
                seed=d.seed,
            )
        )
    return ArenaSpec(
        tuple(robots),
        duration=duration,
        goal_time=GOAL_TIME,
        events=events,
        identify=identify if identify is not None else NoiseModelIdentities(),
    )


def identities(args, seed: int) -> IdentitySpec:
    """The identity hook of the run: the tracker on rendered frames (noise seeded by the
    set), or the truth with --truth-poses."""
    if args.truth_poses:
        return NoiseModelIdentities()
    return TrackerIdentities(args.image_noise, args.image_blur, seed)


def alone_time(gs: GoalSet, i: int) -> float:
    """Robot i driven to its goal alone in the arena (its disturbances; the single-robot
    planner at its full cruise): time from the goal to within 2 cm for good (s)."""
    d = disturbed(gs.seed, i)
    nominal = make_params()
    params = make_params({'rolling_resistance': nominal.rolling_resistance * d.rr})
    spec = MissionSpec(
        goal=gs.goals[i],
        start=gs.starts[i],
        world=d.world,
        heading_error=d.heading,
        friction_factor=1.0 / d.rr,  # the planner knows the nominal rolling resistance
        seed=d.seed,
        duration=60.0,
    )
    r = run_mission(spec, params=params)
    return r.time_to_2cm - r.t_goal


def _fmt(x: float, nd: int = 2) -> str:
    return 'inf' if math.isinf(x) else f'{x:.{nd}f}'


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--sets', type=int, default=20, help='goal sets to run')
    ap.add_argument('--start', type=int, default=0, help='seed of the first goal set')
    ap.add_argument('--no-faults', action='store_true', help='skip the fault runs')
    ap.add_argument('--no-alone', action='store_true', help='skip the one-at-a-time runs')
    ap.add_argument(
        '--truth-poses',
        action='store_true',
        help='poses from the truth plus 2 mm of noise (no rendering, no tracker)',
    )
    ap.add_argument('--image-noise', type=float, default=3.0, help='grey levels (std)')
    ap.add_argument('--image-blur', type=int, default=3, help='blur kernel, px (odd; 0 = none)')
    args = ap.parse_args()
    if args.sets < 1:
        ap.error(f'--sets {args.sets}: give at least 1')
    t_all, cpu_all = time.time(), time.process_time()
    bounds = SeparationBounds(make_params().shell_radius, ArenaPlanConfig())
    c = bounds.config
    print(
        f'2R = {bounds.contact:.2f} m, kept {bounds.keep:.2f} m; reserved capsules >= '
        f'{bounds.separation:.2f} m apart (e {c.tracking_margin} m, m {c.stop_margin} m); '
        f'capsule L(v) = (v + {c.catch_up_speed}) {c.stop_reaction} s + (v + '
        f'{c.catch_up_speed})^2 / (2 {c.stop_decel}); reservations at <= '
        f'{c.schedule_speed_max} m/s\n'
    )
    how = (
        'poses: the truth + 2 mm noise (--truth-poses)'
        if args.truth_poses
        else f'poses: rendered frames (noise {args.image_noise:g}, blur {args.image_blur}) '
        'through the arena tracker, one frame late'
    )
    print(how + '\n')
    print(
        '| set | kind | contacts | closest m | reached (2 cm) | time s | alone, summed s | '
        'ratio | tracking max m | brakes / re-plans | plan CPU s | frames | swaps | '
        'unidentified frames r1/r2/r3 | coasting | worst pose error mm |'
    )
    print('|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|', flush=True)
    summary = _goal_sets(args, bounds)
    print()
    for line in summary:
        print(line)
    if not args.no_faults:
        print()
        _faults(args, bounds)
    print(f'\n(bench wall {time.time() - t_all:.0f} s, CPU {time.process_time() - cpu_all:.0f} s)')


def _goal_sets(args, bounds: SeparationBounds) -> list[str]:
    """Run the goal sets, printing each row as it ends; the summary lines."""
    contacts, closest, all_reached, ratios, times, track = 0, math.inf, 0, [], [], 0.0
    est = 0.0
    cams: list[CameraFigures] = []
    seeds = range(args.start, args.start + args.sets)
    for seed in seeds:
        gs = goal_set(seed)
        r = run_arena(arena_spec(gs, identify=identities(args, seed)))
        cams.append(r.camera)
        reached = sum(rr.reached for rr in r.robots)
        t_arena = r.makespan - GOAL_TIME
        alone = math.nan
        if not args.no_alone:
            alone = sum(alone_time(gs, i) for i in range(3))
        ratio = t_arena / alone if alone == alone and alone > 0 else math.nan
        brakes = sum(rr.counters['brakes'] for rr in r.robots)
        replans = sum(rr.counters['replans'] for rr in r.robots)
        tmax = max(rr.tracking_error_max for rr in r.robots)
        est = max(est, max(rr.estimate_error_max for rr in r.robots))
        cpu = sum(rr.counters.get('plan_cpu_ms', 0) for rr in r.robots) / 1000.0
        print(
            f'| {seed} | {gs.kind} | {len(r.contacts)} | {r.closest.distance:.3f} | '
            f'{reached} of 3 | {_fmt(t_arena, 1)} | {_fmt(alone, 1)} | {_fmt(ratio)} | '
            f'{tmax:.3f} | {brakes} / {replans} | {cpu:.1f} | {_identity_cells(r.camera)} |',
            flush=True,
        )
        contacts += len(r.contacts)
        closest = min(closest, r.closest.distance)
        all_reached += reached == 3
        track = max(track, tmax)
        if math.isfinite(t_arena):
            times.append(t_arena)
        if ratio == ratio and math.isfinite(ratio):
            ratios.append(ratio)
    n = args.sets
    summary = [
        f'{n} sets (seeds {seeds.start}-{seeds.stop - 1}): contacts {contacts} (target 0); '
        f'closest approach {closest:.3f} m '
        f'(kept >= {bounds.keep:.2f} m, contact < {bounds.contact:.2f} m); every goal within '
        f'2 cm in {all_reached} of {n}; tracking error max {track:.3f} m (margin '
        f'{bounds.config.tracking_margin} m), estimate from the truth max {est:.3f} m '
        f'(self_deviation {bounds.config.self_deviation} m + this <= the margin)',
        _identity_summary(cams),
    ]
    if times:
        summary.append(
            f'time to every goal: median {statistics.median(times):.1f} s, max '
            f'{max(times):.1f} s'
            + (
                f'; against one robot at a time: median ratio {statistics.median(ratios):.2f}, '
                f'max {max(ratios):.2f}'
                if ratios
                else ''
            )
        )
    return summary


def row_set(identify: IdentitySpec) -> tuple[ArenaSpec, str]:
    """A fault set where the robot that fails is in nobody's goal: robot2 rolls along the
    top row (planned first), robot1 crosses that row, robot3 crosses robot1's line lower down
    (the arena test's scene, here with every robot disturbed)."""
    robots = []
    for i, (name, start) in enumerate(
        zip(NAMES, ((0.8, 3.1), (-0.4, 2.0), (1.9, 0.3)), strict=True)
    ):
        d = disturbed(99, i)
        robots.append(
            ArenaRobotSpec(
                name,
                start,
                (2.0, 2.0) if name == 'robot2' else None,
                world=d.world,
                rolling_resistance_factor=d.rr,
                heading_error=d.heading,
                seed=d.seed,
            )
        )
    events = (RobotGoal(2.0, 'robot1', 0.8, -0.4), RobotGoal(2.0, 'robot3', -0.3, 0.3))
    spec = ArenaSpec(
        tuple(robots), duration=150.0, goal_time=GOAL_TIME, events=events, identify=identify
    )
    return spec, 'row'


def _others(r, dead: str) -> str:
    """The other robots' outcome: reached, or the reason they were not."""
    out = []
    for rr in r.robots:
        if rr.name == dead:
            continue
        if rr.reached:
            out.append(f'{rr.name} reached')
            continue
        last = rr.events[-1].text if rr.events else ''
        out.append(f'{rr.name}: {last[:110]}')
    return '; '.join(out)


def _faults(args, bounds: SeparationBounds) -> None:
    t_fault = GOAL_TIME + 6.0
    print(
        '| fault | set | robot | speed at the fault m/s | at rest after s | stop distance m | '
        'capsule L m | contacts | closest m | swaps / unidentified frames | the others |'
    )
    print('|---|---|---|---|---|---|---|---|---|---|---|')
    cases = [
        (
            arena_spec(goal_set(s), identify=identities(args, s)),
            f'{s} ({goal_set(s).kind})',
            t_fault,
        )
        for s in range(3)
    ]
    row, name = row_set(identities(args, 99))
    cases.append((row, name, 10.0))
    for spec, label, t in cases:
        r = run_arena(replace(spec, events=(*spec.events, PlannerLost(t, 'robot2'))))
        ids = f'{r.camera.swaps} / {r.camera.unidentified}'
        d = r.robot('robot2').death
        L = _capsule(bounds, d.speed_dead)
        print(
            f'| planner lost at {t:g} s | {label} | robot2 | {d.speed_dead:.3f} | '
            f'{_fmt(d.rest_time)} | {d.rest_distance:.3f} (after rest {d.after_rest:.3f}) | '
            f'{L:.3f} | {len(r.contacts)} | {r.closest.distance:.3f} | {ids} | '
            f'{_others(r, "robot2")} |',
            flush=True,
        )
    for seed in range(3):
        gs = goal_set(seed)
        r = run_arena(arena_spec(gs, (CameraLost(t_fault, 1.5),), identify=identities(args, seed)))
        ids = f'{r.camera.swaps} / {r.camera.unidentified}'
        for rr in r.robots:
            f = stop_figures(rr, t_fault)
            L = _capsule(bounds, f.speed_at_event)
            reached = sum(x.reached for x in r.robots)
            print(
                f'| camera lost 1.5 s at {t_fault:g} s | {seed} ({gs.kind}) | {rr.name} | '
                f'{f.speed_at_event:.3f} | {_fmt(f.time_to_rest)} | {f.distance_to_rest:.3f} | '
                f'{L:.3f} | {len(r.contacts)} | {r.closest.distance:.3f} | {ids} | '
                f'{reached} of 3 reached |'
            )


def _identity_cells(cam: CameraFigures) -> str:
    """frames | swaps | unidentified per robot | coasting | worst pose error (table cells)."""
    unid = '/'.join(str(r.unidentified) for r in cam.robots)
    coast = sum(r.coasting for r in cam.robots)
    return f'{cam.frames} | {cam.swaps} | {unid} | {coast} | {1e3 * cam.error_max:.1f}'


def _identity_summary(cams: list[CameraFigures]) -> str:
    """The identities over every set: swaps, unidentified frames per robot, the camera's CPU."""
    frames = sum(c.frames for c in cams)
    names = [r.robot for r in cams[0].robots]
    unid = ', '.join(
        f'{n} {sum(c.robots[k].unidentified for c in cams)}' for k, n in enumerate(names)
    )
    coast = sum(r.coasting for c in cams for r in c.robots)
    render = sum(c.render_cpu for c in cams)
    track = sum(c.track_cpu for c in cams)
    text = (
        f'identities over {frames} frames x {len(names)} robots: swaps '
        f'{sum(c.swaps for c in cams)} (frames with a swap {sum(c.swap_frames for c in cams)}; '
        f'target 0); unidentified frames {unid}; coasting {coast}; worst pose error '
        f'{1e3 * max(c.error_max for c in cams):.1f} mm; frames with a ball given to no robot '
        f'{sum(c.unidentified_ball_frames for c in cams)}'
    )
    if render + track > 0:
        text += (
            f'; camera CPU {render + track:.0f} s (rendering {1e3 * render / frames:.1f} ms, '
            f'tracking {1e3 * track / frames:.1f} ms per frame)'
        )
    return text


def _capsule(bounds: SeparationBounds, speed: float) -> float:
    """The stop capsule of a follower rolling at ``speed`` (m/s): L with w = speed."""
    c = bounds.config
    return speed * c.stop_reaction + speed * speed / (2.0 * c.stop_decel)


if __name__ == '__main__':
    main()
