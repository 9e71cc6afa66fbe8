"""The fit's output file: a YAML override in the robot file's format, and its loader.

Top-level blocks (all keys SI):

* ``robot:`` robot.yaml keys (``rolling_resistance``, ``spin_damping``): the file is a valid
  ``robot_file`` for the simulator and ``robot_params`` for the planner (glory_sim's
  load_params reads this block only, the other blocks are ignored there).
* ``glory_sim:`` the simulator's disturbance parameters of sim.yaml (``com_offset``,
  ``missed_step_prob``, ``floor_max_slope``) to give with ``--param sim.<key>:=<value>``.
* ``glory_planner:`` the planner's assumptions: ``friction`` (its planner.yaml key), and the
  COM-bias prior (``bias_prior`` mean in the body frame, ``bias_prior_std``), which the
  planner's estimator does not read yet (its prior mean is 0).
* ``fit:`` what the fit found beyond those: camera latency, the constant floor gradient,
  standard deviations, identifiability and why, residuals.

A parameter the mission cannot identify is written with its nominal value (and flagged).
"""

from __future__ import annotations

from datetime import UTC, datetime
import math
from pathlib import Path

import yaml

from glory_sim.model import ParamError, RobotParams, load_params

from .replay import FitParams
from .solver import FitResult


def _f(v: float, nd: int = 6) -> float:
    return float(round(float(v), nd))


def adopted_params(res: FitResult) -> FitParams:
    """The parameters the override adopts: each identifiable estimate, else the nominal value
    (the robot file's; no COM offset, latency or slope)."""
    fp, nom, ok = res.params, res.nominal, res.identifiable
    com_ok = all(ok[k] for k in ('com_x', 'com_y', 'com_z'))
    return FitParams(
        com_offset=fp.com_offset if com_ok else nom.com_offset,
        rolling_resistance=(
            fp.rolling_resistance if ok['rolling_resistance'] else nom.rolling_resistance
        ),
        spin_damping=fp.spin_damping if ok['spin_damping'] else nom.spin_damping,
        missed_step_prob=fp.missed_step_prob if ok['missed_step_prob'] else 0.0,
        camera_latency=fp.camera_latency if ok['camera_latency'] else 0.0,
        floor_slope=fp.floor_slope if ok['slope_x'] and ok['slope_y'] else (0.0, 0.0),
    )


def override_dict(res: FitResult, bag: str) -> dict:
    """The override mapping for `res` (see the module docstring)."""
    fp, ok = res.params, res.identifiable
    use = adopted_params(res)
    com, rr, sd = use.com_offset, use.rolling_resistance, use.spin_damping
    slope, lat = use.floor_slope, use.camera_latency
    std = res.std
    com_std = max(std['com_x'], std['com_y'], std['com_z'])
    return {
        'robot': {'rolling_resistance': _f(rr), 'spin_damping': _f(sd)},
        'glory_sim': {
            'com_offset': [_f(c, 7) for c in com],
            'missed_step_prob': _f(use.missed_step_prob),
            'floor_max_slope': _f(math.atan(math.hypot(*slope)), 7),
        },
        'glory_planner': {
            'friction': _f(rr),
            'bias_prior': [_f(c, 7) for c in com],
            'bias_prior_std': _f(max(com_std, 2e-4), 7),
        },
        'fit': {
            'bag': str(bag),
            'date': datetime.now(UTC).isoformat(timespec='seconds'),
            'camera_latency': _f(lat),
            'floor_slope': [_f(s, 7) for s in slope],
            'floor_slope_deg': _f(math.degrees(math.atan(math.hypot(*slope))), 4),
            'estimate': {
                'com_offset': [_f(c, 7) for c in fp.com_offset],
                'rolling_resistance': _f(fp.rolling_resistance),
                'spin_damping': _f(fp.spin_damping),
                'missed_step_prob': _f(fp.missed_step_prob),
                'camera_latency': _f(fp.camera_latency),
                'floor_slope': [_f(s, 7) for s in fp.floor_slope],
            },
            'std': {k: _f(v, 7) for k, v in std.items()}
            | {'missed_step_prob': _f(res.missed.std if res.missed.observable else math.nan)},
            'identifiable': dict(ok),
            'not_identifiable_because': dict(res.reasons),
            'missed_steps_per_motor': [_f(p) for p in res.missed.per_motor],
            'rms_mm': _f(res.rms_mm, 3),
            'rms_nominal_mm': _f(res.rms_nominal_mm, 3),
            'residual_inflation': _f(res.inflation, 3),
            'segment_s': res.segment_s,
            'fit_seconds': _f(res.seconds, 2),
            'mission': {k: _f(v, 4) for k, v in res.stats.items()},
        },
    }


def write_override(path: str | Path, res: FitResult, bag: str) -> dict:
    """Write the override YAML; returns the mapping."""
    data = override_dict(res, bag)
    head = (
        f'# Glory parameters fitted to {bag} by `mission.py fit` (glory_sim.fit, docs/fit.md).\n'
        '# robot: is a robot_file for the simulator and robot_params for the planner;\n'
        '# glory_sim: / glory_planner: are node parameters to pass with --param.\n'
    )
    Path(path).write_text(head + yaml.safe_dump(data, sort_keys=False, width=99))
    return data


def load_override(path: str | Path | None, base: RobotParams | None = None):
    """(RobotParams, FitParams) from an override file (None: the nominal robot).

    Also accepts a plain robot.yaml (then nothing but its robot block is used).
    Raises ParamError naming the file and the bad key.
    """
    if path is None:
        robot = base or load_params()
        return robot, FitParams.nominal(robot)
    robot = load_params(path)
    try:
        data = yaml.safe_load(Path(path).read_text()) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise ParamError(f'cannot read {path}: {exc}') from None
    sim = data.get('glory_sim') or {}
    fit = data.get('fit') or {}
    try:
        com = tuple(float(c) for c in sim.get('com_offset', (0.0, 0.0, 0.0)))
        slope = tuple(float(c) for c in fit.get('floor_slope', (0.0, 0.0)))
        if len(com) != 3 or len(slope) != 2:
            raise ValueError('com_offset needs 3 values and floor_slope 2')
        fp = FitParams(
            com_offset=com,  # type: ignore[arg-type]
            rolling_resistance=robot.rolling_resistance,
            spin_damping=robot.spin_damping,
            missed_step_prob=float(sim.get('missed_step_prob', 0.0)),
            camera_latency=float(fit.get('camera_latency', 0.0)),
            floor_slope=slope,  # type: ignore[arg-type]
        )
    except (TypeError, ValueError) as exc:
        raise ParamError(f'{path}: bad fitted value: {exc}') from None
    return robot, fp
