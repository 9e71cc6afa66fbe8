"""Scenario files for the dynamic model: load, validate, run, write CSV, plot (no ROS).

Scenario YAML (all keys optional except `duration`; units SI)::

    name: exp61
    duration: 30.0              # s
    dt: 0.01                    # s, fixed step (paper Sec. 6)
    substeps: 1                 # integrator steps per dt
    level: static               # static (Eq. 2) | complete (Eq. 1)
    seed: 1                     # seeds missed steps, floor field, random com offset
    initial:
      orientation: paper_6_1    # preset name, or [w, x, y, z]
      position: [0.0, 0.0]      # m, centre (x, y)
      omega: [0.0, 0.0, 0.0]    # rad/s, map frame
      weights: [0.16, 0.21, 0.14, 0.08]   # m along spokes 1..4 ...
      # weights_steps: [533, 700, 467, 267]   # ... or step counts
    motors:                     # a constant status or a schedule of statuses
      constant: [0, 0, 0, 0]
      # schedule: [{t: 0.0, status: [1, 0, -1, 0]}, {t: 0.5, status: [0, 0, 0, 0]}]
    disturbances:
      com_offset: [0.0, 0.0, 0.0]   # m, body frame
      com_offset_std: 0.0           # m, extra seeded random offset per axis
      floor_max_slope: 0.0          # rad
      floor_wavelength: 1.0         # m
      floor_components: 4
      floor_slope: [0.0, 0.0]       # constant floor gradient dh/dx, dh/dy (a tilted floor)
      missed_step_prob: 0.0
    robot_file: null            # robot YAML (default config/robot.yaml)
    robot: {rolling_resistance: 0.77}   # parameter overrides

A schedule entry's status is commanded every step from its time t until the next entry.
A refused status (reversal, travel, rate) holds the motors for that step and is counted.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
import math
from pathlib import Path
import random
from typing import Any

from glory_common.params import ParamError
import yaml

from .model import (
    Disturbances,
    Model,
    RobotParamError,
    RobotParams,
    load_params,
    preset_quaternion,
)

CSV_COLUMNS = (
    't',
    'x',
    'y',
    'qw',
    'qx',
    'qy',
    'qz',
    'wx',
    'wy',
    'wz',
    'w1',
    'w2',
    'w3',
    'w4',
    'energy',
)

_TOP_KEYS = {
    'name',
    'description',
    'duration',
    'dt',
    'substeps',
    'level',
    'seed',
    'initial',
    'motors',
    'disturbances',
    'robot_file',
    'robot',
}
_INITIAL_KEYS = {'orientation', 'position', 'omega', 'weights', 'weights_steps'}
_DIST_KEYS = {
    'com_offset',
    'com_offset_std',
    'floor_max_slope',
    'floor_wavelength',
    'floor_components',
    'missed_step_prob',
    'floor_slope',
}


class ScenarioError(ParamError):
    """A scenario file is unreadable or has a missing, unknown or out-of-range value."""


@dataclass(frozen=True)
class Scenario:
    """A validated scenario (see the module docstring for the YAML form)."""

    name: str
    duration: float
    dt: float
    substeps: int
    level: str
    seed: int | None
    params: RobotParams
    quat: tuple[float, float, float, float]
    position: tuple[float, float]
    omega: tuple[float, float, float]
    weights: tuple[float, ...] | None
    weights_steps: tuple[int, ...] | None
    schedule: tuple[tuple[float, tuple[int, int, int, int]], ...]
    disturbances: Disturbances
    source: str = ''
    extra: dict = field(default_factory=dict)

    def make_model(self) -> Model:
        """The `Model` at this scenario's initial state (same as `build_model(self)`)."""
        return build_model(self)


def _err(where: str, msg: str) -> ScenarioError:
    return ScenarioError(f'{where}: {msg}')


def _num(where: str, v: Any, *, positive: bool = False, minimum: float | None = None) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise _err(where, f'expected a finite number, got {v!r}')
    if positive and v <= 0:
        raise _err(where, f'must be > 0, got {v!r}')
    if minimum is not None and v < minimum:
        raise _err(where, f'must be >= {minimum}, got {v!r}')
    return float(v)


