#!/usr/bin/env python3
"""Evaluation of navigation beyond one straight line (issue 15): prints the target table.

In-process closed loop (glory_sim's model + the tracker model, or --tracker render: glory_sim's
renderer + glory_vision's tracker), the planner as the node runs it:

- figure-eight: FollowPath on a lemniscate of Gerono 1.6 m x 0.8 m, 2 laps, max_speed
  0.15 m/s; cross-track = ground-truth distance to the given curve (after the first second);
- 1 m square rolling through the corners (FollowPath on the 5 corners): max deviation from
  the smoothed path, time against the time-optimal profile of that path (forward pass at
  accel_max, backward at brake_decel, the curvature limits and the cruise; path.time_optimal);
- 20 random waypoint tours of 5 waypoints, rolling through, every disturbance of the
  50-goal table (mission.disturbed_spec): tours passing every waypoint within 2 cm (ground
  truth);
- moving goal: /goal_pose at 10 Hz on a 0.5 m circle at 0.1 m/s; tracking error after the
  first lap, and the lag (mean along-track distance behind the goal);
- cancel at full speed (the Sec. 6.2 mission, stop at 7 s): distance from the cancel to
  rest against v^2 / 2 a_b + 5 cm;
- a goal 2 cm inside the arena edge with a uniform 1 deg floor slope toward it: the smallest
  ground-truth clearance to the arena.

Usage: bench/eval_navigation.py [--tours N] [--tracker model|render]
"""

from __future__ import annotations

import argparse
from dataclasses import replace
import math
import time

from glory_planner.arena import default_arena
from glory_planner.goals import GoalKind, GoalRequest
from glory_planner.mission import (
    CameraSpec,
    CircleTarget,
    Mission,
    MissionSpec,
    StopRequest,
    WorldSpec,
    disturbed_spec,
    run_mission,
)
from glory_planner.mission_figures import route_deviation
from glory_planner.path import time_optimal
import numpy as np


def path_request(pts: np.ndarray, max_speed: float = 0.0) -> GoalRequest:
    return GoalRequest(
        GoalKind.PATH,
        tuple(map(tuple, pts)),
        ('',) * len(pts),
        max_speed=max_speed,
        path_frame='map',
    )


def figure_eight(laps: int = 2, n: int = 400) -> np.ndarray:
    t = np.linspace(0.0, 2.0 * math.pi * laps, n * laps + 1)
    return np.stack([0.8 + 0.8 * np.sin(t), 1.2 + 0.4 * np.sin(2.0 * t)], axis=1)


