"""Cross-check of glory_sim.model against an independent engine (MuJoCo, test-only).

MuJoCo model: a free-joint body with the SAME mass properties (mass, centre of mass, inertia
about it, from `mass_properties`), a sphere geom of radius R on a plane. Contact settings
chosen for rolling without slip: elliptic friction cone, friction 1.5 (condim 3: no
torsional or rolling friction, like the model without friction), impratio 10, 20 no-slip
solver iterations, stiff contact (solref 0.002 s, solimp 0.99/0.999/0.5 mm: < 0.1 mm
penetration), implicitfast integrator at 1 ms. Rolling resistance and spin damping, when
on, are applied to both as the same couple (xfrc_applied in MuJoCo).
"""

import math

from glory_common.rotations import quat_wxyz_from_axis_angle, quat_wxyz_multiply
from glory_sim.model import (
    Model,
    make_params,
    mass_properties,
    preset_quaternion,
)
import numpy as np
import pytest

mujoco = pytest.importorskip('mujoco')

EXP61 = (0.16, 0.21, 0.14, 0.08)


def _mj_model(p, weight_positions):
    mp = mass_properties(p, weight_positions)
    ig = np.array(mp.inertia_com)
    c = mp.com
    R = p.shell_radius
    xml = f"""
<mujoco>
  <option timestep="0.001" gravity="0 0 -{p.gravity}" cone="elliptic" impratio="10"
          noslip_iterations="20" integrator="implicitfast"/>
  <worldbody>
    <geom name="floor" type="plane" size="20 20 0.1" friction="1.5 0 0" condim="3"/>
    <body name="ball" pos="0 0 {R}">
      <freejoint/>
      <inertial pos="{c[0]} {c[1]} {c[2]}" mass="{mp.mass}"
                fullinertia="{ig[0, 0]} {ig[1, 1]} {ig[2, 2]} {ig[0, 1]} {ig[0, 2]} {ig[1, 2]}"/>
      <geom type="sphere" size="{R}" friction="1.5 0 0" condim="3" solref="0.002 1"
            solimp="0.99 0.999 0.0005" mass="0"/>
    </body>
  </worldbody>
</mujoco>"""
    return mujoco.MjModel.from_xml_string(xml)


def _mj_run(p, weight_positions, quat, seconds, friction, omega_k=None, omega=(0, 0, 0)):
    """Simulate in MuJoCo; return final (x, y), max relative slip after contact settles,
    integrated slip distance, path length, and zero-up-crossing times of omega[omega_k]."""
    m = _mj_model(p, weight_positions)
    d = mujoco.MjData(m)
    d.qpos[3:7] = quat
    d.qpos[2] = p.shell_radius - 2e-5  # start near the contact equilibrium
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, d.qpos[3:7])
    w0 = np.array(omega, dtype=float)
    d.qvel[3:] = rot.reshape(3, 3).T @ w0  # body-frame angular velocity
    d.qvel[:3] = np.cross(w0, [0.0, 0.0, d.qpos[2]])  # rolling start
    mujoco.mj_forward(m, d)
    bid = m.body('ball').id
    cr, cs = (p.rolling_resistance, p.spin_damping) if friction else (0.0, 0.0)
    h = m.opt.timestep
    slip_max = slip_int = path = 0.0
    ups = []
    prev = None
    for i in range(round(seconds / h)):
        # free joint: qvel[:3] world velocity of the centre, qvel[3:] body angular velocity
        mujoco.mju_quat2Mat(rot, d.qpos[3:7])
        w = rot.reshape(3, 3) @ d.qvel[3:]
        v = d.qvel[:3]
        d.xfrc_applied[bid, 3:] = (-cr * w[0], -cr * w[1], -cs * w[2])
        slip = math.hypot(v[0] - w[1] * d.qpos[2], v[1] + w[0] * d.qpos[2])
        if i * h > 0.05:
            slip_max = max(slip_max, slip / max(math.hypot(v[0], v[1]), 1e-3))
        slip_int += slip * h
        path += math.hypot(v[0], v[1]) * h
        if omega_k is not None:
            cur = w[omega_k]
            if prev is not None and prev < 0.0 <= cur:
                ups.append(i * h - h * cur / (cur - prev))
            prev = cur
        mujoco.mj_step(m, d)
    return d.qpos[:2].copy(), slip_max, slip_int, path, ups, d.qpos[2]


