"""Physics invariants of glory_sim.model (frozen weights unless stated). Numbers, not shapes."""

import math

from glory_common.rotations import (
    quat_wxyz_from_axis_angle,
    quat_wxyz_multiply,
    quat_wxyz_rotate,
    quat_wxyz_to_matrix_tuple,
)
from glory_sim.model import (
    SPOKES,
    Model,
    make_params,
    mass_properties,
)
import numpy as np
import pytest

FREE = {'rolling_resistance': 0.0, 'spin_damping': 0.0}
EXP61 = (0.16, 0.21, 0.14, 0.08)  # Sec. 6.1 distances shifted by -0.10 m (docs)
DOWN1 = quat_wxyz_from_axis_angle((1.0, 0.0, 0.0), math.pi)  # spoke 1 pointing straight down


def _rot(q):
    return np.array(quat_wxyz_to_matrix_tuple(q))


def test_energy_drift_frozen_no_friction_10s():
    p = make_params(FREE)
    for q0, w0 in (
        ((math.sqrt(0.5), 0.0, 0.0, math.sqrt(0.5)), (0.0, 0.0, 0.0)),  # paper_6_1 from rest
        (quat_wxyz_from_axis_angle((0.3, 1.0, 0.2), 2.5), (1.5, -2.0, 4.0)),  # fast tumbling
    ):
        m = Model(p, quat=q0, omega=w0, weight_positions=EXP61)
        e0 = m.energy()
        worst = 0.0
        for _ in range(1000):
            m.step()
            worst = max(worst, abs(m.energy() - e0))
        assert worst / abs(e0) < 1e-6, worst / abs(e0)
        # it really moved (not a trivial rest state)
        assert math.hypot(*m.position) > 0.05


def test_no_slip_residual_and_orthonormal_orientation():
    p = make_params(FREE)
    m = Model(
        p,
        quat=quat_wxyz_from_axis_angle((1, 2, 3), 1.0),
        omega=(2.0, -1.0, 3.0),
        weight_positions=EXP61,
    )
    R = p.shell_radius
    prev = m.position
    for _ in range(500):
        m.step()
        rm = _rot(m.quat)
        assert np.abs(rm.T @ rm - np.eye(3)).max() < 1e-13
        # velocity of the shell's material point at the contact: v_O + w x (-R e_z) = 0
        v = np.array(m.velocity) + np.cross(np.array(m.omega), [0.0, 0.0, -R])
        assert np.abs(v).max() < 1e-15
        # displacement over the step matches the integrated no-slip velocity
        pos = m.position
        assert math.hypot(pos[0] - prev[0], pos[1] - prev[1]) < 0.01 * R * 6.0
        prev = pos
    # rolled path vs rotation: ball with isotropic inertia rolling straight keeps R*angle
    m = Model(p, weight_positions=(0.13, 0.13, 0.13, 0.13), omega=(0.0, 2.0, 0.0))
    for _ in range(300):
        m.step()
    ang = 2.0 * math.acos(min(1.0, abs(m.quat[0])))
    assert m.position[0] == pytest.approx(R * 2.0 * 3.0, rel=1e-12)
    assert ang == pytest.approx(2.0 * math.pi - 6.0, abs=1e-9)  # rotated 6 rad about y


def test_equal_weights_keep_rolling_velocity():
    p = make_params(FREE)
    rng = np.random.default_rng(3)
    for _ in range(3):
        axis = rng.normal(size=3)
        q0 = quat_wxyz_from_axis_angle(axis, rng.uniform(0, math.pi))
        w0 = (rng.normal(), rng.normal(), 2.0 * rng.normal())
        m = Model(p, quat=q0, omega=w0, weight_positions=(0.17, 0.17, 0.17, 0.17))
        v0 = m.velocity
        for _ in range(1000):
            m.step()
        assert np.allclose(m.velocity, v0, atol=1e-12)
        assert np.allclose(m.omega, w0, atol=1e-12)


