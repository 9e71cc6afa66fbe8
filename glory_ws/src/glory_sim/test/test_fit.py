"""glory_sim.fit: a hidden robot's parameters back from its mission bag; prediction; outputs.

The missions are synthetic bags (glory_sim.fit.synth: the model as the robot, missed steps
drawn, camera noise, written with rosbags like a recording); a short excitation keeps the
fits to a few seconds. The full 5-robot evaluation is bench/bench_fit.py.
"""

from __future__ import annotations

from dataclasses import replace
import math

from glory_sim.fit.api import load_plan
from glory_sim.fit.excite import ExcitationConfig, excitation_commands
from glory_sim.fit.override import load_override, write_override
from glory_sim.fit.predict import predict
from glory_sim.fit.replay import FitParams, RolloutStart, rollout, rollout_batch
from glory_sim.fit.solver import fit_plan
from glory_sim.fit.synth import OpenLoop, record_mission
from glory_sim.model import Model, load_params, preset_quaternion
import numpy as np
import pytest

QUAT0 = preset_quaternion('paper_6_1')
SHORT = ExcitationConfig(directions_deg=(0.0, 180.0, 90.0, 270.0), push_s=2.5, coast_s=2.5)
TRUTH = FitParams(
    com_offset=(0.0021, -0.0012, 0.0015),
    rolling_resistance=0.77 * 1.3,
    spin_damping=0.1,
    missed_step_prob=0.01,
    camera_latency=1.0 / 30.0,
    floor_slope=(math.tan(math.radians(0.3)), -math.tan(math.radians(0.2))),
)


@pytest.fixture(scope='module')
def robot():
    return load_params()


@pytest.fixture(scope='module')
def short_commands(robot):
    cmds, _ = excitation_commands(robot, SHORT, duration=24.0)
    return cmds


@pytest.fixture(scope='module')
def mission(tmp_path_factory, robot, short_commands):
    path = tmp_path_factory.mktemp('fit') / 'excite'
    syn = record_mission(
        path, TRUTH.robot(robot), TRUTH, OpenLoop(short_commands), 24.0, quat0=QUAT0, seed=3
    )
    assert syn.missed > 0 and syn.refused == 0
    return path


@pytest.fixture(scope='module')
def fitted(mission, robot):
    plan, warnings, _ = load_plan(str(mission), robot)
    assert plan.exact_moves and not warnings
    return plan, fit_plan(plan, robot)


def test_excitation_commands_are_valid_for_the_robot(robot, short_commands):
    """No reversal from one step to the next, inside the travel: the model refuses none."""
    cmds, path = excitation_commands(robot, duration=60.0)
    assert cmds.shape == (6000, 4) and set(np.unique(cmds)) <= {-1, 0, 1}
    assert not np.any(cmds[1:] * cmds[:-1] == -1), 'a motor reverses in one step'
    m = Model(robot, quat=QUAT0)
    for c in cmds:
        m.apply_command(tuple(int(v) for v in c))
        m.step()
    assert m.refused == 0
    # the nominal robot rolls in every direction and stays on a 1.5 m floor
    assert np.ptp(path[:, 0]) > 0.5 and np.ptp(path[:, 1]) > 0.4
    assert np.abs(path).max() < 1.0


def test_batched_rollouts_equal_the_model_stepped_one_by_one(mission, robot):
    """The fit's batch (dynamics.rkmk4_array over numpy arrays) is the model's own step, to
    round-off, for different spans, start states, COM offsets, slopes and friction."""
    plan, _, _ = load_plan(str(mission), robot)
    other = FitParams(
        com_offset=(0.003, -0.002, 0.001),
        rolling_resistance=0.5,
        spin_damping=0.3,
        floor_slope=(0.005, -0.003),
    )
    starts, ref, steps = [], [], {}
    for k0, k1, fp in (
        (0, 260, FitParams.nominal(robot)),
        (700, 1100, TRUTH),
        (1500, 1750, other),
    ):
        st = RolloutStart(k0, k1, (0.1, -0.2), (0.02, 0.01), QUAT0, 0.05, fp, mark=200)
        ro = rollout(plan, robot, fp, k0, k1, st.position, st.velocity, st.quat, st.spin, mark=200)
        starts.append(st)
        ref.append(ro)
        steps[(k0, k1)] = ro.steps
    assert np.abs(np.diff(ref[1].steps, axis=0)).sum() > 0  # the weights move in the span
    for a, b in zip(ref, rollout_batch(plan, robot, starts, steps), strict=True):
        assert a.xy.shape == b.xy.shape
        assert np.abs(a.xy - b.xy).max() < 1e-12
        for sa, sb in ((a.mark, b.mark), (a.end, b.end)):
            assert sa.steps == sb.steps
            for u, v in ((sa.position, sb.position), (sa.quat, sb.quat), (sa.omega, sb.omega)):
                assert np.abs(np.subtract(u, v)).max() < 1e-12


