"""Closed-loop proof in-process: glory_sim's model + tracker noise model + the planner.

Tracker model: 2 mm Gaussian position noise, 30 Hz, one frame of latency (stamped with the
capture time). The 50-mission table is bench/eval_missions.py; CI runs these.
"""

from dataclasses import replace
import math

from glory_planner.closed_loop import ClosedLoopConfig
from glory_planner.estimator import EstimatorConfig
from glory_planner.mission import (
    Blackout,
    CameraSpec,
    Decoy,
    Goal,
    MissionSpec,
    StopRequest,
    WorldSpec,
    disturbed_spec,
    run_mission,
)
from glory_planner.mission_figures import stop_figures
from glory_planner.outcomes import Phase
from glory_planner.planner import PlannerConfig
from glory_planner.robot import RobotConstants
import numpy as np
import pytest


@pytest.mark.parametrize('level', ['static', 'complete'])
def test_paper_mission_6_2_closed_loop(level):
    """Sec. 6.2: (0, 0) -> (1.6, 2.4) m at 100 steps/s (both glory_sim model levels)."""
    r = run_mission(
        MissionSpec(goal=(1.6, 2.4), duration=30.0, stop_when_settled=4.0, level=level)
    )
    assert r.invalid_commands == 0 and r.refused == 0
    assert r.final_error <= 0.01, r.final_error
    assert r.max_cross_track <= 0.03, r.max_cross_track
    # 15.6 s with the COM at the centre while driving, 16.0 s with it lowered 3 mm
    # (cruise_com_depth: the camera-loss brake's head start costs 2 % of the cruise speed)
    assert r.time_to_2cm <= 16.5, r.time_to_2cm
    assert r.phase[-1] == Phase.REACHED


@pytest.mark.parametrize('seed', [0, 1, 5, 17])  # 17: missed steps near a travel end
def test_disturbed_random_goals(seed):
    """COM offset 3 mm, floor slopes, camera noise + latency, 1% missed steps, 5 deg heading
    error, planner friction off by 50%."""
    spec = disturbed_spec(seed)
    assert spec.friction_factor in (0.5, 1.5) and abs(spec.heading_error) > math.radians(4.9)
    assert math.isclose(np.linalg.norm(spec.world.com_offset), 0.003)
    r = run_mission(spec)
    assert r.invalid_commands == 0 and r.refused == 0
    assert r.final_error <= 0.02, r.final_error
    assert r.max_cross_track <= 0.10, r.max_cross_track


def test_friction_estimate_is_not_biased_by_the_fix_noise():
    """At a steady cruise with 2 mm fixes the rolling resistance stays near the truth (the
    planner's friction the true one: Sec. 6.2 and 8 disturbed robots, 6 s). With its Jacobian
    column taken at the noisy velocity state it drifted up on all of them, median 18 % within
    6 s (Sec. 6.2: 0.98 for the true 0.77; 0.78 with 0.5 mm fixes), the COM bias and the floor
    disturbance compensating it (Estimator.regressor_velocity)."""
    specs = [MissionSpec(goal=(1.6, 2.4))]
    specs += [disturbed_spec(s, friction_factor=1.0) for s in range(1, 9)]
    ratios = []
    for spec in specs:
        r = run_mission(replace(spec, duration=6.0, stop_when_settled=0))
        ratios.append(r.friction_est / r.true_friction)
    assert abs(ratios[0] - 1.0) <= 0.1, ratios
    assert abs(float(np.median(ratios)) - 1.0) <= 0.05, ratios


@pytest.mark.parametrize('heading_error_deg', [0.0, 5.0])
def test_orientation_from_position_increments_survives_a_com_bias(heading_error_deg):
    """Field notes: integrating filtered velocity let the orientation error grow to ~90 deg
    with a 3 mm COM offset; integrating position increments keeps it small (no stripes)."""
    spec = MissionSpec(
        goal=(1.6, 2.4),
        world=WorldSpec(com_offset=(0.003, 0.0, 0.0)),
        duration=20.0,
        heading_error=math.radians(heading_error_deg),
        stop_when_settled=0,
    )
    r = run_mission(spec)
    assert r.final_error < 0.02
    assert r.orientation_error_max < math.radians(heading_error_deg + 6.0)


