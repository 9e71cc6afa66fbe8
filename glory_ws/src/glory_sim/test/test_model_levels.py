"""`static` (Eq. 2) vs `complete` (Eq. 1) model levels on a moving-weight manoeuvre.

The complete level adds the reaction of the weights' motion along the spokes. With no other
torque the angular momentum about the contact point stays ~0, so I_P w = -h_u with
h_u = sum m rho_k x u_k (u_k: weight velocity along its spoke): the ball counter-rotates by
theta = -int I_P^-1 h_u dt, computed here independently by quadrature.
"""

import math

from glory_common.rotations import quat_wxyz_to_matrix_tuple
from glory_sim.model import (
    SPOKES,
    Model,
    make_params,
    mass_properties,
    preset_quaternion,
)
import numpy as np
import pytest

N_STEPS = 150  # weight 2 outward at 100 steps/s for 1.5 s: 45 mm


def _run(p, level, n_total=300):
    m = Model(p, level=level, quat=preset_quaternion('paper_6_1'), weight_positions=(0.13,) * 4)
    traj = []
    for i in range(n_total):
        if i < N_STEPS:
            assert m.apply_command((0, 1, 0, 0)).applied
        m.step()
        traj.append(m.position)
    return np.array(traj), m


def _predicted_reaction_shift(p):
    """Ball-centre displacement (m, world) from the reaction term alone (quadrature)."""
    q = preset_quaternion('paper_6_1')
    rm = np.array(quat_wxyz_to_matrix_tuple(q))
    R = p.shell_radius
    n_b = rm.T @ [0.0, 0.0, 1.0]
    d0 = np.array(Model(p, weight_positions=(0.13,) * 4).weight_positions)
    s2 = np.array(SPOKES[1])
    dt, sub, h = 0.01, 10, p.step_length
    theta = np.zeros(3)
    for k in range(N_STEPS * sub):
        frac = (k + 0.5) / sub
        n, x = int(frac), frac - int(frac)
        d = d0.copy()
        d[1] += h * (n + x * x * (3 - 2 * x))
        ddot = h * 6 * x * (1 - x) / dt
        mp = mass_properties(p, d)
        M, c, io = mp.mass, np.array(mp.com), np.array(mp.inertia_centre)
        dv = R * n_b
        ip = io + M * (
            (dv @ dv + 2 * dv @ c) * np.eye(3)
            - (np.outer(dv, dv) + np.outer(dv, c) + np.outer(c, dv))
        )
        hu = p.weight_mass * np.cross(dv + d[1] * s2, ddot * s2)
        theta -= np.linalg.solve(ip, hu) * dt / sub
    tw = rm @ theta
    return np.array([R * tw[1], -R * tw[0]])


def test_zero_gravity_only_the_reaction_moves_the_ball():
    p = make_params({'gravity': 0.0, 'rolling_resistance': 0.0, 'spin_damping': 0.0})
    st, _ = _run(p, 'static')
    co, m = _run(p, 'complete')
    assert np.abs(st).max() == 0.0  # Eq. (2): no gravity, no moment, no motion
    pred = _predicted_reaction_shift(p)
    assert np.linalg.norm(pred) > 2e-3  # a few mm: measurable
    assert co[N_STEPS - 1] == pytest.approx(pred, abs=0.01 * np.linalg.norm(pred))
    # once the weight stops the ball stops too (angular momentum about P back to ~0)
    assert np.linalg.norm(co[-1] - co[N_STEPS - 1]) < 1e-5
    assert math.hypot(*m.velocity[:2]) < 1e-5


def test_with_gravity_levels_differ_by_the_reaction_shift_only():
    p = make_params({'rolling_resistance': 0.0, 'spin_damping': 0.0})
    st, _ = _run(p, 'static')
    co, _ = _run(p, 'complete')
    pred = _predicted_reaction_shift(make_params({'gravity': 0.0}))
    travelled = np.linalg.norm(st[-1])
    diff = co[-1] - st[-1]
    assert travelled > 0.2
    # small where expected: the levels agree to ~1 % of the motion at 100 steps/s ...
    assert np.linalg.norm(diff) < 0.02 * travelled
    # ... and what differs is the reaction term's counter-rotation (within 15 %; the rest is
    # the half-step timing of the frozen weights in the static level)
    assert np.linalg.norm(diff - pred) < 0.15 * np.linalg.norm(pred)


def test_complete_level_energy_budget_with_moving_weights():
    """Frozen phases conserve energy in both levels; the motors' work changes it in between."""
    p = make_params({'rolling_resistance': 0.0, 'spin_damping': 0.0})
    for level in ('static', 'complete'):
        m = Model(
            p, level=level, quat=preset_quaternion('paper_6_1'), weight_positions=(0.13,) * 4
        )
        for _ in range(50):
            m.apply_command((0, 1, 0, 0))
            m.step()
        e0 = m.energy()
        for _ in range(300):
            m.step()
            assert abs(m.energy() - e0) < 1e-6 * abs(e0)
