"""The simulator's hooks for a fitted robot (issue 17): a constant floor slope in the model's
Disturbances, the camera latency of the simulator core, and a `mission.py fit` override given
as the node's robot_file (its glory_sim: block fills the parameters left at their defaults)."""

from __future__ import annotations

import math

from glory_common.params import ParamError, fill_defaults
from glory_sim.fit.override import write_override
from glory_sim.fit.replay import FitParams
from glory_sim.model import Disturbances, Model, RobotParamError, make_params, robot_file_block
from glory_sim.scenario import ScenarioError, load_scenario
from glory_sim.sim_core import SimConfig, SimCore
from glory_sim.sim_node import NODE_BLOCK, PARAMS
import numpy as np
import pytest

FREE = {'rolling_resistance': 0.0, 'spin_damping': 0.0}
EXP61 = (0.16, 0.21, 0.14, 0.08)  # Sec. 6.1 weights: the ball rolls by itself


def test_a_constant_floor_slope_rolls_a_balanced_ball_downhill_and_keeps_the_energy():
    grad = (0.006, -0.008)  # 0.57 deg, downhill towards (-0.6, 0.8)
    m = Model(make_params(FREE), disturbances=Disturbances(floor_slope=grad))
    e0 = m.energy()
    worst = 0.0
    for _ in range(500):
        m.step()
        worst = max(worst, abs(m.energy() - e0))
    d = np.asarray(m.position)
    # the potential uses the floor height of the same gradient (small-slope form): the energy
    # is kept to a small fraction of the potential energy the ball has given up
    drop = m.params.total_mass * m.params.gravity * abs(float(np.dot(grad, d)))
    assert worst < 1e-3 * drop, (worst, drop)
    downhill = -np.asarray(grad) / math.hypot(*grad)
    assert float(d @ downhill) > 0.05, d  # it rolled, downhill
    assert abs(float(d @ np.array([-downhill[1], downhill[0]]))) < 1e-3 * np.hypot(*d)
    # a level floor leaves the balanced ball at rest
    level = Model(make_params(FREE))
    for _ in range(500):
        level.step()
    assert math.hypot(*level.position) < 1e-9


def test_the_slope_adds_to_the_floor_field_and_is_range_checked():
    a = Model(disturbances=Disturbances(floor_max_slope=0.005), seed=3)
    b = Model(disturbances=Disturbances(floor_max_slope=0.005, floor_slope=(0.01, 0.0)), seed=3)
    ga, gb = a.gravity_at(0.3, -0.2), b.gravity_at(0.3, -0.2)
    hx = a.floor.slope(0.3, -0.2)[0]
    assert gb[0] / gb[2] == pytest.approx((hx + 0.01) / 1.0, rel=1e-12)  # -hx n / -n
    assert ga[0] / ga[2] == pytest.approx(hx, rel=1e-12)
    for bad in ((0.25, 0.25), (math.nan, 0.0), (0.1,)):
        with pytest.raises(RobotParamError, match='floor_slope'):
            Disturbances(floor_slope=bad)
    with pytest.raises(ParamError, match='floor_slope'):
        SimConfig(floor_slope=(0.3, 0.0))


def test_a_scenario_takes_the_floor_slope(tmp_path):
    path = tmp_path / 'tilted.yaml'
    path.write_text('name: tilted\nduration: 1.0\ndisturbances: {floor_slope: [0.004, 0.001]}\n')
    assert load_scenario(path).make_model().floor.gradient == (0.004, 0.001)
    path.write_text('name: tilted\nduration: 1.0\ndisturbances: {floor_slope: [0.004]}\n')
    with pytest.raises(ScenarioError, match='floor_slope'):
        load_scenario(path)


def _frames(latency: float, seconds: float = 0.6) -> list[tuple[float, float, np.ndarray]]:
    """(publish time, stamp, frame) of every frame a SimCore publishes in `seconds`."""
    core = SimCore(SimConfig(camera_rate=30.0, camera_latency=latency, initial_weights=EXP61))
    out = []
    while core.t < seconds - 1e-9:
        if core.frame_due():
            frame, stamp = core.render_frame()
            out.append((core.t, stamp, frame))
        core.step()
    return out