def test_sustainable_top_speed_matches_the_simulator():
    """The derived top speed (docs/planner.md) is what the simulated weights sustain:
    asked for it the ball holds it; asked for 10% more, the speed collapses. (cruise_fraction
    is at most 1: the 10 % more comes from telling the planner a friction 1.21 x lower.)"""
    rb = RobotConstants.from_params()
    v_derived = rb.sustainable_speed(100.0, 0.8)
    plateau = {}
    for frac in (1.0, 1.1):
        cfg = PlannerConfig(
            closed_loop=ClosedLoopConfig(
                cruise_fraction=1.0, cruise_speed_max=1.0, adaptive_cruise=False
            ),
            estimator=EstimatorConfig(pos_noise=1e-4),
        )
        spec = MissionSpec(
            start=(-0.3, -0.3),
            goal=(1.9, 2.7),
            duration=13.0,
            stop_when_settled=0,
            camera=CameraSpec(pos_noise=1e-4, latency_frames=0, rate=100.0),
            friction_factor=frac**-2,
        )
        r = run_mission(spec, cfg)
        v = np.hypot(*np.diff(r.true_xy, axis=0).T) * 100.0
        t = r.t[1:]
        plateau[frac] = float(np.median(v[(t > 5.0) & (t < 12.0)]))
    assert abs(plateau[1.0] - v_derived) <= 0.1 * v_derived, (plateau, v_derived)
    assert plateau[1.1] < 0.95 * v_derived, plateau


@pytest.mark.slow
def test_paper_mission_6_2_through_the_rendered_camera_and_the_tracker():
    """The same mission with glory_sim's renderer drawing each 30 Hz frame and glory_vision's
    tracker finding the ball and its stripes (one frame of latency)."""
    r = run_mission(
        MissionSpec(
            goal=(1.6, 2.4),
            duration=24.0,
            camera=CameraSpec(tracker='render'),
            stop_when_settled=2.0,
        )
    )
    assert r.invalid_commands == 0 and r.refused == 0
    assert r.frames_lost == 0
    assert r.final_error <= 0.01, r.final_error
    assert r.max_cross_track <= 0.03, r.max_cross_track
    assert r.time_to_2cm <= 16.0, r.time_to_2cm


@pytest.mark.slow
def test_disturbed_goal_through_the_rendered_camera():
    r = run_mission(disturbed_spec(2, camera=CameraSpec(tracker='render'), duration=30.0))
    assert r.final_error <= 0.02, r.final_error
    assert r.max_cross_track <= 0.10, r.max_cross_track


def test_new_goal_mid_mission_preempts():
    r = run_mission(MissionSpec(goal=(1.6, 2.4), events=(Goal(6.0, -0.2, 0.3),), duration=40.0))
    assert math.hypot(r.true_xy[-1, 0] + 0.2, r.true_xy[-1, 1] - 0.3) <= 0.01
    assert r.phase[-1] == Phase.REACHED and r.refused == 0


def test_stop_mid_mission_brakes_and_holds():
    r = run_mission(
        MissionSpec(
            goal=(1.6, 2.4), events=(StopRequest(7.0),), duration=20.0, stop_when_settled=0
        )
    )
    i = int(round(7.0 / 0.01))
    v = np.hypot(*np.diff(r.true_xy, axis=0).T) * 100.0
    assert v[i - 10] > 0.15  # it was cruising
    assert np.hypot(*(r.true_xy[-1] - r.true_xy[i])) < 0.4  # about v^2 / (2 a_brake)
    assert v[-100:].max() < 0.01  # and holds
    assert r.phase[-1] == Phase.HOLDING


