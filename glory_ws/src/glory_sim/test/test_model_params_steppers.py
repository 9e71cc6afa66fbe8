"""Parameter validation, mass properties and the stepper rules of glory_sim.model."""

import math

from glory_common.rotations import quat_wxyz_rotate
from glory_sim.model import (
    SPOKES,
    Disturbances,
    Model,
    RobotParamError,
    load_params,
    make_params,
    mass_properties,
)
import numpy as np
import pytest


def test_defaults_are_table1():
    p = load_params()
    assert p.shell_radius == 0.29 and p.shell_mass == 2.75 and p.weight_mass == 1.125
    assert p.motor_mass == 0.57 and p.screw_mass == 0.65 and p.pitch == 0.06
    assert p.spoke_length == 0.16 and p.steps_per_rev == 200
    assert p.step_length == pytest.approx(0.0003)
    assert p.total_mass == pytest.approx(12.13)


@pytest.mark.parametrize(
    ('name', 'value', 'needle'),
    [
        ('weight_mass', -1.0, 'weight_mass'),
        ('shell_mass', float('nan'), 'shell_mass'),
        ('motor_mass', -0.1, 'motor_mass'),
        ('pitch', 0.0, 'pitch'),
        ('travel_max', 0.30, 'travel_max'),
        ('travel_min', 0.25, 'travel_max'),  # travel_max must exceed travel_min
        ('shell_radius', 0.1, ''),
        ('gravity', float('inf'), 'gravity'),
        ('steps_per_rev', 0, 'steps_per_rev'),
        ('steps_per_rev', 1.5, 'steps_per_rev'),
        ('weight_mass', 'heavy', 'weight_mass'),
        ('no_such_thing', 1.0, 'no_such_thing'),
    ],
)
def test_bad_parameters_are_named(name, value, needle):
    with pytest.raises(RobotParamError) as exc:
        make_params({name: value})
    assert needle in str(exc.value)


def test_bad_yaml_file(tmp_path):
    f = tmp_path / 'r.yaml'
    f.write_text('robot: [1, 2]\n')
    with pytest.raises(RobotParamError, match='mapping'):
        load_params(f)
    f.write_text('robot:\n  weight_mass: -2\n')
    with pytest.raises(RobotParamError, match="'weight_mass' = -2"):
        load_params(f)
    with pytest.raises(RobotParamError, match='cannot read'):
        load_params(tmp_path / 'missing.yaml')


def test_spokes_tetrahedral():
    s = np.array(SPOKES)
    assert np.allclose(s @ s.T, np.where(np.eye(4) > 0, 1.0, -1.0 / 3.0))
    assert np.allclose(s.sum(0), 0.0)
    assert math.degrees(math.acos(-1.0 / 3.0)) == pytest.approx(109.47, abs=0.005)


def test_mass_properties_eq5_7():
    p = make_params()
    d = (0.2, 0.1, 0.07, 0.15)
    mp = mass_properties(p, d)
    s = np.array(SPOKES)
    pts = s * np.array(d)[:, None]
    first = p.weight_mass * pts.sum(0)
    assert np.allclose(mp.com, first / p.total_mass)
    io = np.array(mp.inertia_centre)
    ig = np.array(mp.inertia_com)
    c = np.array(mp.com)
    # Eq. (6)-(7): transfer of axis between centre and centre of mass
    assert np.allclose(io, ig + p.total_mass * (c @ c * np.eye(3) - np.outer(c, c)))
    # equal weights: isotropic inertia, centre of mass at the centre
    eq = mass_properties(p, (0.12,) * 4)
    assert np.allclose(eq.com, 0.0, atol=1e-15)
    assert np.allclose(np.array(eq.inertia_centre), eq.inertia_centre[0][0] * np.eye(3))
    # moving all four by the same amount (null direction) leaves the centre of mass
    sh = mass_properties(p, tuple(x + 0.01 for x in d))
    assert np.allclose(sh.com, mp.com, atol=1e-15)
    # thin shell 2/3 m R^2 is the dominant static term
    p0 = make_params({'motor_mass': 0.0, 'screw_mass': 0.0, 'weight_mass': 1e-9})
    i0 = np.array(mass_properties(p0, (0.1,) * 4).inertia_centre)
    assert i0[0, 0] == pytest.approx(2.0 / 3.0 * 2.75 * 0.29**2, rel=1e-6)


def test_step_moves_weight_pitch_over_200_outward():
    m = Model(weight_positions=(0.1, 0.1, 0.1, 0.1))
    d0 = m.weight_positions
    r = m.apply_command((1, 0, -1, 0))
    assert r.applied and r.reason == ''
    m.step()
    d1 = m.weight_positions
    assert d1[0] - d0[0] == pytest.approx(0.0003)
    assert d1[2] - d0[2] == pytest.approx(-0.0003)
    assert d1[1] == d0[1] and d1[3] == d0[3]
    # no command: motors hold
    m.step()
    assert m.weight_positions == d1


@pytest.mark.parametrize(
    ('cmd', 'needle'),
    [
        ((2, 0, 0, 0), 'outside'),
        ((0, 0, 0), 'need 4'),
        ((0, 0.5, 0, 0), 'not an integer'),
        ((True, 0, 0, 0), 'not an integer'),
        ('abcd', 'not an integer'),
        (None, 'not a sequence'),
    ],
)
def test_bad_commands_refused(cmd, needle):
    m = Model()
    before = m.steps
    r = m.apply_command(cmd)
    assert not r.applied and needle in r.reason
    m.step()
    assert m.steps == before and m.refused == 1


