"""The planner node's parameter table (no ROS): the core configs' rows, each range enforced
in its config dataclass, plus the node's own rows; `build_config` makes the core config and
`robot_params` loads the robot.

Dynamic rows (``ros2 param set``): the core's `planner.NEXT_GOAL` settings, taken at the next
goal (the goal running keeps what it began with), and the node's reporting rates, at once.
Every other row is read-only: it shapes state built at start (the strategy, the step timer and
the gains scaled to it, the estimator, the arena, the stop sequences, the initial pose)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

from glory_common.params import Param, config_kwargs, make_dynamic, params_of
from glory_sim.model import (
    RobotParamError,
    RobotParams,
    default_robot_yaml,
    load_params,
    make_params,
)

from .arena_plan.bounds import ArenaPlanConfig
from .closed_loop import ClosedLoopConfig
from .config import PlannerConfig
from .estimator import EstimatorConfig
from .paper import PaperConfig
from .path import PathConfig
from .planner import NEXT_GOAL
from .stop_sequence import StopSequenceConfig

DESCRIPTION = 'Glory planner: goal -> one motor command per stepper step (paper Sec. 5).'
NODE_NAME = 'glory_planner'


def _rows(cls, names: tuple[str, ...]) -> list[Param]:
    rows = {p.name: p for p in params_of(cls)}
    return [rows[n] for n in names]


#: When a changed row takes effect (the planner's own rows; the reporting rates).
AT_NEXT_GOAL = 'at the next goal'
AT_ONCE = 'from the next period'
#: The node's rows that change at once, and why that is safe.
REPORTING: dict[str, str] = {
    'status_rate': 'only how often the status is published',
    'diagnostics_period': 'only how often /diagnostics is published',
}

_TABLE: list[Param] = [
    *params_of(PlannerConfig),
    *_rows(
        EstimatorConfig,
        (
            'pos_noise',
            'orientation_min_confidence',
            'bias_prior',
            'bias_prior_mean',
            'friction_prior_rel',
            'floor_slope_prior',
        ),
    ),
    *_rows(ClosedLoopConfig, ('cruise_fraction', 'adaptive_cruise', 'brake_decel')),
    *_rows(PaperConfig, ('moment_fraction', 'optimum_speed')),
    *_rows(
        PathConfig, ('corner_deviation', 'lateral_accel_max', 'max_waypoints', 'max_path_points')
    ),
    *params_of(StopSequenceConfig),
    Param('robot_params', '', "robot YAML (glory_sim format); '' = glory_sim's config/robot.yaml"),
    Param(
        'status_rate',
        10.0,
        'rate of /glory/planner/status',
        unit='Hz',
        min=0.0,
        min_open=True,
        max=1000.0,
    ),
    Param('diagnostics_period', 1.0, 'period of /diagnostics', unit='s', min=0.01),
    Param(
        'sink_timeout',
        1.0,
        'no subscriber on glory/motor_cmd for this long: HOLDING, '
        'ERROR on /diagnostics (the commands go nowhere)',
        unit='s',
        min=0.05,
    ),
    Param(
        'bridge_diagnostics_name',
        'glory_radio: radio_bridge',
        "the radio bridge's "
        "/diagnostics status (its ERROR, or silence once seen: HOLDING); '' = not watched",
    ),
    Param(
        'bridge_diagnostics_timeout',
        3.0,
        'the bridge status older than this (once seen) is stale',
        unit='s',
        min=0.1,
    ),
    Param(
        'stop_answer_timeout',
        8.0,
        '~/stop answers success once the ball is at rest, failure if not at rest this long '
        "after the call, on the node's clock (simulated s with use_sim_time), or at once when "
        'that clock stops for 2 s of wall time (stop_answer.py)',
        unit='s',
        min=0.5,
        max=600.0,
    ),
    Param(
        'stop_rest_time',
        0.5,
        '~/stop: the ball counts as at rest after this long below reached_speed',
        unit='s',
        min=0.0,
        max=10.0,
    ),
    Param(
        'arena_robots',
        [],
        "several robots in one arena: the robots' names (robot1 .. robot9), this one's the "
        'last part of the namespace (-r __ns:=/robotK); [] = one robot, no arena',
        item='str',
    ),
    # several robots (arena_plan/bounds.py; used only with arena_robots)
    *(replace(p, description=f'arena: {p.description}') for p in params_of(ArenaPlanConfig)),
]

#: The node's parameter table: the core configs' rows (ranges enforced there) + node rows.
PARAMS: list[Param] = make_dynamic(
    make_dynamic(_TABLE, AT_NEXT_GOAL, NEXT_GOAL), AT_ONCE, REPORTING
)


def build_config(values: dict) -> PlannerConfig:
    """The core config from the declared values (each sub-config takes its own rows)."""
    return PlannerConfig(
        **config_kwargs(PlannerConfig, values),
        estimator=EstimatorConfig(**config_kwargs(EstimatorConfig, values)),
        closed_loop=ClosedLoopConfig(**config_kwargs(ClosedLoopConfig, values)),
        paper=PaperConfig(**config_kwargs(PaperConfig, values)),
        paths=PathConfig(**config_kwargs(PathConfig, values)),
        stop_sequence=StopSequenceConfig(**config_kwargs(StopSequenceConfig, values)),
    )


def robot_params(path: str, warn: Callable[[str], None]) -> RobotParams:
    """Robot parameters: the given YAML, else glory_sim's config/robot.yaml (source tree,
    or share/glory_sim/config when installed), else Table 1 defaults (warned)."""
    if path:
        return load_params(path)
    try:
        return load_params(default_robot_yaml())
    except RobotParamError as exc:
        warn(f'{exc}: using the Table 1 defaults of glory_sim')
        return make_params()