def _routh_setup():
    p = make_params(FREE)
    d = Model(p, weight_positions=(0.21, 0.05, 0.05, 0.05)).weight_positions  # on the grid
    mp = mass_properties(p, d)  # one moved weight: symmetric about spoke 1
    ig = np.array(mp.inertia_com)
    e3 = np.array(SPOKES[0])
    i3 = e3 @ ig @ e3
    ev = np.linalg.eigvalsh(ig)
    i1 = ev[np.argmax(np.abs(ev - i3))]
    # symmetric body: the two transverse moments are equal
    assert np.sort(np.abs(ev - i3))[1] == pytest.approx(np.abs(ev - i3).max(), rel=1e-12)
    return p, d, mp, ig, e3, i1, i3


def test_routh_sphere_integrals_conserved():
    """Energy, Jellett J = (I_G w).a and Routh D = w3 sqrt(I1 I3 + M I1 |a x e3|^2 +
    M I3 (a.e3)^2), a = centre of mass -> contact (Lynch & Bustamante 2009)."""
    p, d, mp, ig, e3, i1, i3 = _routh_setup()
    M, R, c = mp.mass, p.shell_radius, np.array(mp.com)
    m = Model(
        p,
        quat=quat_wxyz_from_axis_angle((1, 0.3, 0), 2.0),
        weight_positions=d,
        omega=(1.0, -0.5, 3.0),
    )

    def integrals():
        wb = np.array(m.omega_body)
        n = _rot(m.quat).T @ np.array([0.0, 0.0, 1.0])
        a = -(R * n + c)
        jel = (ig @ wb) @ a
        rou = (wb @ e3) * math.sqrt(
            i1 * i3 + M * i1 * np.sum(np.cross(a, e3) ** 2) + M * i3 * (a @ e3) ** 2
        )
        return np.array([m.energy(), jel, rou])

    i0 = integrals()
    assert abs(i0[1]) > 0.1 and abs(i0[2]) > 0.1  # non-trivial values
    worst = np.zeros(3)
    n_tilt = []
    for _ in range(1000):
        m.step()
        worst = np.maximum(worst, np.abs(integrals() - i0) / np.abs(i0))
        n_tilt.append((_rot(m.quat) @ e3)[2])
    assert worst.max() < 1e-9, worst
    assert max(n_tilt) - min(n_tilt) > 0.2  # the symmetry axis nutates: a real test


def test_small_oscillation_period_matches_formula():
    """omega_n^2 = M g a / (I_G + M (R - a)^2) (notes), centre of mass a below the centre."""
    p = make_params(FREE)
    d = Model(p, weight_positions=(0.21, 0.09, 0.09, 0.09)).weight_positions
    mp = mass_properties(p, d)
    M, R, g = mp.mass, p.shell_radius, p.gravity
    a = float(np.linalg.norm(mp.com))
    rd = _rot(DOWN1)
    for axis in ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0)):
        ig_axis = (rd @ np.array(mp.inertia_com) @ rd.T)[axis.index(1.0), axis.index(1.0)]
        period = 2 * math.pi / math.sqrt(M * g * a / (ig_axis + M * (R - a) ** 2))
        m = Model(
            p,
            quat=quat_wxyz_multiply(quat_wxyz_from_axis_angle(axis, 0.01), DOWN1),
            weight_positions=d,
        )
        k = axis.index(1.0)
        prev, ups = m.omega[k], []
        for _ in range(int(4.2 * period / 0.01)):
            m.step()
            cur = m.omega[k]
            if prev < 0.0 <= cur:
                ups.append(m.t - 0.01 * cur / (cur - prev))
            prev = cur
        measured = (ups[-1] - ups[0]) / (len(ups) - 1)
        assert measured == pytest.approx(period, rel=1e-3), (measured, period)


