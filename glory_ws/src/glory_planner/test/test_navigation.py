"""Navigation beyond one straight line (issue 15), in-process: goal requests and their bad
input, path smoothing and the speed profile, the arena, and missions through glory_sim's model
with the tracker model (waypoints, a path, a moving goal, cancel, the arena edge).

The evaluation table with every target is bench/eval_navigation.py; these assert behaviour.
"""

from dataclasses import replace
import math

from glory_planner.arena import Arena, ArenaError, default_arena
from glory_planner.goals import GoalKind, GoalRequest
from glory_planner.mission import (
    CircleTarget,
    Mission,
    MissionSpec,
    StopRequest,
    WorldSpec,
    disturbed_spec,
    run_mission,
)
from glory_planner.mission_figures import route_deviation
from glory_planner.outcomes import GoalError, Phase
from glory_planner.path import PathConfig, build_route
from glory_planner.planner import Planner, PlannerConfig
import numpy as np
import pytest


def ready(strategy='closed_loop'):
    pl = Planner(PlannerConfig(strategy=strategy))
    pl.on_pose(0.0, 0.5, 0.5, None, 0.0, 0.0)
    return pl


def waypoints(pts, frame='map', **kw):
    return GoalRequest(GoalKind.WAYPOINTS, tuple(map(tuple, pts)), (frame,) * len(pts), **kw)


def path(pts, frame='map', pose_frame='', **kw):
    return GoalRequest(
        GoalKind.PATH, tuple(map(tuple, pts)), (pose_frame,) * len(pts), path_frame=frame, **kw
    )


def figure_eight(cx=0.8, cy=1.2, a=0.8, laps=1, n=400):
    """Lemniscate of Gerono, 2a x a (1.6 m x 0.8 m), crossing at (cx, cy)."""
    t = np.linspace(0.0, 2.0 * math.pi * laps, n * laps + 1)
    return np.stack([cx + a * np.sin(t), cy + 0.5 * a * np.sin(2.0 * t)], axis=1)


BAD = [
    (waypoints([]), GoalError.EMPTY, 'given; send at least one'),
    (path([]), GoalError.EMPTY, 'given; send at least one'),
    (waypoints([(1.0, 1.0)], frame='odom'), GoalError.UNKNOWN_FRAME, "'odom' is unknown"),
    (waypoints([(1.0, 1.0)], frame=''), GoalError.UNKNOWN_FRAME, "frame '' is unknown"),
    (path([(1.0, 1.0), (1.2, 1.0)], frame='odom'), GoalError.UNKNOWN_FRAME, 'path frame'),
    (path([(1.0, 1.0), (1.2, 1.0)], frame=''), GoalError.UNKNOWN_FRAME, 'path frame'),
    (path([(1.0, 1.0), (1.2, 1.0)], pose_frame='odom'), GoalError.UNKNOWN_FRAME, 'pose 0'),
    (GoalRequest.pose(1.0, 1.0, ''), GoalError.UNKNOWN_FRAME, 'unknown'),  # action: no frame
    (waypoints([(1.0, 1.0), (math.nan, 1.0)]), GoalError.NOT_FINITE, 'waypoint 1'),
    (path([(1.0, 1.0), (math.inf, 1.0)]), GoalError.NOT_FINITE, 'not finite'),
    (GoalRequest.pose(1.0, -math.inf, 'map'), GoalError.NOT_FINITE, 'not finite'),
    (waypoints([(1.0, 1.0), (9.0, 1.0)]), GoalError.OUTSIDE_ARENA, 'waypoint 1'),
    (path([(1.0, 1.0), (1.0, -3.0)]), GoalError.OUTSIDE_ARENA, 'outside the arena'),
    (waypoints([(1.0, 1.0)] * 10**4), GoalError.TOO_MANY_POINTS, '10000 waypoints'),
    (path([(1.0, 1.0), (1.0005, 1.0), (1.0, 1.0)]), GoalError.DEGENERATE_PATH, 'within'),
    (GoalRequest.pose(1.0, 1.0, 'map', max_speed=-0.1), GoalError.INVALID_SPEED, 'max_speed'),
    (waypoints([(1.0, 1.0)], max_speed=math.nan), GoalError.INVALID_SPEED, 'max_speed'),
    (GoalRequest.pose(1.0, 1.0, 'map', tolerance=-1.0), GoalError.INVALID_TOLERANCE, 'tol'),
]


@pytest.mark.parametrize('req, error, words', BAD)
def test_bad_goals_are_refused_with_a_code_and_a_reason(req, error, words):
    pl = ready()
    res = pl.start_goal(req, 0.0)
    assert not res.accepted and res.error is error and words in res.reason, res
    assert pl.phase == Phase.REJECTED and words in pl.status(0.0).text
    assert pl.goals.goal is None and pl.goals.route is None
    assert not np.array([pl.step(0.01 * k) for k in range(10)]).any()