@pytest.mark.slow
def test_fit_recovers_the_hidden_robot(fitted):
    plan, res = fitted
    fp, sd = res.params, res.std
    com_err = np.abs(np.subtract(fp.com_offset, TRUTH.com_offset))
    assert com_err.max() < 0.5e-3, (fp.com_offset, TRUTH.com_offset)
    rr_err = abs(fp.rolling_resistance / TRUTH.rolling_resistance - 1.0)
    assert rr_err < 0.05, fp.rolling_resistance
    slope_err = np.degrees(np.abs(np.subtract(fp.floor_slope, TRUTH.floor_slope)))
    assert slope_err.max() < 0.1, fp.floor_slope
    assert abs(fp.camera_latency - TRUTH.camera_latency) < 0.015, fp.camera_latency
    # each error inside 4 stated standard deviations (3 in the benchmark's 5-robot table)
    for i, axis in enumerate('xyz'):
        assert com_err[i] < 4 * sd[f'com_{axis}'] + 1e-5, (axis, com_err[i], sd[f'com_{axis}'])
    assert abs(fp.rolling_resistance - TRUTH.rolling_resistance) < 4 * sd['rolling_resistance']
    # missed steps are counted from /glory/weights
    assert res.missed.observable
    assert abs(fp.missed_step_prob - TRUTH.missed_step_prob) < 4 * res.missed.std + 0.002
    # the residuals come down to the track noise (2 mm)
    assert res.rms_mm < 2.6 < res.rms_nominal_mm
    # no spin is commanded, only the small yaw the rolling makes: spin damping is known only
    # roughly (claimed at most to 50 %), within its stated std; if not claimed, the reason
    assert abs(fp.spin_damping - TRUTH.spin_damping) < 3 * sd['spin_damping']
    assert sd['spin_damping'] > 0.1 * TRUTH.spin_damping
    if res.identifiable['spin_damping']:
        assert sd['spin_damping'] < 0.5 * res.nominal.spin_damping
    else:
        assert 'spin' in res.reasons['spin_damping']


@pytest.mark.slow
def test_override_is_a_robot_file_and_round_trips(fitted, tmp_path, robot):
    plan, res = fitted
    out = tmp_path / 'fitted.yaml'
    data = write_override(out, res, 'bag')
    loaded = load_params(out)  # what the simulator and the planner do with robot_file
    assert loaded.rolling_resistance == pytest.approx(res.params.rolling_resistance, rel=1e-5)
    # an identifiable estimate is written, else the nominal value
    spin = res.params.spin_damping if res.identifiable['spin_damping'] else robot.spin_damping
    assert loaded.spin_damping == pytest.approx(spin, rel=1e-5)
    assert data['glory_planner']['friction'] == pytest.approx(loaded.rolling_resistance)
    # the estimator's priors (issue 24): the fitted floor gradient, the friction's std
    gp = data['glory_planner']
    slope = res.params.floor_slope if res.identifiable['slope_x'] else (0.0, 0.0)
    assert gp['floor_slope_prior'] == pytest.approx(slope, abs=1e-6)
    rel = 3 * res.std['rolling_resistance'] / res.params.rolling_resistance
    if res.identifiable['rolling_resistance']:
        assert gp['friction_prior_rel'] == pytest.approx(max(rel, 0.05), abs=1e-4)
    else:
        assert gp['friction_prior_rel'] == 0.5
    assert data['fit']['identifiable']['spin_damping'] is res.identifiable['spin_damping']
    r2, fp2 = load_override(out)
    ok = res.identifiable
    assert ok['com_x'] and ok['com_y'] and ok['com_z'] and ok['slope_x'] and ok['slope_y']
    assert fp2.com_offset == pytest.approx(res.params.com_offset, abs=1e-6)
    assert fp2.floor_slope == pytest.approx(res.params.floor_slope, abs=1e-6)
    # what the mission cannot identify is written at its nominal value
    lat = res.params.camera_latency if ok['camera_latency'] else 0.0
    assert fp2.camera_latency == pytest.approx(lat, abs=1e-5)