def test_camera_latency_publishes_each_frame_late_stamped_capture_plus_latency():
    prompt = _frames(0.0)
    late = _frames(0.045)  # not a multiple of the 10 ms step
    assert [s for _, s, _ in prompt][:3] == pytest.approx([0.0, 0.04, 0.07])  # first step >= k/30
    assert len(late) >= len(prompt) - 2
    moved = 0
    for (t_pub, stamp, frame), (_, stamp0, frame0) in zip(late, prompt, strict=False):
        assert stamp == pytest.approx(stamp0 + 0.045, abs=1e-9)
        assert stamp <= t_pub + 1e-9 < stamp + 0.01  # published at the first step after it
        assert np.array_equal(frame, frame0)  # the image of the capture instant
        moved += not np.array_equal(frame, prompt[0][2])
    assert moved > 5  # the ball rolled: the frames differ, so equality means the same instant


def test_a_fit_override_as_robot_file_fills_the_parameters_left_at_default(tmp_path):
    from glory_sim.fit.solver import FitResult

    fitted = FitParams(
        com_offset=(0.002, -0.001, 0.0005),
        rolling_resistance=0.9,
        spin_damping=0.1,
        missed_step_prob=0.01,
        camera_latency=1 / 30,
        floor_slope=(0.004, -0.002),
    )
    names = (
        'com_x',
        'com_y',
        'com_z',
        'rolling_resistance',
        'spin_damping',
        'camera_latency',
        'slope_x',
        'slope_y',
        'missed_step_prob',
    )
    res = _result(FitResult, fitted, names)
    path = tmp_path / 'fitted.yaml'
    write_override(path, res, 'bag')
    values = {p.name: p.default for p in PARAMS}
    values['robot_file'] = str(path)
    values['seed'] = 4  # set by the user: kept
    values['missed_step_prob'] = 0.05  # set by the user (not the default): wins over the file
    block = robot_file_block(path, NODE_BLOCK)
    taken = fill_defaults(PARAMS, values, block, f'{path}: glory_sim')
    assert sorted(taken) == ['camera_latency', 'com_offset', 'floor_slope']
    cfg = SimConfig.from_mapping(values)
    core = SimCore(cfg)
    d = core.model.disturbances
    assert d.com_offset == pytest.approx(fitted.com_offset)
    assert d.floor_slope == pytest.approx(fitted.floor_slope)
    assert d.missed_step_prob == 0.05
    assert cfg.camera_latency == pytest.approx(1 / 30, abs=1e-6)
    assert core.model.params.rolling_resistance == pytest.approx(0.9)
    # a bad value in the file is refused naming the file and the parameter
    path.write_text(path.read_text().replace('camera_latency: 0.033333', 'camera_latency: 7.0'))
    block = robot_file_block(path, NODE_BLOCK)
    with pytest.raises(ParamError, match=r'fitted.yaml: glory_sim: .*camera_latency'):
        fill_defaults(PARAMS, dict(values), block, f'{path}: glory_sim')


def _result(cls, fp: FitParams, names):
    """A FitResult with every parameter identifiable (what write_override needs)."""
    from glory_sim.fit.identify import MissedSteps

    nominal = FitParams(rolling_resistance=0.77, spin_damping=0.1)
    missed = MissedSteps(np.ones(4), np.ones(4), fp.missed_step_prob, 0.001, np.zeros(4), True)
    return cls(
        params=fp,
        nominal=nominal,
        std={n: 1e-5 for n in names[:-1]},
        correlation=np.eye(8),
        identifiable={n: True for n in names},
        reasons={},
        missed=missed,
        rms_mm=2.0,
        rms_nominal_mm=30.0,
        iterations=3,
        rollouts=20,
        seconds=1.0,
        segment_s=2.5,
        inflation=1.0,
    )