CASES = {
    'exp61': (EXP61, preset_quaternion('paper_6_1'), (0.0, 0.0, 0.0), 0.8),
    'spun_off_balance': (
        (0.21, 0.05, 0.12, 0.18),
        quat_wxyz_from_axis_angle((1, -2, 0.5), 2.2),
        (0.8, -1.2, 2.5),
        0.8,
    ),
}


@pytest.mark.parametrize('case', sorted(CASES))
def test_final_rest_position_within_1cm_and_no_slip(case):
    weights, q, omega, min_path = CASES[case]
    p = make_params()
    ours = Model(p, quat=q, weight_positions=weights, omega=omega)
    wp = ours.weight_positions
    for _ in range(2500):
        ours.step()
    assert math.hypot(*ours.velocity[:2]) < 2e-3  # at rest
    xy, slip_max, slip_int, path, _, z = _mj_run(p, wp, q, 25.0, friction=True, omega=omega)
    assert path > min_path  # it rolled out and rocked back and forth
    assert np.linalg.norm(xy - np.array(ours.position)) < 0.01
    # rolling without measurable slip: contact slip speed < 0.1 % of the rolling speed and
    # < 0.5 mm slipped in total over ~1 m of rolling (measured: 1.2e-4, 0.11 mm)
    assert slip_max < 1e-3, slip_max
    assert slip_int < 5e-4, slip_int
    assert abs(z - p.shell_radius) < 1e-4  # contact penetration < 0.1 mm


def test_oscillation_period_within_2pct():
    p = make_params({'rolling_resistance': 0.0, 'spin_damping': 0.0})
    wp = Model(p, weight_positions=(0.21, 0.09, 0.09, 0.09)).weight_positions
    down = quat_wxyz_from_axis_angle((1.0, 0.0, 0.0), math.pi)
    q = quat_wxyz_multiply(quat_wxyz_from_axis_angle((0.0, 1.0, 0.0), 0.05), down)
    ours = Model(p, quat=q, weight_positions=wp)
    prev, ups = ours.omega[1], []
    for _ in range(1500):
        ours.step()
        cur = ours.omega[1]
        if prev < 0.0 <= cur:
            ups.append(ours.t - 0.01 * cur / (cur - prev))
        prev = cur
    t_ours = (ups[-1] - ups[0]) / (len(ups) - 1)
    *_, ups_mj, _ = _mj_run(p, wp, q, 15.0, friction=False, omega_k=1)
    t_mj = (ups_mj[-1] - ups_mj[0]) / (len(ups_mj) - 1)
    assert len(ups) >= 2 and len(ups_mj) >= 2
    assert t_mj == pytest.approx(t_ours, rel=0.02), (t_mj, t_ours)


