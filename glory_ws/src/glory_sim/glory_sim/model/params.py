"""Robot parameters: paper Table 1 defaults, loaded from YAML, validated at load.

`RobotParams` is a frozen dataclass; every field is a number in SI units (m, kg, s, rad).
`load_params(path=None, overrides=None)` reads `config/robot.yaml` (or `path`), applies
`overrides` (a mapping of field name -> value) and validates; a bad value raises
`RobotParamError` (a glory_common `ParamError`) naming the parameter, the value and what is
allowed.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields, replace
import math
from pathlib import Path
from typing import Any

from glory_common.params import ParamError
from glory_common.resources import MissingResourceError, package_file
import yaml

# Source-tree location; an installed package has it in share/glory_sim/config instead.
DEFAULT_ROBOT_YAML = Path(__file__).resolve().parents[2] / 'config' / 'robot.yaml'


def default_robot_yaml() -> Path:
    """The package's config/robot.yaml: the source tree, else share/glory_sim/config."""
    try:
        return package_file('glory_sim', 'config/robot.yaml', what='default robot parameters')
    except MissingResourceError as exc:
        raise ParamError(str(exc)) from None


class RobotParamError(ParamError):
    """A robot parameter, a disturbance or a model setting is missing, malformed or out of
    range (a robot file's; scenario files raise `glory_sim.scenario.ScenarioError`)."""


@dataclass(frozen=True)
class RobotParams:
    """Physical description of Glory (Table 1 plus documented placement choices).

    Geometry: four spokes along the tetrahedral unit vectors (see `geometry.SPOKES`), each a
    power screw (solid cylinder, `screw_*`) from `spoke_inner` to `spoke_inner +
    spoke_length` from the centre, a stepper motor (solid cylinder, `motor_*`) centred at
    `motor_centre`, and a weight (point mass `weight_mass`) travelling in
    [`travel_min`, `travel_max`] m from the centre.
    """

    shell_radius: float = 0.29  # m
    shell_mass: float = 2.75  # kg, thin spherical shell
    motor_mass: float = 0.57  # kg, each
    motor_radius: float = 0.021  # m
    motor_length: float = 0.04  # m
    motor_centre: float = 0.23  # m from the centre along the spoke
    screw_mass: float = 0.65  # kg, each
    screw_radius: float = 0.04  # m
    spoke_length: float = 0.16  # m
    spoke_inner: float = 0.05  # m
    weight_mass: float = 1.125  # kg, each
    travel_min: float = 0.05  # m
    travel_max: float = 0.21  # m
    pitch: float = 0.06  # m per revolution
    steps_per_rev: int = 200  # steps per revolution
    max_step_rate: float = 100.0  # steps/s per motor
    holding_torque: float = 0.3187  # N m
    gravity: float = 9.81  # m/s^2
    rolling_resistance: float = 0.77  # N m s/rad, free rocking decays to 5% in 10 s
    spin_damping: float = 0.1  # N m s/rad

    @property
    def step_length(self) -> float:
        """Weight travel per motor step, m: Eq. (12), d_w = l_s / 200."""
        return self.pitch / self.steps_per_rev

    @property
    def step_min(self) -> int:
        """Lowest allowed step count (weight_position = steps * step_length)."""
        return math.ceil(self.travel_min / self.step_length - 1e-9)

    @property
    def step_max(self) -> int:
        """Highest allowed step count."""
        return math.floor(self.travel_max / self.step_length + 1e-9)

    @property
    def total_mass(self) -> float:
        """Total mass, kg (shell + 4 x (motor + screw + weight))."""
        return self.shell_mass + 4.0 * (self.motor_mass + self.screw_mass + self.weight_mass)


_POSITIVE = (
    'shell_radius',
    'shell_mass',
    'motor_length',
    'spoke_length',
    'weight_mass',
    'pitch',
    'max_step_rate',
)
_NON_NEGATIVE = (
    'motor_mass',
    'motor_radius',
    'motor_centre',
    'screw_mass',
    'screw_radius',
    'spoke_inner',
    'travel_min',
    'holding_torque',
    'gravity',
    'rolling_resistance',
    'spin_damping',
)


def _fail(name: str, value: Any, why: str) -> None:
    raise RobotParamError(f'robot parameter {name!r} = {value!r}: {why}')


