"""Dynamic model of the Glory spherical robot (no ROS). Derivation: docs/dynamic_model.md.

Public API (stable; units SI, quaternions (w, x, y, z) body -> map, world z up):

Parameters
    RobotParams                      frozen dataclass, Table 1 defaults (params.py)
    load_params(path=None, overrides=None) -> RobotParams   YAML `robot:` block, validated
    make_params(overrides=None) -> RobotParams                defaults + overrides, validated
    robot_file_block(path, block) -> dict    a node's block of a robot file (mission.py fit)
    RobotParamError                  glory_common ParamError naming the bad parameter and value

Pure functions (planner)
    SPOKES                           4 body-frame spoke unit vectors
    preset_quaternion(name)          'paper_6_1', 'identity', 'spoke1_down'
    mass_properties(params, weight_positions, com_offset=(0,0,0)) -> MassProperties
        .mass kg, .com body m, .inertia_centre / .inertia_com 3x3 kg m^2 (Eqs. (5)-(7))
    com_offset_world(params, quat, weight_positions, com_offset=(0,0,0)) -> (x, y, z) m
    gravity_moment(params, quat, weight_positions, com_offset=(0,0,0), gravity=None)
        -> (Mx, My, Mz) N m about the centre, world frame (Eq. (4) in 3-D)
    Rotations: glory_common.rotations (quat_wxyz_* plain floats), their one home.

Simulator (node, scenario runner, planner prediction)
    Model(params=None, *, level='static'|'complete', position=(0,0), quat=(1,0,0,0),
          omega=(0,0,0), steps=None, weight_positions=None, disturbances=None, seed=None,
          dt=0.01, substeps=1)
    Model.apply_command(direction) -> CommandResult(applied, reason, directions, missed)
    Model.step(dt=None) -> State(t, position, quat, omega, steps, weight_positions)
    Model.state, .steps, .weight_positions, .quat, .omega (map), .omega_body, .position,
    .velocity, .energy(), .com_world(), .mass_properties(), .gravity_at(x, y), .refused,
    .set_state(state), .clone()  (cheap independent copy for predicting forward),
    .props(weight_positions) -> the mass properties a step uses (dynamics' props layout),
    .rollout(commands, dt=None) -> list[State]  (predict on a clone; self unchanged)
    Disturbances(com_offset, floor_max_slope, floor_wavelength, floor_components,
                 missed_step_prob)

Compiled integrator (numba; the same source as dynamics.py, tested equal to Model.step)
    jit.rkmk4_batch(X, h, P, g, R, cr, cs) -> states (T + 1, B, 9): B rollouts over T steps
    jit.warm()                       compile or load numba's cache before a control loop
"""

from .disturbances import Disturbances, FloorField
from .geometry import (
    PRESETS,
    SPOKES,
    MassProperties,
    com_offset_world,
    gravity_moment,
    mass_properties,
    preset_quaternion,
)
from .params import (
    DEFAULT_ROBOT_YAML,
    RobotParamError,
    RobotParams,
    default_robot_yaml,
    load_params,
    make_params,
    robot_file_block,
)
from .sim import LEVELS, CommandResult, Model, State

__all__ = [
    'DEFAULT_ROBOT_YAML',
    'LEVELS',
    'PRESETS',
    'SPOKES',
    'CommandResult',
    'Disturbances',
    'FloorField',
    'MassProperties',
    'Model',
    'RobotParamError',
    'RobotParams',
    'State',
    'default_robot_yaml',
    'com_offset_world',
    'gravity_moment',
    'load_params',
    'make_params',
    'mass_properties',
    'preset_quaternion',
    'robot_file_block',
]
