"""The fit's output file: a YAML override in the robot file's format, and its loader.

Top-level blocks (all keys SI):

* ``robot:`` robot.yaml keys (``rolling_resistance``, ``spin_damping``): the file is a valid
  ``robot_file`` for the simulator and ``robot_params`` for the planner (glory_sim's
  load_params reads this block only, the other blocks are ignored there).
* ``glory_sim:`` the simulator node's parameters (sim.yaml names): ``com_offset``,
  ``missed_step_prob``, ``floor_slope`` (the constant gradient), ``camera_latency``. The
  node, given the file as ``robot_file``, takes them for its parameters left at their
  defaults (glory_common.params.fill_defaults).
* ``glory_planner:`` the planner node's assumptions (planner.yaml names): ``friction``, the
  COM-bias prior ``bias_prior_mean`` (body frame, where the estimator's bias starts) and
  ``bias_prior`` (its std), ``friction_prior_rel`` (the rolling resistance's prior std
  relative to it: 3 times the fit's stated std) and ``floor_slope_prior`` (the fitted
  constant floor gradient, where the estimator's floor disturbance starts; issue 24); taken
  the same way from ``robot_params``.
* ``fit:`` the record of the fit: every estimate (adopted or not), standard deviations,
  identifiability and why, residuals, the mission's statistics.

So ``bringup.py sim --set robot_file=FILE`` runs the fitted robot and the planner's fitted
assumptions (both nodes receive the file).

A parameter the mission cannot identify is written with its nominal value (and flagged).
"""

from __future__ import annotations

from datetime import UTC, datetime
import math
from pathlib import Path

import yaml

from glory_sim.model import RobotParamError, RobotParams, load_params

from .replay import FitParams
from .solver import FitResult

#: the planner's COM-bias prior std is at least this: its planar estimator's bias also takes
#: up what its model leaves out, beyond the fitted COM offset
BIAS_PRIOR_MIN_M = 0.001
#: the planner's friction prior std relative to the fitted value is at least this (its planar
#: model's rolling resistance also takes up what it leaves out); unidentified: its default
FRICTION_PRIOR_MIN_REL = 0.05
FRICTION_PRIOR_UNKNOWN_REL = 0.5


def _f(v: float, nd: int = 6) -> float:
    return float(round(float(v), nd))


def friction_prior_rel(res: FitResult) -> float:
    """The planner's rolling-resistance prior std relative to the fitted value: 3 times the
    fit's stated std (a prior the estimator can trust at 3 sigma), at least
    ``FRICTION_PRIOR_MIN_REL``; the planner's default 0.5 when the fit could not identify it."""
    if not res.identifiable['rolling_resistance']:
        return FRICTION_PRIOR_UNKNOWN_REL
    rr = res.params.rolling_resistance
    return max(3.0 * res.std['rolling_resistance'] / rr, FRICTION_PRIOR_MIN_REL)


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
            'floor_slope': [_f(s, 7) for s in slope],
            'camera_latency': _f(lat),
        },
        'glory_planner': {
            'friction': _f(rr),
            'bias_prior_mean': [_f(c, 7) for c in com],
            'bias_prior': _f(max(3.0 * com_std, BIAS_PRIOR_MIN_M), 7),
            'friction_prior_rel': _f(friction_prior_rel(res), 4),
            'floor_slope_prior': [_f(s, 7) for s in slope],
        },
        'fit': {
            'bag': str(bag),
            'date': datetime.now(UTC).isoformat(timespec='seconds'),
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
            'combinations': [
                {
                    'text': c.text(),
                    'names': list(c.names),
                    'coefficients': list(c.coefficients),
                    'value': _f(c.value, 6),
                    'std': _f(c.std, 6),
                    'units': 'scaled (see text)',
                }
                for c in res.combinations
            ],
            'missed_steps_per_motor': [_f(p) for p in res.missed.per_motor],
            'converged': res.converged,
            'convergence': res.convergence,
            'iterations': res.iterations,
            'claims_withdrawn': res.withdrawn,
            # what the replay replayed: moves commanded and executed (/glory/weights), and
            # the commands the simulator did not execute (its diagnostics; None: not known)
            'moves_commanded': int(res.missed.commanded.sum()),
            'moves_executed': int(res.missed.executed.sum()),
            'commands_not_executed': None if res.dropped is None else dict(res.dropped),
            'rms_mm': _f(res.rms_mm, 3),
            'rms_nominal_mm': _f(res.rms_nominal_mm, 3),
            'residual_inflation': _f(res.inflation, 3),
            'segment_s': res.segment_s,
            'process_noise': res.process_noise,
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
        "# glory_sim: / glory_planner: are those nodes' parameters, taken by each node\n"
        '# given this file (robot_file / robot_params) for its parameters left at default.\n'
    )
    Path(path).write_text(head + yaml.safe_dump(data, sort_keys=False, width=99))
    return data


