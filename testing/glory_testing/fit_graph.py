"""The documented fit workflow through the real graph, for the bench and the slow test.

docs/fit.md's workflow on a hidden robot: ``bringup.py sim-free --set robot_file=HIDDEN``
(simulator with the hidden robot, rendered camera, tracker), ``mission.py record`` alongside,
``mission.py excite`` (the only command publisher), then ``mission.py fit BAG --out FILE``;
the fitted file's ``fit:`` record is judged against the hidden truth: each claimed parameter
within its target and within 3 stated sigma, each unclaimed one with its reason.

`HiddenRobot` (the truth, written as a robot file), `hidden_robots` (seeded), `run_workflow`
(processes started with `glory_testing.launch`, every one stopped by its own id) and `judge`
(`Verdict` rows). bench/eval_fit_graph.py and glory_bringup's test_fit_graph_workflow use them.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from pathlib import Path
import random
import signal
import subprocess
import sys
import time

import yaml

from glory_testing import NodeProcess, launch, script_path, wait_for

BRINGUP = script_path('glory_bringup', 'bringup.py')
MISSION = script_path('glory_bringup', 'mission.py')
RECORD_TOPICS = (
    '/glory/pose',
    '/glory/motor_cmd',
    '/glory/weights',
    '/glory/sim/odom',
    '/glory/tracker/status',
    '/diagnostics',
)
#: the targets (bench_fit's): COM 0.5 mm, rolling resistance 5 %, latency 5 ms, slope 0.1 deg;
#: spin damping and missed steps have none (judged on sigma only)
TARGETS = {
    'com_x': 0.5,
    'com_y': 0.5,
    'com_z': 0.5,
    'rolling_resistance': 5.0,
    'spin_damping': math.inf,
    'camera_latency': 5.0,
    'slope_x': 0.1,
    'slope_y': 0.1,
    'missed_step_prob': math.inf,
}
UNITS = {
    'com_x': 'mm',
    'com_y': 'mm',
    'com_z': 'mm',
    'rolling_resistance': '%',
    'spin_damping': '%',
    'camera_latency': 'ms',
    'slope_x': 'deg',
    'slope_y': 'deg',
    'missed_step_prob': '%',
}


@dataclass(frozen=True)
class HiddenRobot:
    """The truth: rolling resistance N m s/rad, COM offset m (body frame), floor gradient;
    `floor_max_slope` (rad): the simulator's seeded floor field on top, which the fit does
    not model (a rough floor)."""

    name: str
    rolling_resistance: float
    com_offset: tuple[float, float, float]
    floor_slope: tuple[float, float]
    spin_damping: float = 0.1
    missed_step_prob: float = 0.0
    floor_max_slope: float = 0.0

    def write(self, path: Path) -> Path:
        """A robot file: the package's robot.yaml with this rolling resistance and spin
        damping, and the simulator's block (COM offset, slope, missed steps)."""
        from glory_sim.model.params import default_robot_yaml

        data = yaml.safe_load(Path(default_robot_yaml()).read_text())
        data['robot']['rolling_resistance'] = self.rolling_resistance
        data['robot']['spin_damping'] = self.spin_damping
        data['glory_sim'] = {
            'com_offset': list(self.com_offset),
            'floor_slope': list(self.floor_slope),
            'missed_step_prob': self.missed_step_prob,
            'floor_max_slope': self.floor_max_slope,
        }
        path.write_text(yaml.safe_dump(data, sort_keys=False))
        return path

    def truth(self) -> dict[str, float]:
        """Display units (mm, N m s/rad, ms, deg, probability), by parameter name."""
        return {
            'com_x': self.com_offset[0] * 1e3,
            'com_y': self.com_offset[1] * 1e3,
            'com_z': self.com_offset[2] * 1e3,
            'rolling_resistance': self.rolling_resistance,
            'spin_damping': self.spin_damping,
            'camera_latency': 0.0,
            'slope_x': math.degrees(self.floor_slope[0]),
            'slope_y': math.degrees(self.floor_slope[1]),
            'missed_step_prob': self.missed_step_prob,
        }


def hidden_robots(n: int, seed: int = 27) -> list[HiddenRobot]:
    """`n` seeded hidden robots: rolling resistance 0.9..1.1 N m s/rad, COM offset up to
    3 mm per axis, a level floor for every other robot, else a slope up to 0.2 deg."""
    rng = random.Random(seed)
    out = []
    for i in range(n):
        com = tuple(round(rng.uniform(-3e-3, 3e-3), 5) for _ in range(3))
        level = i % 2 == 0
        slope = (
            (0.0, 0.0) if level else tuple(round(rng.uniform(-3.5e-3, 3.5e-3), 5) for _ in 'xy')
        )
        out.append(
            HiddenRobot(
                name=f'hidden{i}',
                rolling_resistance=round(rng.uniform(0.9, 1.1), 3),
                com_offset=com,  # type: ignore[arg-type]
                floor_slope=slope,  # type: ignore[arg-type]
            )
        )
    return out


@dataclass(frozen=True)
class WorkflowRun:
    """One run of the workflow: the bag, the fitted file (None: not written), the exit codes
    and the verbs' output."""

    bag: Path
    fitted: Path | None
    excite_rc: int | None
    fit_rc: int | None
    excite_out: str
    fit_out: str
    seconds: float


def _stop(proc: NodeProcess, timeout: float) -> None:
    """SIGINT to this process (bringup.py forwards it to its nodes), wait, then kill it."""
    proc.signal(signal.SIGINT)
    try:
        wait_for(lambda: not proc.alive(), timeout, 0.2)
    except TimeoutError:
        proc.stop(1.0)