def test_a_bad_goal_while_a_path_runs_changes_nothing():
    pl = ready()
    assert pl.start_goal(path([(0.6, 0.5), (1.2, 0.9), (1.5, 1.5)]), 0.0).accepted
    for k in range(50):
        pl.step(0.01 * k)
    phase, text, gid = pl.phase, pl.text, pl.goals.goal_id
    res = pl.start_goal(waypoints([(1.0, 1.0), (9.0, 1.0)]), 0.5)
    assert not res.accepted and res.error is GoalError.OUTSIDE_ARENA
    assert (pl.phase, pl.text, pl.goals.goal_id) == (phase, text, gid)


def test_max_speed_above_the_sustainable_is_clipped_and_reported():
    pl = ready()
    res = pl.start_goal(GoalRequest.pose(1.5, 1.5, 'map', max_speed=5.0), 0.0)
    assert res.accepted and 'clipped' in res.note and 'clipped' in pl.text
    assert pl.goals.accepted.speed <= pl.strategy.cruise_speed + 1e-12
    res = pl.start_goal(GoalRequest.pose(1.5, 1.5, 'map', max_speed=0.05), 0.0)
    assert res.accepted and res.note == '' and pl.goals.accepted.speed == 0.05


def test_the_paper_strategy_refuses_paths_and_waypoints():
    pl = ready('paper')
    res = pl.start_goal(waypoints([(1.0, 1.0), (1.5, 1.0)]), 0.0)
    assert not res.accepted and res.error is GoalError.UNSUPPORTED
    assert pl.start_goal(GoalRequest.pose(1.0, 1.0, 'map'), 0.0).accepted


def test_repeated_points_are_merged_not_refused():
    pts = [(0.6, 0.6), (0.6, 0.6), (0.6005, 0.6), (1.2, 0.6), (1.2, 0.6), (1.2, 1.2)]
    r = build_route(np.array(pts), PathConfig(), 0.07, 0.25)
    assert r.merged == 3
    assert np.all(np.diff(r.s) > 0) and math.isclose(r.length, 1.2, rel_tol=0.05)


def test_corners_are_rounded_within_the_deviation_and_slowed():
    sq = np.array([[0.3, 0.7], [1.3, 0.7], [1.3, 1.7], [0.3, 1.7], [0.3, 0.7]])
    cfg = PathConfig()
    r = build_route(sq, cfg, 0.07, 0.25)
    for c in sq[1:-1]:
        d = np.min(np.hypot(*(r.xy - c).T))
        assert 0.5 * cfg.corner_deviation < d <= cfg.corner_deviation + 1e-9
    assert r.v_curve.max() == 0.25 and r.v_curve.min() < 0.1  # slowed at the corners
    # braking ahead of a corner: v^2 falls at most at brake_decel per metre
    assert np.all(np.diff(r.v_curve**2) >= -2 * 0.07 * np.diff(r.s) - 1e-9)
    # a densely sampled curve keeps its own curvature (no corner rounding of each vertex)
    a = np.linspace(0.0, math.pi, 200)
    arc = np.stack([1.0 + 0.5 * np.cos(a), 1.0 + 0.5 * np.sin(a)], axis=1)
    r = build_route(arc, cfg, 0.07, 0.25)
    assert np.allclose(np.abs(r.kappa[5:-5]), 2.0, rtol=0.02)


def test_waypoints_are_passed_within_a_quarter_of_the_tolerance_and_reversals_stop():
    pts = np.array([[0.5, 0.5], [1.5, 0.6], [0.6, 0.8], [0.7, 2.0]])
    r = build_route(pts, PathConfig(), 0.07, 0.25, corner_deviation=0.005)
    for c in pts:
        assert np.min(np.hypot(*(r.xy - c).T)) <= 0.005 + 0.001  # + the sampling
    assert any(abs(st - r.waypoint_s[1]) < 0.01 for st in r.stops)  # the reversal
    assert not any(abs(st - r.waypoint_s[2]) < 0.01 for st in r.stops)  # 80 deg: rolled


def test_arena_parameter_forms_and_the_camera_default():
    box = Arena.from_values([-0.4, 2.0, -0.4, 2.8])
    assert box.contains((0.0, 0.0)) and not box.contains((2.1, 0.0))
    assert math.isclose(box.clearance((0.0, 0.0)), 0.4)
    tri = Arena.from_values([0.0, 0.0, 2.0, 0.0, 0.0, 2.0])
    assert tri.contains((0.5, 0.5)) and not tri.contains((1.5, 1.5))
    for bad in ([0.0, 1.0, 2.0], [1.0, 0.0, 0.0, 1.0], [0, 0, 2, 0, 1, 0.5, 2, 2, 0, 2]):
        with pytest.raises(ArenaError):
            Arena.from_values(bad)
    cam = default_arena(0.29, 0.05)
    # the floor the camera sees minus the ball radius and the margin holds the old box
    assert all(cam.contains(p) for p in box.vertices)
    assert math.isclose(cam.shrunk(0.1).clearance((0.8, 1.2)), cam.clearance((0.8, 1.2)) - 0.1)