def test_camera_loss_at_cruise_brakes_on_dead_reckoning():
    """Issue 13: the tracker lost at cruise -> the planner brakes on its own prediction
    (the loss brake: harder than a requested stop, the COM lowered) to rest and holds, also
    after dead_reckoning_time when the weights freeze (frozen weights at cruise let the ball
    roll on for 0.5 m and more). Figures measured: 0.213 m/s at the loss, at rest 1.79 s and
    0.241 m after it, 1.2 cm after rest (0.209 m/s, 1.83 s, 0.245 m, 3.0 cm before the
    friction estimate lost its noise bias; the cruise's COM lowered 3 mm, cruise_com_depth;
    before that: 0.295 m, 2.1 s, 4.1 cm); issue 13 asks 0.25 m, 4 s, 2 cm (the physical bound and
    what limits the drift: docs/planner.md, Faults)."""
    r = run_mission(
        MissionSpec(
            goal=(1.6, 2.4), events=(Blackout(7.0, 12.0),), duration=19.0, stop_when_settled=0
        )
    )
    f = stop_figures(r, 7.0)
    assert f.speed_at_event > 0.2
    assert f.time_to_rest <= 2.5
    assert f.distance_to_rest <= 0.27
    assert f.drift_after_rest <= 0.045
    k = int(np.searchsorted(r.t, 7.0))
    assert Phase.HOLDING in set(r.phase[k:].tolist())
    assert 'silent' in r.final_text


def test_low_confidence_fixes_are_not_used_and_count_as_camera_loss():
    """Issue 13 Sec. 6: at cruise every fix is replaced for 6 s by a stripeless decoy 1 m
    away (confidence 0.2 < min_pose_confidence 0.35): the planner does not take it for the
    ball (its estimate never jumps toward it), brakes as on a camera loss, reports it, and
    completes the mission when the ball's fixes return."""
    r = run_mission(
        MissionSpec(goal=(1.6, 2.4), duration=40.0, events=(Decoy(7.0, 6.0, 1.4, 0.4, 0.2),))
    )
    assert r.poses_low_confidence >= 170  # 6 s of fixes at 30 Hz
    assert np.max(np.hypot(*(r.est_xy - r.true_xy).T)) < 0.06
    f = stop_figures(r, 7.0)
    assert f.time_to_rest <= 3.0 and f.distance_to_rest <= 0.34
    k0, k1 = np.searchsorted(r.t, [7.5, 12.9])
    assert set(r.phase[k0:k1].tolist()) == {Phase.HOLDING}
    assert r.reached and r.final_error <= 0.01
    # the reason as the planner reported it during the decoy
    pl2 = run_mission(
        MissionSpec(
            goal=(1.6, 2.4),
            duration=10.0,
            stop_when_settled=0,
            events=(Decoy(7.0, 6.0, 1.4, 0.4, 0.2),),
        )
    )
    text = pl2.final_text
    assert 'low-confidence' in text and '0.20 < min_pose_confidence 0.35' in text, text


def test_camera_blackout_holds_then_resumes():
    r = run_mission(MissionSpec(goal=(1.6, 2.4), events=(Blackout(5.0, 1.5),), duration=35.0))
    assert Phase.HOLDING in set(r.phase.tolist())
    # 2.9 cm: the ball, braked with its COM lowered, deviates while it accelerates again
    assert r.final_error <= 0.01 and r.max_cross_track <= 0.035


@pytest.mark.parametrize('rate', [50.0, 200.0])
def test_other_step_rates(rate):
    """The gains scale with sqrt(rate): the mission also settles at 50 and 200 steps/s."""
    from glory_sim.model import make_params

    p = make_params({'max_step_rate': rate})
    r = run_mission(MissionSpec(step_rate=rate, duration=45.0), params=p)
    assert r.refused == 0
    assert r.final_error <= 0.01 and r.max_cross_track <= 0.03
    assert r.top_speed <= 1.1 * RobotConstants.from_params(p).sustainable_speed(rate, 0.8)