def run_workflow(
    robot: HiddenRobot,
    workdir: Path,
    env: dict[str, str],
    *,
    duration: float = 60.0,
    excite_args: tuple[str, ...] = (),
    log=print,
) -> WorkflowRun:
    """docs/fit.md's workflow on `robot` in `workdir` with the environment `env` (its
    ROS_DOMAIN_ID); `duration` s of excitation, `excite_args` more arguments of the verb."""
    t_start = time.monotonic()
    workdir.mkdir(parents=True, exist_ok=True)
    robot_file = robot.write(workdir / f'{robot.name}.yaml')
    bag = workdir / 'bag'
    rec = launch(
        MISSION,
        'record',
        str(bag),
        '--images',
        'skip',
        '--topics',
        *RECORD_TOPICS,
        env=env,
        log_path=workdir / 'record.log',
        name='record',
    )
    started: list[NodeProcess] = []  # the graph, then the excitation, as they start
    try:
        rec.wait_log('mission record: ready', 60)
        _start_graph_and_excite(robot_file, workdir, env, duration, excite_args, started)
        graph, excite = started
        wait_for(lambda: not excite.alive() or not graph.alive(), duration * 6 + 180, 0.5)
    finally:
        if len(started) > 1 and started[1].alive():
            started[1].stop(10.0)
        _stop(rec, 60.0)
        if started:
            _stop(started[0], 60.0)
    excite = started[1]
    log(f'{robot.name}: excite exit {excite.popen.returncode}: ' + _tail(excite.log(), 3))
    fitted = workdir / 'fitted.yaml'
    fit = subprocess.run(
        [sys.executable, str(MISSION), 'fit', str(bag), '--out', str(fitted)],
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
    )
    return WorkflowRun(
        bag=bag,
        fitted=fitted if fitted.exists() else None,
        excite_rc=excite.popen.returncode,
        fit_rc=fit.returncode,
        excite_out=excite.log(),
        fit_out=fit.stdout + fit.stderr,
        seconds=time.monotonic() - t_start,
    )


def _start_graph_and_excite(
    robot_file: Path,
    workdir: Path,
    env: dict[str, str],
    duration: float,
    excite_args: tuple[str, ...],
    started: list,
) -> None:
    """`bringup.py sim-free` with the robot file, then `mission.py excite` beside it (it
    waits for the simulator), each appended to `started` as soon as it runs."""
    started.append(
        launch(
            BRINGUP,
            'sim-free',
            '--set',
            f'robot_file={robot_file}',
            '--param',
            'viewer.port:=8825',
            env=env,
            log_path=workdir / 'bringup.log',
            name='bringup',
        )
    )
    started.append(
        launch(
            MISSION,
            'excite',
            '--duration',
            f'{duration:g}',
            '--timeout',
            '120',
            *excite_args,
            env=env,
            log_path=workdir / 'excite.log',
            name='excite',
            params={'use_sim_time': True},
        )
    )


def _tail(text: str, n: int) -> str:
    return ' | '.join(line.strip() for line in text.strip().splitlines()[-n:])


@dataclass(frozen=True)
class Verdict:
    """One parameter of one run: truth and claim in display units (UNITS), the claim's sigma,
    claimed or not (and why), within target, within 3 sigma; for rolling resistance and spin
    damping the error and sigma are in % of the truth."""

    name: str
    truth: float
    estimate: float
    sigma: float
    claimed: bool
    reason: str
    error: float
    error_sigma: float  # the error in the unit of `error` (% for the relative ones)

    @property
    def within_target(self) -> bool:
        return abs(self.error) <= TARGETS[self.name]

    @property
    def within_3_sigma(self) -> bool:
        return abs(self.error) <= 3.0 * self.error_sigma


def judge(robot: HiddenRobot, fitted: dict) -> list[Verdict]:
    """Compare the `fit:` record of a fitted file with the truth of `robot`."""
    rec = fitted['fit']
    est, std, ok = rec['estimate'], rec['std'], rec['identifiable']
    why = rec.get('not_identifiable_because', {})
    truth = robot.truth()
    values = {
        'com_x': (est['com_offset'][0] * 1e3, std['com_x'] * 1e3),
        'com_y': (est['com_offset'][1] * 1e3, std['com_y'] * 1e3),
        'com_z': (est['com_offset'][2] * 1e3, std['com_z'] * 1e3),
        'rolling_resistance': (est['rolling_resistance'], std['rolling_resistance']),
        'spin_damping': (est['spin_damping'], std['spin_damping']),
        'camera_latency': (est['camera_latency'] * 1e3, std['camera_latency'] * 1e3),
        'slope_x': (math.degrees(est['floor_slope'][0]), math.degrees(std['slope_x'])),
        'slope_y': (math.degrees(est['floor_slope'][1]), math.degrees(std['slope_y'])),
        'missed_step_prob': (est['missed_step_prob'], std['missed_step_prob']),
    }
    out = []
    for name, (v, s) in values.items():
        t = truth[name]
        if name in ('rolling_resistance', 'spin_damping'):
            e, es = (v / t - 1.0) * 100, s / t * 100
        elif name == 'missed_step_prob':
            e, es = (v - t) * 100, (s if s == s else math.inf) * 100
        else:
            e, es = v - t, s
        out.append(Verdict(name, t, v, s, bool(ok.get(name)), str(why.get(name, '')), e, es))
    return out