def test_reversal_refused_then_allowed_after_hold():
    m = Model()
    assert m.apply_command((1, 0, 0, 0)).applied
    m.step()
    r = m.apply_command((-1, 0, 0, 0))
    assert not r.applied and 'reversal' in r.reason
    n = m.steps
    m.step()  # held
    assert m.steps == n
    assert m.apply_command((-1, 0, 0, 0)).applied  # previous step was 0: allowed
    m.step()
    assert m.steps[0] == n[0] - 1


def test_travel_limits_refused():
    p = make_params()
    m = Model(p, steps=(p.step_max, p.step_min, 300, 300))
    r = m.apply_command((1, 0, 0, 0))
    assert not r.applied and 'beyond the travel' in r.reason
    r = m.apply_command((0, -1, 0, 0))
    assert not r.applied and 'beyond the travel' in r.reason
    assert m.apply_command((-1, 1, 0, 0)).applied
    with pytest.raises(RobotParamError, match='outside the travel'):
        Model(p, weight_positions=(0.26, 0.31, 0.24, 0.18))  # the paper's raw Sec. 6.1 numbers


def test_max_step_rate_and_queue():
    m = Model(make_params({'max_step_rate': 50.0}))
    assert m.apply_command((1, 1, 0, 0)).applied
    r = m.apply_command((0, 0, 1, 0))
    assert not r.applied and 'already queued' in r.reason
    m.step()  # 0.01 s: faster than 50 steps/s for motors 1, 2
    r = m.apply_command((1, 0, 0, 0))
    assert not r.applied and 'max_step_rate' in r.reason
    assert m.apply_command((0, 0, 1, 0)).applied  # motor 3 is free
    m.step()
    assert m.apply_command((1, 1, 0, 0)).applied  # 0.02 s later: ok


def test_missed_steps_seeded():
    def run(seed):
        m = Model(disturbances=Disturbances(missed_step_prob=0.3), seed=seed)
        missed = 0
        for k in range(400):
            r = m.apply_command((1, 1, 1, 1) if (k // 100) % 2 == 0 else (0, 0, 0, 0))
            missed += sum(r.missed)
            m.step()
        return missed, m.steps

    a, b = run(5), run(5)
    assert a == b
    assert 0.25 * 800 < a[0] < 0.35 * 800
    n0 = Model().steps
    assert sum(n - k for n, k in zip(a[1], n0, strict=True)) == 800 - a[0]  # missed: no move
    assert run(6)[0] != a[0]


def test_disturbance_validation():
    with pytest.raises(RobotParamError, match='missed_step_prob'):
        Disturbances(missed_step_prob=1.5)
    with pytest.raises(RobotParamError, match='floor_max_slope'):
        Disturbances(floor_max_slope=-0.1)
    with pytest.raises(RobotParamError, match='com_offset'):
        Disturbances(com_offset=(0.0, float('nan'), 0.0))
    with pytest.raises(RobotParamError, match='level'):
        Model(level='fancy')


def test_com_offset_and_floor_disturbances():
    # a 3 mm static centre-of-mass offset makes a balanced ball roll off on its own
    m = Model(weight_positions=(0.13,) * 4, disturbances=Disturbances(com_offset=(0.003, 0, 0)))
    for _ in range(200):
        m.step()
    assert m.position[0] > 0.005
    # floor slopes: smooth, bounded and seeded; a balanced ball drifts downhill
    d = Disturbances(floor_max_slope=0.01, floor_wavelength=2.0)
    a = Model(weight_positions=(0.13,) * 4, disturbances=d, seed=4)
    b = Model(weight_positions=(0.13,) * 4, disturbances=d, seed=4)
    xs = np.linspace(-3, 3, 61)
    slopes = [math.hypot(*a.floor.slope(x, y)) for x in xs for y in xs]
    assert 0.002 < max(slopes) <= 0.01
    g = a.gravity_at(0.0, 0.0)
    assert math.sqrt(sum(c * c for c in g)) == pytest.approx(9.81)
    for _ in range(300):
        a.step()
        b.step()
    assert a.position == b.position
    assert math.hypot(*a.position) > 1e-3
    down = -np.array(a.floor.slope(0.0, 0.0))
    assert np.dot(a.position, down) > 0.0


def test_presets():
    from glory_sim.model import preset_quaternion

    q = preset_quaternion('paper_6_1')
    assert np.allclose(quat_wxyz_rotate(q, SPOKES[0]), (0, 0, 1), atol=1e-15)
    s2 = quat_wxyz_rotate(q, SPOKES[1])
    assert abs(s2[0]) < 1e-15 and s2[1] == pytest.approx(2 * math.sqrt(2) / 3)
    assert np.allclose(quat_wxyz_rotate(preset_quaternion('spoke1_down'), SPOKES[0]), (0, 0, -1))
    with pytest.raises(KeyError, match='paper_6_1'):
        preset_quaternion('nope')


def test_clone_and_rollout_predict_without_touching_the_model():
    m = Model(weight_positions=(0.2, 0.1, 0.1, 0.1), quat=(0.9, 0.3, 0.1, 0.0))
    for _ in range(20):
        m.step()
    before = m.state
    cmds = [(1, 0, 0, 0)] * 30 + [(0, 0, 0, 0)] * 20
    pred = m.rollout(cmds)
    assert m.state == before
    for c in cmds:
        if any(c):
            m.apply_command(c)
        m.step()
    assert m.state == pred[-1]  # deterministic: prediction == what then happens
    twin = m.clone()
    twin.step()
    assert twin.t > m.t and m.state == pred[-1]