def _vec(where: str, v: Any, n: int) -> tuple[float, ...]:
    if not isinstance(v, (list, tuple)) or len(v) != n:
        raise _err(where, f'expected a list of {n} numbers, got {v!r}')
    return tuple(_num(f'{where}[{i}]', x) for i, x in enumerate(v))


def _status(where: str, v: Any) -> tuple[int, int, int, int]:
    if not isinstance(v, (list, tuple)) or len(v) != 4:
        raise _err(where, f'expected 4 motor statuses from {{-1, 0, 1}}, got {v!r}')
    for i, x in enumerate(v):
        if isinstance(x, bool) or not isinstance(x, int) or x not in (-1, 0, 1):
            raise _err(f'{where}[{i}]', f'motor status must be -1, 0 or 1, got {x!r}')
    return tuple(v)  # type: ignore[return-value]


def _mapping(where: str, v: Any, keys: set[str]) -> dict:
    if v is None:
        return {}
    if not isinstance(v, dict):
        raise _err(where, f'expected a mapping, got {type(v).__name__}')
    unknown = set(v) - keys
    if unknown:
        raise _err(where, f'unknown key(s) {sorted(unknown)}; allowed: {sorted(keys)}')
    return v


def parse_scenario(data: Any, source: str = '<scenario>', base_dir: Path | None = None):
    """Validate a scenario mapping (as loaded from YAML) into a `Scenario`; a relative
    `robot_file` is taken from `base_dir`."""
    top = _mapping(source, data, _TOP_KEYS)
    duration, dt, substeps, level, seed = _timing(top, source)
    params = _robot(top, source, base_dir)
    quat, position, omega, weights, weights_steps = _initial(top, source, params)
    name = top.get('name', Path(source).stem)
    return Scenario(
        name=str(name),
        duration=duration,
        dt=dt,
        substeps=substeps,
        level=level,
        seed=seed,
        params=params,
        quat=quat,  # type: ignore[arg-type]
        position=position,  # type: ignore[arg-type]
        omega=omega,  # type: ignore[arg-type]
        weights=weights,
        weights_steps=weights_steps,
        schedule=_schedule(top, source),
        disturbances=_disturbances(top, source, seed),
        source=source,
    )


def _timing(top: dict, source: str) -> tuple[float, float, int, str, int | None]:
    """duration [s], dt [s], substeps, model level and seed of a scenario mapping."""
    if 'duration' not in top:
        raise _err(source, 'missing required key "duration" (s)')
    duration = _num(f'{source}: duration', top['duration'], positive=True)
    dt = _num(f'{source}: dt', top.get('dt', 0.01), positive=True)
    if duration / dt > 1e7:
        raise _err(f'{source}: duration', f'{duration} s at dt {dt} s is over 1e7 steps')
    substeps = top.get('substeps', 1)
    if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
        raise _err(f'{source}: substeps', f'expected an integer >= 1, got {substeps!r}')
    level = top.get('level', 'static')
    if level not in ('static', 'complete'):
        raise _err(f'{source}: level', f'must be "static" or "complete", got {level!r}')
    seed = top.get('seed')
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int)):
        raise _err(f'{source}: seed', f'expected an integer, got {seed!r}')
    return duration, dt, substeps, level, seed


def _robot(top: dict, source: str, base_dir: Path | None) -> RobotParams:
    """The robot parameters: `robot_file` (relative to `base_dir`) with the `robot` overrides."""
    robot_file = top.get('robot_file')
    if robot_file is not None:
        if not isinstance(robot_file, str):
            raise _err(f'{source}: robot_file', f'expected a path, got {robot_file!r}')
        rp = Path(robot_file)
        if not rp.is_absolute() and base_dir is not None:
            rp = base_dir / rp
        robot_file = rp
    overrides = top.get('robot') or {}
    if not isinstance(overrides, dict):
        raise _err(f'{source}: robot', 'expected a mapping of parameter overrides')
    try:
        return load_params(robot_file, overrides)
    except RobotParamError as exc:
        raise _err(f'{source}: robot', str(exc)) from None