def densify(pts: np.ndarray, k: int = 10) -> np.ndarray:
    f = np.linspace(0.0, 1.0, k, endpoint=False)
    d = np.diff(pts, axis=0)
    return np.concatenate([(pts[:-1] + fi * d) for fi in f] + [pts[-1:]])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--tours', type=int, default=20, help='random waypoint tours')
    ap.add_argument('--tracker', choices=('model', 'render'), default='model')
    args = ap.parse_args()
    tr = args.tracker
    cam = CameraSpec(tracker=tr)
    rows = []
    t_all = time.time()

    # figure-eight, 2 laps at 0.15 m/s
    lem = figure_eight()
    r = run_mission(
        MissionSpec(
            start=(0.8, 1.2),
            request=path_request(lem, 0.15),
            camera=cam,
            duration=120.0,
            stop_when_settled=1.0,
        )
    )
    d = route_deviation(r.true_xy[r.t > 1.0], densify(lem))
    rms, dmax = float(np.sqrt(np.mean(d**2))), float(d.max())
    v = np.hypot(*np.diff(r.true_xy, axis=0).T) * 100.0
    rows.append(
        (
            'figure-eight 1.6 m x 0.8 m, 2 laps, max_speed 0.15 m/s',
            'cross-track RMS <= 1 cm, max <= 3 cm',
            f'RMS {rms * 100:.2f} cm, max {dmax * 100:.2f} cm (median speed '
            f'{np.median(v):.3f} m/s, {r.reached_time - r.t_goal:.1f} s)',
            rms <= 0.01 and dmax <= 0.03,
        )
    )

    # 1 m square through the corners
    sq = np.array([[0.3, 0.7], [1.3, 0.7], [1.3, 1.7], [0.3, 1.7], [0.3, 0.7]])
    square = Mission(
        MissionSpec(
            start=(0.3, 0.7),
            request=path_request(sq),
            camera=cam,
            duration=60.0,
            stop_when_settled=1.0,
        )
    )
    r = square.run()
    goals = square.planner.goals
    dev = float(route_deviation(r.true_xy, goals.route.xy).max())
    cl = square.planner.cfg.closed_loop
    speed = min(square.planner.strategy.cruise_speed_cap(), goals.accepted.speed)
    t_opt = time_optimal(goals.route, speed, cl.accel_max, cl.brake_decel)
    t_run = r.reached_time - r.t_goal
    rows.append(
        (
            '1 m square, rolling through the corners',
            'max deviation from the smoothed path <= 3 cm; time <= 1.3 x time-optimal',
            f'max deviation {dev * 100:.2f} cm; {t_run:.2f} s = {t_run / t_opt:.2f} x '
            f'{t_opt:.2f} s',
            dev <= 0.03 and t_run <= 1.3 * t_opt,
        )
    )

    # random waypoint tours with all disturbances
    good, worst = 0, []
    for seed in range(args.tours):
        rng = np.random.default_rng(100 + seed)
        wps = [(float(rng.uniform(-0.3, 1.9)), float(rng.uniform(-0.3, 2.7))) for _ in range(5)]
        req = GoalRequest(GoalKind.WAYPOINTS, tuple(wps), ('map',) * 5, tolerance=0.02)
        spec = replace(
            disturbed_spec(seed), request=req, duration=150.0, stop_when_settled=1.0, camera=cam
        )
        r = run_mission(spec)
        dmin = max(float(np.min(np.hypot(*(r.true_xy - np.array(w)).T))) for w in wps)
        worst.append(dmin)
        good += dmin <= 0.02
    rows.append(
        (
            f'{args.tours} random 5-waypoint tours, all disturbances, rolling through',
            '>= 95 % of tours reach every waypoint within 2 cm',
            f'{good} of {args.tours} ({100.0 * good / args.tours:.0f} %); worst waypoint '
            f'pass {max(worst) * 100:.2f} cm, median tour worst '
            f'{np.median(worst) * 100:.2f} cm',
            good >= 0.95 * args.tours,
        )
    )

    # moving goal on a circle
    lap = 2.0 * math.pi * 0.5 / 0.1
    r = run_mission(
        MissionSpec(
            start=(1.3, 1.2),
            target=CircleTarget(0.8, 1.2, 0.5, 0.1),
            duration=2.0 * lap + 3.0,
            stop_when_settled=0,
            camera=cam,
        )
    )
    tg = r.targets
    n = len(tg)
    xy = r.true_xy[-n:]
    tt = r.t[-n:] - r.t[-n]
    err = np.hypot(*(xy - tg).T)
    after = tt > lap
    # lag: distance behind along the circle (angle difference x radius)
    ang_b = np.arctan2(xy[:, 1] - 1.2, xy[:, 0] - 0.8)
    ang_t = np.arctan2(tg[:, 1] - 1.2, tg[:, 0] - 0.8)
    lag = np.angle(np.exp(1j * (ang_t - ang_b))) * 0.5
    rows.append(
        (
            'moving goal on a 0.5 m circle at 0.1 m/s (/goal_pose at 10 Hz)',
            'tracking error <= 5 cm after the first lap',
            f'max {err[after].max() * 100:.2f} cm, mean {err[after].mean() * 100:.2f} cm; '
            f'lag {np.mean(lag[after]) * 100:.2f} cm = {np.mean(lag[after]) / 0.1:.2f} s',
            err[after].max() <= 0.05,
        )
    )

    # cancel at full speed
    r = run_mission(
        MissionSpec(
            goal=(1.6, 2.4),
            events=(StopRequest(7.0),),
            duration=18.0,
            stop_when_settled=0,
            camera=cam,
        )
    )
    k = int(np.searchsorted(r.t, 7.0))
    v0 = float(np.hypot(*(r.true_xy[k] - r.true_xy[k - 1]))) * 100.0
    dist = float(np.hypot(*(r.true_xy[-1] - r.true_xy[k])))
    bound = v0**2 / (2 * 0.07) + 0.05
    rows.append(
        (
            'cancel at full speed (Sec. 6.2 mission, at 7 s)',
            'stopped within v^2/2a_b + 5 cm',
            f'{v0:.3f} m/s -> at rest after {dist * 100:.1f} cm (bound {bound * 100:.1f} cm)',
            dist <= bound,
        )
    )

    # goal at the edge on a slope toward it
    a = default_arena(0.29, 0.05)
    x_edge = float(a.vertices[:, 0].max())
    r = run_mission(
        MissionSpec(
            start=(1.0, 1.2),
            goal=(x_edge - 0.02, 1.2),
            duration=25.0,
            stop_when_settled=2.0,
            world=WorldSpec(floor_tilt=(math.radians(1.0), 0.0)),
            camera=cam,
        )
    )
    c = min(a.clearance(p) for p in r.true_xy)
    rows.append(
        (
            'goal 2 cm inside the arena edge, 1 deg floor slope toward it',
            'never leaves the arena',
            f'closest {c * 100:.2f} cm inside; final error {r.final_error * 100:.2f} cm',
            c >= 0.0,
        )
    )

    print(
        f'Generated by `bench/eval_navigation.py --tours {args.tours} --tracker {tr}` '
        f'({time.time() - t_all:.0f} s).\n'
    )
    print('| mission | target | measured | met |')
    print('|---|---|---|---|')
    for m, tgt, got, ok in rows:
        print(f'| {m} | {tgt} | {got} | {"yes" if ok else "no"} |')


if __name__ == '__main__':
    main()