def test_default_rolling_resistance_decays_rocking_to_5pct_in_10s():
    p = make_params()  # defaults
    q_rest = _settled_exp61_quat()
    m = Model(p, quat=q_rest, weight_positions=EXP61)
    # kick a small rocking about a horizontal axis
    m = Model(p, quat=q_rest, weight_positions=EXP61, omega=(0.05, 0.0, 0.0))
    peaks = []
    prev2 = prev = abs(m.omega[0])
    t_peaks = []
    for _ in range(1200):
        m.step()
        cur = math.hypot(*m.omega[:2])
        if prev > prev2 and prev >= cur:
            peaks.append(prev)
            t_peaks.append(m.t - 0.01)
        prev2, prev = prev, cur
    # envelope exponent fitted over the peaks of |w_h| (twice per period)
    rate = -np.polyfit(t_peaks, np.log(peaks), 1)[0]
    ratio_10s = math.exp(-rate * 10.0)
    assert ratio_10s == pytest.approx(0.05, abs=0.006), ratio_10s


def _settled_exp61_quat():
    """Orientation that puts the Sec. 6.1 centre of mass straight below the centre."""
    c = np.array(mass_properties(make_params(), EXP61).com)
    c /= np.linalg.norm(c)
    axis = np.cross(c, [0.0, 0.0, -1.0])
    ang = math.acos(float(np.clip(c @ [0.0, 0.0, -1.0], -1, 1)))
    return quat_wxyz_from_axis_angle(axis, ang)


def test_integrator_is_fourth_order():
    p = make_params(FREE)

    def run(h):
        m = Model(
            p,
            quat=quat_wxyz_from_axis_angle((1, 2, 0), 1.7),
            omega=(1.0, 2.0, 3.0),
            weight_positions=EXP61,
            dt=h,
        )
        for _ in range(round(1.0 / h)):
            m.step()
        return np.array([*m.position, *m.omega])

    ref = run(0.0025)
    e1 = np.abs(run(0.02) - ref).max()
    e2 = np.abs(run(0.01) - ref).max()
    assert 10.0 < e1 / e2 < 24.0, e1 / e2  # 2^4 = 16


def test_gravity_moment_matches_eq4_and_sign():
    from glory_sim.model import gravity_moment

    p = make_params()
    q = quat_wxyz_from_axis_angle((0.2, 1.0, 0.5), 0.8)
    d = (0.2, 0.1, 0.07, 0.15)
    mom = gravity_moment(p, q, d)
    # Eq. (4): m_w g (-sum y_i, sum x_i, 0) with weight positions in the world frame
    pos = np.array(
        [quat_wxyz_rotate(q, tuple(di * np.array(s))) for di, s in zip(d, SPOKES, strict=True)]
    )
    eq4 = p.weight_mass * p.gravity * np.array([-pos[:, 1].sum(), pos[:, 0].sum(), 0.0])
    assert np.allclose(mom, eq4, atol=1e-12)
    # the ball rolls toward the side the centre of mass shifts to: +x offset -> w_y > 0
    m = Model(p, quat=q, weight_positions=d)
    m.step()
    cw = m.com_world()
    v = m.velocity
    assert v[0] * cw[0] + v[1] * cw[1] > 0.0


def test_friction_decay_rates_match_analytic():
    """Equal weights (isotropic, COM at the centre): spin decays as exp(-c_s t / I_O), a
    straight roll as exp(-c_r t / (I_O + M R^2))."""
    p = make_params()
    d = (0.15,) * 4
    mp = mass_properties(p, d)
    io = mp.inertia_centre[0][0]
    M, R = mp.mass, p.shell_radius
    m = Model(p, weight_positions=d, omega=(0.0, 0.0, 2.0))
    for _ in range(1000):
        m.step()
    assert m.omega[2] / 2.0 == pytest.approx(math.exp(-p.spin_damping * 10.0 / io), rel=1e-6)
    m = Model(p, weight_positions=d, omega=(0.0, 1.0, 0.0))
    for _ in range(1000):
        m.step()
    assert m.omega[1] == pytest.approx(
        math.exp(-p.rolling_resistance * 10.0 / (io + M * R * R)), rel=1e-6
    )
    # distance rolled = R * integral of omega
    expect = R * (io + M * R * R) / p.rolling_resistance * (1.0 - m.omega[1])
    assert m.position[0] == pytest.approx(expect, rel=1e-6)