def _mj_moving(p, d0, profile, seconds):
    """MuJoCo ball whose four weights ride slide joints along the spokes, driven to follow
    profile(t) -> (d, d', d'') (4 each) by a stiff PD force with acceleration and gravity
    feed-forward. Returns final (x, y) and the worst tracking error, m."""
    from glory_sim.model import SPOKES
    from glory_sim.model.geometry import static_inertia

    ms = p.total_mass - 4 * p.weight_mass
    i_s = static_inertia(p)[0]
    R = p.shell_radius
    weights = ''.join(
        f'<body name="w{i}"><joint name="slide{i}" type="slide" axis="{s[0]} {s[1]} {s[2]}"/>'
        f'<inertial pos="{d0[i] * s[0]} {d0[i] * s[1]} {d0[i] * s[2]}" mass="{p.weight_mass}"'
        ' diaginertia="1e-9 1e-9 1e-9"/></body>'
        for i, s in enumerate(SPOKES)
    )
    motors = ''.join(f'<motor joint="slide{i}"/>' for i in range(4))
    xml = f"""<mujoco><option timestep="0.0005" gravity="0 0 -{p.gravity}" cone="elliptic"
      impratio="10" noslip_iterations="20" integrator="implicitfast"/><worldbody>
      <geom type="plane" size="20 20 0.1" friction="1.5 0 0" condim="3"/>
      <body name="ball" pos="0 0 {R}"><freejoint/>
      <inertial pos="0 0 0" mass="{ms}" diaginertia="{i_s} {i_s} {i_s}"/>
      <geom type="sphere" size="{R}" friction="1.5 0 0" condim="3" solref="0.002 1"
       solimp="0.99 0.999 0.0005" mass="0"/>{weights}</body></worldbody>
      <actuator>{motors}</actuator></mujoco>"""
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    d.qpos[3:7] = preset_quaternion('paper_6_1')
    d.qpos[2] = R - 2e-5
    mujoco.mj_forward(m, d)
    kp = 2e5
    kv = 2.0 * math.sqrt(kp * p.weight_mass)
    h = m.opt.timestep
    spokes = np.array(SPOKES)
    gvec = np.array([0.0, 0.0, -p.gravity])
    rot = np.zeros(9)
    err = 0.0
    for i in range(round(seconds / h)):
        r, rd, rdd = profile(i * h)
        mujoco.mju_quat2Mat(rot, d.qpos[3:7])
        g_along = spokes @ (rot.reshape(3, 3).T @ gvec)
        e = np.array(r) - np.array(d0) - d.qpos[7:11]
        err = max(err, float(np.abs(e).max()))
        d.ctrl[:] = (
            kp * e + kv * (np.array(rd) - d.qvel[6:10]) + p.weight_mass * (np.array(rdd) - g_along)
        )
        mujoco.mj_step(m, d)
    return d.qpos[:2].copy(), err


@pytest.mark.parametrize('cmd', [(0, 1, 0, 0), (0, 1, -1, 0)])
def test_moving_weights_match_complete_level(cmd):
    """An independent check of the Eq. (1) reaction terms: MuJoCo with the weights on slide
    joints lands within 0.3 mm of the complete level, while the static level is ~3 mm off."""
    p = make_params({'rolling_resistance': 0.0, 'spin_damping': 0.0})
    n_steps, h, T = 150, p.step_length, 0.01
    q = preset_quaternion('paper_6_1')
    d0 = Model(p, weight_positions=(0.13,) * 4).weight_positions
    finals = {}
    for level in ('static', 'complete'):
        m = Model(p, level=level, quat=q, steps=Model(p, weight_positions=d0).steps)
        for i in range(300):
            if i < n_steps:
                assert m.apply_command(cmd).applied
            m.step()
        finals[level] = np.array(m.position)

    def profile(t):
        k = int(t / T)
        if k >= n_steps:
            return (
                [a + c * n_steps * h for a, c in zip(d0, cmd, strict=True)],
                [0.0] * 4,
                [0.0] * 4,
            )
        x = t / T - k
        sg, sg1, sg2 = x * x * (3 - 2 * x), 6 * x * (1 - x) / T, (6 - 12 * x) / T**2
        return (
            [a + c * h * (k + sg) for a, c in zip(d0, cmd, strict=True)],
            [c * h * sg1 for c in cmd],
            [c * h * sg2 for c in cmd],
        )

    xy, err = _mj_moving(p, d0, profile, 3.0)
    assert err < 5e-5  # MuJoCo follows the same weight motion to 0.05 mm
    d_complete = np.linalg.norm(xy - finals['complete'])
    d_static = np.linalg.norm(xy - finals['static'])
    assert np.linalg.norm(finals['static']) > 0.2
    assert d_static > 2e-3
    print(f'{cmd}: MuJoCo - complete {d_complete * 1e3:.3f} mm, - static {d_static * 1e3:.3f} mm')
    assert d_complete < 3e-4 and d_complete < 0.15 * d_static, (d_complete, d_static)