@pytest.mark.slow
def test_open_loop_prediction_fitted_beats_nominal(fitted, robot):
    plan, res = fitted
    fp = res.params
    mine = predict(plan, fp.robot(robot), fp)
    nom = predict(plan, robot, FitParams.nominal(robot))
    assert mine.drift_at(10.0) < 0.02, mine.drift_at(10.0)
    assert nom.drift_at(10.0) > 2 * mine.drift_at(10.0)
    assert math.isnan(mine.drift_at(1e4))


@pytest.mark.slow
def test_fit_without_weights_replays_the_commands(tmp_path, robot, short_commands):
    """A real-robot bag (no /glory/weights): the commands from mid travel; missed steps are
    reported as not identifiable, the rest is still found."""
    truth = FitParams(com_offset=(-0.0015, 0.001, 0.002), rolling_resistance=0.77 * 0.8)
    path = tmp_path / 'no_weights'
    record_mission(
        path,
        truth.robot(robot),
        truth,
        OpenLoop(short_commands[:1600]),
        16.0,
        quat0=QUAT0,
        seed=5,
        with_weights=False,
    )
    plan, warnings, _ = load_plan(str(path), robot)
    assert not plan.exact_moves and any('no /glory/weights' in w for w in warnings)
    res = fit_plan(plan, robot)
    assert not res.identifiable['missed_step_prob']
    assert 'no /glory/weights' in res.reasons['missed_step_prob']
    err = np.abs(np.subtract(res.params.com_offset, truth.com_offset))
    assert err.max() < 0.5e-3, res.params.com_offset
    assert abs(res.params.rolling_resistance / truth.rolling_resistance - 1.0) < 0.05


@pytest.mark.slow
def test_a_sim_radio_bag_in_a_robot_namespace_replays_what_the_robot_executed(
    tmp_path, robot, short_commands
):
    """A `sim-radio` recording under a robot namespace: the fit replays /robot1/glory/mcu/applied
    (what the microcontroller executed), not the planner's /robot1/glory/motor_cmd, of which
    every fifth command here never arrived; without /glory/weights (recorded without them) the
    commands are all the fit has, and the hidden robot is still found."""
    truth = FitParams(com_offset=(0.002, -0.001, 0.0015), rolling_resistance=0.77 * 1.2)
    path = tmp_path / 'radio_ns'
    record_mission(
        path,
        truth.robot(robot),
        truth,
        OpenLoop(short_commands[:1600]),
        16.0,
        quat0=QUAT0,
        seed=9,
        namespace='/robot1',
        radio=True,
        with_weights=False,
    )
    plan, warnings, _ = load_plan(str(path), robot)
    assert any('/glory/mcu/applied' in w for w in warnings), warnings
    res = fit_plan(plan, robot)
    err = np.abs(np.subtract(res.params.com_offset, truth.com_offset))
    assert err.max() < 0.5e-3, res.params.com_offset
    assert abs(res.params.rolling_resistance / truth.rolling_resistance - 1.0) < 0.05