def _initial(top: dict, source: str, params: RobotParams) -> tuple:
    """The initial state: quaternion (w, x, y, z), position [m], omega [rad/s], weights [m] or
    weights_steps (one of them None)."""
    ini = _mapping(f'{source}: initial', top.get('initial'), _INITIAL_KEYS)
    orient = ini.get('orientation', 'identity')
    if isinstance(orient, str):
        try:
            quat = preset_quaternion(orient)
        except KeyError as exc:
            raise _err(f'{source}: initial.orientation', str(exc.args[0])) from None
    else:
        quat = _vec(f'{source}: initial.orientation', orient, 4)
        n = math.sqrt(sum(c * c for c in quat))
        if n < 1e-9:
            raise _err(f'{source}: initial.orientation', f'zero quaternion {orient!r}')
        quat = tuple(c / n for c in quat)
    position = _vec(f'{source}: initial.position', ini.get('position', [0.0, 0.0]), 2)
    omega = _vec(f'{source}: initial.omega', ini.get('omega', [0.0, 0.0, 0.0]), 3)
    if 'weights' in ini and 'weights_steps' in ini:
        raise _err(f'{source}: initial', 'give either "weights" (m) or "weights_steps"')
    weights = _weights(ini, source, params)
    return quat, position, omega, weights, _weights_steps(ini, source, params)


def _weights(ini: dict, source: str, params: RobotParams) -> tuple[float, ...] | None:
    if 'weights' not in ini:
        return None
    weights = _vec(f'{source}: initial.weights', ini['weights'], 4)
    for i, d in enumerate(weights):
        if not params.travel_min - 1e-9 <= d <= params.travel_max + 1e-9:
            raise _err(
                f'{source}: initial.weights[{i}]',
                f'{d} m outside the travel [{params.travel_min}, {params.travel_max}] m',
            )
    return weights


def _weights_steps(ini: dict, source: str, params: RobotParams) -> tuple[int, ...] | None:
    if 'weights_steps' not in ini:
        return None
    ws = ini['weights_steps']
    if (
        not isinstance(ws, list)
        or len(ws) != 4
        or not all(isinstance(n, int) and not isinstance(n, bool) for n in ws)
    ):
        raise _err(f'{source}: initial.weights_steps', f'expected 4 integers, got {ws!r}')
    for i, n in enumerate(ws):
        if not params.step_min <= n <= params.step_max:
            raise _err(
                f'{source}: initial.weights_steps[{i}]',
                f'{n} outside [{params.step_min}, {params.step_max}]',
            )
    return tuple(ws)


def _schedule(top: dict, source: str) -> tuple[tuple[float, tuple[int, int, int, int]], ...]:
    """The motor schedule: (t [s], status) entries, a constant status as one entry at 0."""
    mot = _mapping(f'{source}: motors', top.get('motors'), {'constant', 'schedule'})
    if 'constant' in mot and 'schedule' in mot:
        raise _err(f'{source}: motors', 'give either "constant" or "schedule"')
    if 'schedule' not in mot:
        return ((0.0, _status(f'{source}: motors.constant', mot.get('constant', [0] * 4))),)
    sch = mot['schedule']
    if not isinstance(sch, list) or not sch:
        raise _err(f'{source}: motors.schedule', 'expected a non-empty list of {t, status}')
    schedule = []
    last = -math.inf
    for i, e in enumerate(sch):
        w = f'{source}: motors.schedule[{i}]'
        e = _mapping(w, e, {'t', 'status'})
        if 't' not in e or 'status' not in e:
            raise _err(w, 'each entry needs "t" (s) and "status" (4 of -1, 0, 1)')
        t = _num(f'{w}.t', e['t'], minimum=0.0)
        if t <= last:
            raise _err(f'{w}.t', f'times must increase, {t} after {last}')
        last = t
        schedule.append((t, _status(f'{w}.status', e['status'])))
    return tuple(schedule)