def load_override(path: str | Path | None, base: RobotParams | None = None):
    """(RobotParams, FitParams) from an override file (None: the nominal robot).

    Also accepts a plain robot.yaml (then nothing but its robot block is used).
    Raises RobotParamError naming the file and the bad key.
    """
    if path is None:
        robot = base or load_params()
        return robot, FitParams.nominal(robot)
    robot = load_params(path)
    try:
        data = yaml.safe_load(Path(path).read_text()) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise RobotParamError(f'cannot read {path}: {exc}') from None
    sim = data.get('glory_sim') or {}
    try:
        com = tuple(float(c) for c in sim.get('com_offset', (0.0, 0.0, 0.0)))
        slope = tuple(float(c) for c in sim.get('floor_slope', (0.0, 0.0)))
        if len(com) != 3 or len(slope) != 2:
            raise ValueError('com_offset needs 3 values and floor_slope 2')
        fp = FitParams(
            com_offset=com,  # type: ignore[arg-type]
            rolling_resistance=robot.rolling_resistance,
            spin_damping=robot.spin_damping,
            missed_step_prob=float(sim.get('missed_step_prob', 0.0)),
            camera_latency=float(sim.get('camera_latency', 0.0)),
            floor_slope=slope,  # type: ignore[arg-type]
        )
    except (TypeError, ValueError) as exc:
        raise RobotParamError(f'{path}: bad fitted value: {exc}') from None
    return robot, fp


def read_record(path: str | Path | None) -> dict:
    """The `fit:` record of an override file ({} for None, a plain robot.yaml or a file
    that cannot be read: load_override has said why already)."""
    if path is None:
        return {}
    try:
        data = yaml.safe_load(Path(path).read_text()) or {}
    except (OSError, yaml.YAMLError):
        return {}
    rec = data.get('fit') if isinstance(data, dict) else None
    return rec if isinstance(rec, dict) else {}


def shifts_from_nominal(record: dict, robot: RobotParams) -> list[tuple[str, float]]:
    """(name, |adopted - nominal| / stated std) of each parameter the record claims, from
    the `fit:` record of an override (`robot`: the nominal robot): how far the fit tells
    the robot from the nominal one, in its own sigmas."""
    est, std, ok = (
        record.get('estimate', {}),
        record.get('std', {}),
        record.get('identifiable', {}),
    )
    rows = []
    for i, axis in enumerate('xyz'):
        rows.append((f'com_{axis}', est.get('com_offset', [0.0] * 3)[i], 0.0))
    rows.append(('rolling_resistance', est.get('rolling_resistance'), robot.rolling_resistance))
    rows.append(('spin_damping', est.get('spin_damping'), robot.spin_damping))
    rows.append(('camera_latency', est.get('camera_latency'), 0.0))
    for i, axis in enumerate('xy'):
        rows.append((f'slope_{axis}', est.get('floor_slope', [0.0] * 2)[i], 0.0))
    rows.append(('missed_step_prob', est.get('missed_step_prob'), 0.0))
    out = []
    for name, value, nominal in rows:
        sd = std.get(name)
        if not ok.get(name) or value is None or not sd or not math.isfinite(sd):
            continue
        out.append((name, abs(float(value) - nominal) / float(sd)))
    return out