@pytest.mark.slow
def test_straight_mission_correlates_com_and_slope_and_claims_only_what_it_determines(
    tmp_path, robot
):
    """Pushes back and forth along one line turn the shell about one axis: a body-fixed COM
    offset and a world-fixed slope lean the ball alike, so they are correlated beyond 0.99.
    A correlation alone withdraws nothing: each lean parameter is either claimed (its
    marginal std determined, the truth within 3 of it) or not claimed with the reason (the
    combinations the mission determines, fewer than the group, covering the truth)."""
    from glory_sim.fit.identify import CONFOUNDED, GLOBAL_NAMES
    from glory_sim.fit.shooting import to_vector

    # a small lean, so that the open-loop pushes stay on their line (the x axis)
    truth = replace(TRUTH, com_offset=(0.0005, 0.0, 0.0005), floor_slope=(0.0, 0.001))
    line = ExcitationConfig(directions_deg=(0.0, 180.0, 0.0, 180.0), push_s=2.5, coast_s=2.5)
    cmds, _ = excitation_commands(robot, line, duration=21.0)
    path = tmp_path / 'straight'
    record_mission(path, truth.robot(robot), truth, OpenLoop(cmds), 21.0, quat0=QUAT0, seed=5)
    plan, _, _ = load_plan(str(path), robot)
    res = fit_plan(plan, robot)
    extent = np.ptp(plan.pose_xy, axis=0)
    assert extent[1] < 0.3 * extent[0], extent  # along one line
    lean = ('com_x', 'com_y', 'com_z', 'slope_x', 'slope_y')
    idx = {n: GLOBAL_NAMES.index(n) for n in lean}
    corr = res.correlation
    assert max(abs(corr[idx[c], idx[s]]) for c in lean[:3] for s in lean[3:]) > CONFOUNDED, corr
    ref = to_vector(truth, res.nominal)
    est = to_vector(res.params, res.nominal)
    sd_scaled = {'com': 1e-3, 'slope': 1e-3}
    for n in lean:
        sd = res.std[n] / sd_scaled[n.split('_')[0]]
        if res.identifiable[n]:
            assert abs(est[idx[n]] - ref[idx[n]]) < 3.0 * sd + 1e-3, (n, est[idx[n]], sd)
        else:
            assert n in res.reasons and res.reasons[n], n
    if any('confounded' in r for r in res.reasons.values()):
        assert res.combinations
        assert 'only' in next(r for r in res.reasons.values() if 'confounded' in r)
    for c in res.combinations:
        k = [GLOBAL_NAMES.index(n) for n in c.names]
        err = c.value - float(np.dot(c.coefficients, ref[k]))
        assert abs(err) < 4.0 * c.std + 2e-3, (c.text(), err)
    # at a near-constant speed along one line a time shift looks like a shift along the path:
    # a latency stated to more than 2.5 ms (5 ms target at 2 sigma) is not claimed, and the
    # reason says so
    lat_std = res.std['camera_latency']
    assert res.identifiable['camera_latency'] == (lat_std < 0.0025), lat_std
    if lat_std >= 0.0025:
        assert 'weakly identified' in res.reasons['camera_latency']
        assert 'along one' in res.reasons['camera_latency']


def test_a_latency_stated_to_more_than_2_5_ms_on_a_straight_mission_is_not_claimed():
    """The identifiability rule itself (claimed only within the 5 ms target at 2 sigma): the
    same posterior, latency std 2 ms (claimed) and 3 ms (not claimed, the reason names the
    straight path and the excitation mission)."""
    from glory_sim.fit.identify import N_G, MissedSteps, identifiability

    stats = {
        'duration_s': 25.0,
        'path_m': 2.9,
        'rolled_rad': 29.0,
        'max_speed_mps': 0.15,
        'max_spin_radps': 0.5,
        'direction_spread': 0.02,
        'moves': 900.0,
    }
    missed = MissedSteps(np.ones(4), np.ones(4), 0.0, 0.01, np.zeros(4), True)
    sd = np.array([0.1, 0.1, 0.1, 0.01, 0.2, 0.2, 0.5, 0.5])
    ident, reasons, _ = identifiability(sd, np.eye(N_G), stats, missed)
    assert ident['camera_latency'] and 'camera_latency' not in reasons
    sd[5] = 0.3  # 3 ms
    ident, reasons, _ = identifiability(sd, np.eye(N_G), stats, missed)
    assert not ident['camera_latency']
    why = reasons['camera_latency']
    assert (
        'weakly identified' in why
        and '3.0 ms' in why
        and 'above the 2.5 ms' in why
        and 'along one line' in why
    ), why
    assert 'mission.py excite' in why
