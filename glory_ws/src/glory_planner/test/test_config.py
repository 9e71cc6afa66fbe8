"""The node's parameter table agrees with config/planner.yaml and the core configs, and the
core configs enforce the ranges (issue 13 §3: values that broke a mission are refused)."""

from pathlib import Path

from glory_common.params import ParamError, dataclass_disagreements, table_disagreements
from glory_msgs.action import FollowPath, FollowWaypoints, NavigateToPose
from glory_msgs.msg import PlannerStatus
from glory_planner.arena_plan.bounds import ArenaPlanConfig
from glory_planner.closed_loop import ClosedLoopConfig
from glory_planner.estimator import Estimator, EstimatorConfig
from glory_planner.outcomes import GoalError, Phase
from glory_planner.paper import PaperConfig
from glory_planner.planner import PlannerConfig
from glory_planner.planner_node import NODE_NAME, PARAMS
from glory_planner.robot import RobotConstants
from glory_planner.stop_sequence import StopSequenceConfig
import numpy as np
import pytest

YAML = Path(__file__).resolve().parents[1] / 'config' / 'planner.yaml'


def test_table_agrees_with_the_params_file():
    assert table_disagreements(PARAMS, YAML, NODE_NAME) == []


@pytest.mark.parametrize(
    'cls',
    [
        PlannerConfig,
        EstimatorConfig,
        ClosedLoopConfig,
        PaperConfig,
        StopSequenceConfig,
        ArenaPlanConfig,
    ],
)
def test_table_agrees_with_the_core_configs(cls):
    assert dataclass_disagreements(PARAMS, cls) == []


def test_phase_enum_equals_the_message_constants():
    for ph in Phase:
        assert getattr(PlannerStatus, ph.name) == ph.value
    assert _constants(PlannerStatus) == {ph.name: ph.value for ph in Phase}


def _constants(cls) -> dict[str, int]:
    return {n: getattr(cls, n) for n in dir(cls) if n.isupper() and n != 'SLOT_TYPES'}


@pytest.mark.parametrize('action', [NavigateToPose, FollowWaypoints, FollowPath])
def test_goal_error_enum_equals_the_action_result_constants(action):
    assert _constants(action.Result) == {e.name: e.value for e in GoalError}


@pytest.mark.parametrize(
    'cls, name, value',
    [
        (ClosedLoopConfig, 'brake_decel', -1.0),  # sqrt of a negative at the first goal
        (ClosedLoopConfig, 'brake_decel', 0.0),
        (ClosedLoopConfig, 'cruise_fraction', -3.0),  # never braked, ran above the cap
        (ClosedLoopConfig, 'cruise_fraction', 1.5),
        (PlannerConfig, 'step_rate', 0.0),
        (PlannerConfig, 'pose_timeout', -0.1),
        (PlannerConfig, 'goal_tolerance', 0.0),
        (PlannerConfig, 'strategy', 'warp'),
        (PlannerConfig, 'initial_steps', (1, 2)),
        (EstimatorConfig, 'pos_noise', 0.0),
        (EstimatorConfig, 'orientation_min_confidence', 2.0),
        (EstimatorConfig, 'friction_regressor_window', 0.0),  # a division by zero
        (EstimatorConfig, 'friction_regressor_window', 2.0),  # longer than the history
        (EstimatorConfig, 'friction_regressor_lag', -0.1),
        (PaperConfig, 'moment_fraction', 0.0),
        (PaperConfig, 'optimum_speed', float('nan')),
        (StopSequenceConfig, 'stop_sequence_period', 0.0),  # a busy loop
        (StopSequenceConfig, 'stop_candidates', 0),
    ],
)
def test_core_configs_refuse_out_of_range_values(cls, name, value):
    with pytest.raises(ParamError, match=name):
        cls(**{name: value})


def test_an_integer_for_a_float_is_accepted():
    assert ClosedLoopConfig(brake_decel=1).brake_decel == 1.0


def test_the_estimator_starts_its_com_bias_at_the_prior_mean():
    """A fitted COM offset (mission.py fit: glory_planner.bias_prior_mean) is where the
    estimator's bias starts, with its std; the default starts at 0."""

    rc = RobotConstants.from_params()
    cfg = EstimatorConfig(bias_prior_mean=(0.002, -0.001, 0.0005), bias_prior=0.001)
    est = Estimator(rc, cfg, friction=0.77)
    est.reset(0.0, np.zeros(2), np.eye(3))
    assert est.bias == pytest.approx([0.002, -0.001, 0.0005])
    assert np.sqrt(np.diag(est.P)[4:7]) == pytest.approx([0.001] * 3)
    plain = Estimator(rc, EstimatorConfig(), friction=0.77)
    plain.reset(0.0, np.zeros(2), np.eye(3))
    assert not plain.bias.any()
    with pytest.raises(ParamError, match='bias_prior_mean'):
        EstimatorConfig(bias_prior_mean=(0.1, 0.0, 0.0))


