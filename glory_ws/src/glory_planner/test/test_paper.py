"""The paper strategy (Sec. 5): omega profile, Eqs. (12)-(14), ratios, sort-and-select."""

import math

from glory_common.rotations import quat_wxyz_to_matrix
from glory_planner.mission import MissionSpec, run_mission
from glory_planner.motor import MOTOR_MOVEMENT
from glory_planner.outcomes import ProfilePhase
from glory_planner.paper import (
    OmegaProfile,
    ratios,
    select_status,
    weight_positions_world,
)
from glory_planner.robot import RobotConstants
from glory_sim.model import preset_quaternion
import numpy as np
import pytest


@pytest.mark.parametrize('theta', [0.5, 3.0, 9.94])
def test_omega_profile_area_is_distance_over_radius(theta):
    prof = OmegaProfile(theta, 0.4, 0.3, 0.5)
    assert math.isclose(prof.area(), theta, rel_tol=2e-3)
    assert prof.omega(0.0) == 0.0 and prof.omega(prof.duration + 1) == 0.0
    assert max(prof.omega(t) for t in np.linspace(0, prof.duration, 500)) <= 0.5 + 1e-12
    # phases of Fig. 5 in order
    names = [prof.phase(t) for t in np.linspace(0, prof.duration + 0.1, 300)]
    order = [n for i, n in enumerate(names) if i == 0 or n != names[i - 1]]
    assert order[0] is ProfilePhase.ACCELERATE and order[-1] is ProfilePhase.DONE


def test_triangular_profile_when_too_short_for_the_cruise():
    prof = OmegaProfile(0.2, 0.4, 0.4, 0.5)
    assert prof.t_cruise == 0.0 and prof.omega_peak < 0.5
    assert math.isclose(prof.area(), 0.2, rel_tol=2e-3)


def test_stop_at_decelerates_from_the_current_speed():
    prof = OmegaProfile(9.0, 0.4, 0.3, 0.5)
    w = prof.omega(5.0)
    prof.stop_at(5.0)
    assert math.isclose(prof.omega(5.0 + 1e-9), w, rel_tol=1e-6)
    assert math.isclose(prof.duration, 5.0 + w / 0.3, rel_tol=1e-9)
    assert prof.alpha(5.5) == -0.3


def test_weight_position_follows_eqs_12_to_14():
    rb = RobotConstants.from_params()
    R = quat_wxyz_to_matrix(preset_quaternion('paper_6_1'))
    pos = np.array([0.10, 0.15, 0.12, 0.20])
    wp = weight_positions_world(MOTOR_MOVEMENT, pos, R, rb.spokes, rb.step)
    assert wp.shape == (81, 4, 2)
    d_w = 0.06 / 200  # Eq. (12)
    for k in (0, 5, 40, 80):
        for n in range(4):
            x0, y0, z0 = pos[n] * (R @ rb.spokes[n])
            r = math.sqrt(x0 * x0 + y0 * y0 + z0 * z0)
            st = MOTOR_MOVEMENT[k, n]
            assert math.isclose(wp[k, n, 0], d_w * x0 / r * st + x0, abs_tol=1e-15)  # Eq. (13)
            assert math.isclose(wp[k, n, 1], d_w * y0 / r * st + y0, abs_tol=1e-15)  # Eq. (14)


@pytest.mark.parametrize('target', [(1.6, 2.4), (-1.0, 0.5), (0.7, -1.2), (-0.3, -0.9)])
def test_selection_points_the_com_at_the_target_in_every_quadrant(target):
    """Eq. (11) with the sign slip corrected: the weights' horizontal first moment turns
    toward (x, y), not (x, -y)."""
    rb = RobotConstants.from_params()
    R = quat_wxyz_to_matrix(preset_quaternion('paper_6_1'))
    t = np.array(target)
    steps = np.full(4, 434)
    for _ in range(300):
        pos = steps * rb.step
        wp = weight_positions_world(MOTOR_MOVEMENT, pos, R, rb.spokes, rb.step)
        sx, sy = wp[:, :, 0].sum(1), wp[:, :, 1].sum(1)
        k = select_status(sx, sy, t, 0.05, 6)
        steps = steps + MOTOR_MOVEMENT[k]
    wp = weight_positions_world(MOTOR_MOVEMENT[:1], steps * rb.step, R, rb.spokes, rb.step)
    s = wp[0].sum(axis=0)
    cos = s @ t / (np.linalg.norm(s) * np.linalg.norm(t))
    assert cos > 0.995
    A, B = ratios(np.array([s[0]]), np.array([s[1]]), t)
    assert math.isclose(A[0], B[0], rel_tol=0.1)  # corrected Eq. (11): A = B, both > 0
    assert A[0] > 0


def test_paper_mission_rolls_along_the_line_open_loop():
    r = run_mission(MissionSpec(strategy='paper', duration=25.0, stop_when_settled=0))
    assert r.invalid_commands == 0 and r.refused == 0
    assert r.max_cross_track < 0.03
    end = r.true_xy[-1]
    assert end @ np.array([1.6, 2.4]) / np.hypot(1.6, 2.4) > 2.0  # most of the 2.88 m


def test_the_literal_pseudocode_misses_the_status_that_fits():
    """Read literally, the pseudocode pairs A and B of different statuses: here status 2
    satisfies A = B exactly, the literal selection returns status 0 (A - B = 0.05), the
    intent-reading selection returns status 2."""
    from glory_planner.paper import select_status_literal

    A = np.array([1.0, 3.0, 2.0])
    B = np.array([0.95, 10.0, 2.0])
    assert select_status_literal(A, B) == 0
    target = np.array([1.0, 1.0])  # A = sum x / 1, B = sum y / 1
    assert select_status(A * 1.0, B * 1.0, target, 2.0, 3) == 2