def _disturbances(top: dict, source: str, seed: int | None) -> Disturbances:
    """The disturbances (a random COM offset drawn from `seed` when `com_offset_std` > 0)."""
    dd = _mapping(f'{source}: disturbances', top.get('disturbances'), _DIST_KEYS)
    off = list(_vec(f'{source}: disturbances.com_offset', dd.get('com_offset', [0, 0, 0]), 3))
    std = _num(f'{source}: disturbances.com_offset_std', dd.get('com_offset_std', 0.0), minimum=0)
    if std > 0.0:
        rng = random.Random(None if seed is None else seed * 104729 + 3)
        off = [o + rng.gauss(0.0, std) for o in off]
    comps = dd.get('floor_components', 4)
    if isinstance(comps, bool) or not isinstance(comps, int):
        raise _err(f'{source}: disturbances.floor_components', f'expected an int, got {comps!r}')
    where = f'{source}: disturbances'
    try:
        return Disturbances(
            com_offset=tuple(off),
            floor_max_slope=_num(f'{where}.floor_max_slope', dd.get('floor_max_slope', 0.0)),
            floor_wavelength=_num(f'{where}.floor_wavelength', dd.get('floor_wavelength', 1.0)),
            floor_components=comps,
            missed_step_prob=_num(f'{where}.missed_step_prob', dd.get('missed_step_prob', 0.0)),
            floor_slope=tuple(_vec(f'{where}.floor_slope', dd.get('floor_slope', [0, 0]), 2)),
        )
    except RobotParamError as exc:
        raise _err(where, str(exc)) from None


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario YAML file; ScenarioError says what and where."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise ScenarioError(f'cannot read scenario {path}: {exc.strerror or exc}') from None
    except yaml.YAMLError as exc:
        raise ScenarioError(f'{path}: not valid YAML: {exc}') from None
    return parse_scenario(data, str(path), path.parent)


def build_model(scn: Scenario) -> Model:
    """The `Model` at the scenario's initial state."""
    return Model(
        scn.params,
        level=scn.level,
        position=scn.position,
        quat=scn.quat,
        omega=scn.omega,
        steps=scn.weights_steps,
        weight_positions=scn.weights,
        disturbances=scn.disturbances,
        seed=scn.seed,
        dt=scn.dt,
        substeps=scn.substeps,
    )


def _row(m: Model) -> tuple[float, ...]:
    w = m.omega
    return (m.t, *m.position, *m.quat, *w, *m.weight_positions, m.energy())


@dataclass
class Trajectory:
    """Result of `run_scenario`: rows in CSV_COLUMNS order and the count of refused statuses."""

    rows: list[tuple[float, ...]]
    refused: int
    model: Model


def run_scenario(scn: Scenario) -> Trajectory:
    """Integrate the scenario: one row at t = 0 and one after every step."""
    m = build_model(scn)
    rows = [_row(m)]
    n = round(scn.duration / scn.dt)
    sched = scn.schedule
    k = 0
    for i in range(n):
        t = i * scn.dt
        while k + 1 < len(sched) and sched[k + 1][0] <= t + 1e-9:
            k += 1
        status = sched[k][1] if sched[k][0] <= t + 1e-9 else (0, 0, 0, 0)
        if any(status):
            m.apply_command(status)
        m.step()
        rows.append(_row(m))
    return Trajectory(rows=rows, refused=m.refused, model=m)


def write_csv(path: str | Path, rows: list[tuple[float, ...]]) -> None:
    """Write rows with the header CSV_COLUMNS (weights in m)."""
    with open(path, 'w', newline='') as fh:
        w = csv.writer(fh)
        w.writerow(CSV_COLUMNS)
        for r in rows:
            w.writerow([f'{v:.10g}' for v in r])


def plot(path: str | Path, rows: list[tuple[float, ...]], title: str = '') -> None:
    """Figure like the paper's Figs. 6-7: distance from start and speed vs time, xy path."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    t = [r[0] for r in rows]
    x = [r[1] for r in rows]
    y = [r[2] for r in rows]
    dist = [math.hypot(a - x[0], b - y[0]) for a, b in zip(x, y, strict=True)]
    speed = [0.0] + [
        math.hypot(x[i] - x[i - 1], y[i] - y[i - 1]) / max(t[i] - t[i - 1], 1e-12)
        for i in range(1, len(t))
    ]
    fig = plt.figure(figsize=(10, 5))
    a1 = fig.add_subplot(2, 2, 1)
    a1.plot(t, dist)
    a1.set_ylabel('distance from start (m)')
    a2 = fig.add_subplot(2, 2, 3)
    a2.plot(t, speed)
    a2.set_xlabel('t (s)')
    a2.set_ylabel('speed (m/s)')
    a3 = fig.add_subplot(1, 2, 2)
    a3.plot(x, y)
    a3.plot(x[:1], y[:1], 'go')
    a3.plot(x[-1:], y[-1:], 'rs')
    a3.set_aspect('equal', adjustable='datalim')
    a3.set_xlabel('x (m)')
    a3.set_ylabel('y (m)')
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