def validate(p: RobotParams) -> RobotParams:
    """Check every field; return `p` or raise `RobotParamError` naming parameter and value."""
    for f in fields(p):
        v = getattr(p, f.name)
        if f.name == 'steps_per_rev':
            if isinstance(v, bool) or not isinstance(v, int) or v <= 0:
                _fail(f.name, v, 'must be a positive integer (steps per revolution)')
            continue
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            _fail(f.name, v, 'must be a number')
        if not math.isfinite(v):
            _fail(f.name, v, 'must be finite (not NaN or inf)')
    for name in _POSITIVE:
        if getattr(p, name) <= 0.0:
            _fail(name, getattr(p, name), 'must be > 0')
    for name in _NON_NEGATIVE:
        if getattr(p, name) < 0.0:
            _fail(name, getattr(p, name), 'must be >= 0')
    R = p.shell_radius
    if p.travel_max <= p.travel_min:
        _fail('travel_max', p.travel_max, f'must exceed travel_min = {p.travel_min} m')
    if p.travel_max >= R:
        _fail('travel_max', p.travel_max, f'weights would leave the shell (radius {R} m)')
    if p.travel_min < p.spoke_inner - 1e-12:
        _fail('travel_min', p.travel_min, f'below the screw start spoke_inner = {p.spoke_inner} m')
    if p.travel_max > p.spoke_inner + p.spoke_length + 1e-12:
        _fail(
            'travel_max',
            p.travel_max,
            f'beyond the screw end at {p.spoke_inner + p.spoke_length} m from the centre',
        )
    if p.spoke_inner + p.spoke_length >= R:
        _fail('spoke_length', p.spoke_length, f'screw would pierce the shell (radius {R} m)')
    if p.motor_centre + 0.5 * p.motor_length >= R:
        _fail('motor_centre', p.motor_centre, f'motor would pierce the shell (radius {R} m)')
    if p.step_max - p.step_min < 1:
        _fail('pitch', p.pitch, 'step length leaves no step inside the travel range')
    return p


def make_params(overrides: Mapping[str, Any] | None = None, base: RobotParams | None = None):
    """Return validated `RobotParams` from `base` (default Table 1) with `overrides` applied."""
    base = base if base is not None else RobotParams()
    if not overrides:
        return validate(base)
    known = {f.name for f in fields(RobotParams)}
    clean: dict[str, Any] = {}
    for k, v in dict(overrides).items():
        if k not in known:
            raise RobotParamError(
                f'unknown robot parameter {k!r}; known parameters: {", ".join(sorted(known))}'
            )
        if k != 'steps_per_rev' and isinstance(v, int) and not isinstance(v, bool):
            v = float(v)
        clean[k] = v
    return validate(replace(base, **clean))


def robot_file_block(path: str | Path | None, block: str) -> dict[str, Any]:
    """The mapping under the top-level key `block` of a robot file (a node's parameters in
    a `mission.py fit` override: ``glory_sim:``, ``glory_planner:``); {} when the file has
    none or path is empty. Raises RobotParamError (file unreadable, block not a mapping)."""
    if not path:
        return {}
    try:
        data = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise RobotParamError(f'cannot read robot file {path}: {exc}') from None
    value = data.get(block) if isinstance(data, dict) else None
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise RobotParamError(f'{path}: "{block}" must be a mapping, got {type(value).__name__}')
    return dict(value)


def load_params(
    path: str | Path | None = None, overrides: Mapping[str, Any] | None = None
) -> RobotParams:
    """Load `RobotParams` from YAML (top-level key `robot:`), apply overrides, validate.

    path: YAML file; None -> the package's `config/robot.yaml`.
    Raises RobotParamError (file unreadable, not a mapping, unknown key, bad value).
    """
    path = Path(path) if path is not None else default_robot_yaml()
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise RobotParamError(f'cannot read robot parameters from {path}: {exc}') from None
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise RobotParamError(
            f'{path}: expected a mapping with key "robot", got {type(data).__name__}'
        )
    robot = data.get('robot', {})
    if not isinstance(robot, dict):
        raise RobotParamError(f'{path}: "robot" must be a mapping, got {type(robot).__name__}')
    merged = dict(robot)
    merged.update(dict(overrides or {}))
    return make_params(merged)