def test_the_arena_guard_brakes_before_the_edge_and_pushes_back_in():
    pl = ready()
    a = pl.arena
    x_edge = a.vertices[:, 0].max()
    v = pl.strategy.arena_guard(a, np.array([x_edge - 0.01, 1.2]), np.array([0.2, 0.0]))
    assert v[0] <= math.sqrt(2 * pl.cfg.closed_loop.edge_brake_decel * 0.01) + 1e-9
    v = pl.strategy.arena_guard(a, np.array([x_edge + 0.05, 1.2]), np.array([0.0, 0.0]))
    assert v[0] < -0.04  # outside: back in


def test_figure_eight_path_one_lap():
    r = run_mission(
        MissionSpec(
            start=(0.8, 1.2),
            request=path(figure_eight(), max_speed=0.15),
            duration=60.0,
            stop_when_settled=1.0,
        )
    )
    assert r.invalid_commands == 0 and r.refused == 0
    d = route_deviation(r.true_xy[r.t > 1.0], r.route)
    assert np.sqrt(np.mean(d**2)) <= 0.01 and d.max() <= 0.03, (np.sqrt(np.mean(d**2)), d.max())
    assert r.reached_time is not None and r.final_error <= 0.01


@pytest.mark.parametrize('stop', [False, True])
def test_disturbed_waypoint_tour(stop):
    rng = np.random.default_rng(101)
    wps = [(float(rng.uniform(-0.3, 1.9)), float(rng.uniform(-0.3, 2.7))) for _ in range(5)]
    spec = replace(
        disturbed_spec(1),
        request=waypoints(wps, tolerance=0.02, stop_at_waypoints=stop),
        duration=150.0,
        stop_when_settled=1.0,
    )
    tour = Mission(spec)
    r = tour.run()
    assert r.invalid_commands == 0 and r.refused == 0
    for w in wps:
        assert np.min(np.hypot(*(r.true_xy - np.array(w)).T)) <= 0.02, w
    pl = tour.planner
    assert pl.phase == Phase.REACHED and pl.goals.progress.reached == [0, 1, 2, 3, 4]
    v = np.hypot(*np.diff(r.true_xy, axis=0).T) * 100.0
    # rolling through: at speed past every waypoint but those at a reversal (sharp corners
    # are stops); stopping: at rest at each
    route = pl.goals.route
    for i, w in enumerate(wps[:-1]):
        near = np.hypot(*(r.true_xy[:-1] - np.array(w)).T) < 0.03
        at_stop = stop or np.min(np.abs(route.stops - pl.goals.progress.waypoint_s[i])) < 0.01
        assert (v[near].min() < 0.02) == at_stop, (i, v[near].min(), at_stop)


def test_moving_goal_is_followed_without_stop_and_go():
    lap = 2 * math.pi * 0.5 / 0.1
    spec = MissionSpec(
        start=(1.3, 1.2),
        target=CircleTarget(0.8, 1.2, 0.5, 0.1),
        duration=lap + 8.0,
        stop_when_settled=0,
    )
    r = run_mission(spec)
    tg = r.targets
    n = len(tg)
    err = np.hypot(*(r.true_xy[-n:] - tg).T)
    after = (r.t[-n:] - r.t[-n]) > lap * 0.6
    assert err[after].max() <= 0.05, err[after].max()
    v = np.hypot(*np.diff(r.true_xy[-n:], axis=0).T) * 100.0
    assert v[after[1:]].min() > 0.05  # no stop-and-go


def test_cancel_at_full_speed_brakes_within_the_braking_distance():
    r = run_mission(
        MissionSpec(
            goal=(1.6, 2.4), events=(StopRequest(7.0),), duration=18.0, stop_when_settled=0
        )
    )
    k = int(np.searchsorted(r.t, 7.0))
    v0 = float(np.hypot(*(r.true_xy[k] - r.true_xy[k - 1]))) * 100.0
    d = float(np.hypot(*(r.true_xy[-1] - r.true_xy[k])))
    assert v0 > 0.18 and d <= v0**2 / (2 * 0.07) + 0.05, (v0, d)
    assert r.phase[-1] == Phase.HOLDING


def test_goal_at_the_arena_edge_on_a_slope_toward_it_never_leaves():
    a = default_arena(0.29, 0.05)
    x_edge = a.vertices[:, 0].max()
    spec = MissionSpec(
        start=(1.0, 1.2),
        goal=(x_edge - 0.02, 1.2),
        duration=25.0,
        stop_when_settled=2.0,
        world=WorldSpec(floor_tilt=(math.radians(1.0), 0.0)),
    )
    r = run_mission(spec)
    assert min(a.clearance(p) for p in r.true_xy) >= 0.0
    assert r.final_error <= 0.01