def test_the_dynamic_rows_are_the_settings_the_planner_takes_at_the_next_goal():
    from glory_planner.node_params import REPORTING
    from glory_planner.planner import NEXT_GOAL

    dynamic = {p.name for p in PARAMS if p.dynamic}
    assert dynamic == set(NEXT_GOAL) | set(REPORTING)
    for p in PARAMS:
        assert p.dynamic == (p.name in dynamic)
        if p.name in NEXT_GOAL:
            assert p.applies == 'at the next goal' and NEXT_GOAL[p.name] in p.description


def _driving(cfg):
    from glory_planner.planner import Planner

    pl = Planner(cfg)
    pl.on_pose(0.0, 0.0, 0.0, None, 0.0, 0.0)
    return pl


def test_a_changed_cruise_is_taken_at_the_next_goal_not_by_the_running_one():
    from dataclasses import replace

    from glory_planner.node_params import build_config

    values = {p.name: p.default for p in PARAMS}
    pl = _driving(build_config(values))
    assert pl.set_goal(1.0, 0.0, 'map', 0.0).accepted
    cruise = pl.strategy.cruise_speed_cap()
    slow = build_config({**values, 'cruise_fraction': 0.5, 'brake_decel': 0.05})
    pl.configure(slow)
    for k in range(50):  # the running goal keeps what it began with
        pl.step(0.01 * (k + 1))
    assert pl.strategy.cruise_speed_cap() == cruise and pl.cfg.closed_loop.brake_decel == 0.07
    assert pl.next_config is slow
    assert pl.set_goal(0.0, 1.0, 'map', 0.6).accepted  # the next goal takes it
    assert pl.next_config is None and pl.cfg is slow
    assert pl.strategy.cruise_speed_cap() == pytest.approx(cruise * 0.5 / 0.95)
    assert pl.goals.route is not None
    assert pl.stop_sequencer.cruise.cfg.cruise_fraction == 0.5  # the stop model follows
    # a rejected goal takes it too (the new limits decide), an action goal the same
    pl.configure(replace(slow, goal_tolerance=0.02))
    assert not pl.set_goal(9.0, 9.0, 'map', 1.0).accepted and pl.cfg.goal_tolerance == 0.02


def test_a_read_only_setting_cannot_be_changed_on_a_running_planner():
    from dataclasses import replace

    from glory_planner.planner import Planner, PlannerConfigError

    pl = Planner(PlannerConfig())
    with pytest.raises(PlannerConfigError, match='step_rate, pos_noise cannot change'):
        pl.configure(
            replace(PlannerConfig(), step_rate=50.0, estimator=EstimatorConfig(pos_noise=0.003))
        )
    assert pl.next_config is None


def test_the_paper_strategy_takes_its_profile_settings_at_the_next_goal():
    from dataclasses import replace

    pl = _driving(PlannerConfig(strategy='paper'))
    pl.configure(replace(pl.cfg, paper=PaperConfig(optimum_speed=0.05)))
    assert pl.strategy.cfg.optimum_speed == 0.15
    assert pl.set_goal(1.0, 0.0, 'map', 0.0).accepted
    assert pl.strategy.cfg.optimum_speed == 0.05


def test_the_estimator_starts_its_floor_disturbance_at_the_fitted_slope():
    """A fitted floor gradient (mission.py fit: glory_planner.floor_slope_prior) is where the
    floor disturbance starts: the acceleration glory_sim's model gives a ball at rest with
    its COM over the contact point on that constant slope; the friction prior's std is
    friction_prior_rel of the nominal."""
    from glory_sim.model import Disturbances, Model

    rc = RobotConstants.from_params()
    grad = (0.006, -0.003)  # 0.34 deg, 0.17 deg
    cfg = EstimatorConfig(floor_slope_prior=grad, friction_prior_rel=0.05)
    est = Estimator(rc, cfg, friction=0.77)
    est.reset(0.0, np.zeros(2), np.eye(3))
    mid = np.full(4, rc.step_mid)
    steps = mid + np.linalg.pinv(rc.com_per_step) @ (-rc.com_body(mid))  # COM at the centre
    m = Model(
        rc.params,
        steps=tuple(int(round(v)) for v in steps),
        disturbances=Disturbances(floor_slope=grad),
    )
    dt = 0.01
    m.step(dt)
    accel = np.array(m.velocity[:2]) / dt  # from rest
    assert est.disturbance == pytest.approx(accel, rel=0.05)
    assert np.linalg.norm(est.disturbance) > 0.005  # a real pull, not zero
    assert np.sqrt(est.P[7, 7]) == pytest.approx(0.05 * 0.77)
    with pytest.raises(ParamError, match='floor_slope_prior'):
        EstimatorConfig(floor_slope_prior=(0.5, 0.0))


def test_the_arena_block_is_every_arena_plan_setting():
    from glory_common.params import params_of
    from glory_planner.arena_wiring import arena_config

    rows = {p.name: p for p in PARAMS}
    assert {p.name for p in params_of(ArenaPlanConfig)} <= set(rows)
    assert rows['arena_robots'].default == [] and rows['arena_robots'].item_kind == 'str'
    assert arena_config({n: p.default for n, p in rows.items()}) == ArenaPlanConfig()
    with pytest.raises(ParamError, match='self_deviation'):
        arena_config({'self_deviation': 0.08, 'tracking_margin': 0.07})
