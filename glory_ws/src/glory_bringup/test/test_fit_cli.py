"""mission.py fit / predict / excite as processes: exit codes and messages (issue 17).

The verbs run through ``scripts/mission.py``, as a user runs them. Bags
are synthetic missions written with rosbags (glory_sim.fit.synth). Exit codes as the other
mission verbs: 0 ok, 2 unusable input.
"""

from __future__ import annotations

from pathlib import Path
import subprocess
import sys

from glory_sim.fit.bagio import MOTOR, BagWriter
from glory_sim.fit.replay import FitParams
from glory_sim.fit.synth import OpenLoop, record_mission
from glory_sim.model import load_params, preset_quaternion
from glory_sim.scenario import load_scenario, run_scenario
import numpy as np
import pytest
import yaml

pytestmark = pytest.mark.slow

QUAT0 = preset_quaternion('paper_6_1')
MISSION = Path(__file__).resolve().parents[1] / 'scripts' / 'mission.py'


def verb(name: str, *args: str, timeout: float = 300.0) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(MISSION), name, *args],
        capture_output=True,
        text=True,
        timeout=timeout,
    )


@pytest.fixture(scope='module')
def mission(tmp_path_factory):
    robot = load_params()
    n = 1200
    c = np.zeros((n, 4), dtype=int)
    c[100:400, 1] = 1
    c[401:700, 1] = -1
    path = tmp_path_factory.mktemp('cli') / 'mission'
    record_mission(path, robot, FitParams.nominal(robot), OpenLoop(c), n / 100, quat0=QUAT0)
    return path


def test_fit_refuses_a_bag_without_commands(tmp_path):
    bag = tmp_path / 'poses_only'
    w = BagWriter(bag)
    for k in range(300):
        w.pose('/glory/pose', 100 + k / 30, 0.001 * k, 0.0, 0.29, (1.0, 0.0, 0.0, 0.0))
    w.close()
    r = verb('fit', str(bag), '--out', str(tmp_path / 'f.yaml'))
    assert r.returncode == 2, r.stdout + r.stderr
    assert 'no /glory/motor_cmd' in r.stderr and 'poses_only' in r.stderr
    assert not (tmp_path / 'f.yaml').exists()


def test_fit_refuses_a_bag_without_poses_and_a_missing_bag(tmp_path):
    bag = tmp_path / 'commands_only'
    w = BagWriter(bag)
    for k in range(300):
        w.motor(MOTOR, 100 + k / 100, k, (0, 1, 0, 0))
    w.close()
    r = verb('fit', str(bag), '--out', str(tmp_path / 'f.yaml'))
    assert r.returncode == 2 and 'no /glory/pose messages' in r.stderr
    r = verb('predict', str(tmp_path / 'nope'))
    assert r.returncode == 2 and 'no such bag' in r.stderr


def test_predict_reports_drift_against_the_track(mission, tmp_path):
    png = tmp_path / 'predict.png'
    r = verb('predict', str(mission), '--plot', str(png))
    assert r.returncode == 0, r.stderr
    rows = [line.split() for line in r.stdout.splitlines() if line.strip()[:1].isdigit()]
    assert rows and float(rows[0][0]) == 1.0
    assert all(float(row[1]) < 2.0 for row in rows), r.stdout  # nominal robot, cm
    assert png.stat().st_size > 10_000


def test_predict_refuses_a_bad_robot_file(mission, tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('robot: {rolling_resistance: -1.0}\n')
    r = verb('predict', str(mission), '--robot', str(bad))
    assert r.returncode == 2 and 'rolling_resistance' in r.stderr


def test_excite_writes_a_scenario_the_simulator_runs_without_refusals(tmp_path):
    out = tmp_path / 'excite.yaml'
    r = verb('excite', '--scenario', str(out), '--duration', '20')
    assert r.returncode == 0, r.stderr
    scn = load_scenario(out)
    assert scn.duration == pytest.approx(20.0)
    traj = run_scenario(scn)
    assert traj.refused == 0
    xy = np.array([row[1:3] for row in traj.rows])
    assert np.ptp(xy[:, 0]) > 0.2  # it rolls
    assert yaml.safe_load(out.read_text())['name'] == 'excite'
    r = verb('excite', '--duration', '-1')
    assert r.returncode == 2


@pytest.fixture(scope='module')
def leaning_mission(tmp_path_factory):
    """12 s of pushes on a robot with a 2 mm COM offset and 20 % more rolling resistance."""
    robot = load_params()
    truth = FitParams(
        com_offset=(0.002, -0.001, 0.001),
        rolling_resistance=robot.rolling_resistance * 1.2,
        spin_damping=robot.spin_damping,
    )
    n = 1200
    c = np.zeros((n, 4), dtype=int)
    c[100:400, 1] = 1
    c[401:700, 2] = 1
    c[701:1000, 1] = -1
    path = tmp_path_factory.mktemp('cli') / 'leaning'
    record_mission(path, truth.robot(robot), truth, OpenLoop(c), n / 100, quat0=QUAT0, seed=2)
    return path


def test_a_fit_stopped_by_the_iteration_limit_claims_nothing_and_exits_1(
    leaning_mission, tmp_path
):
    """Two iterations cannot reach the minimum from the nominal robot: NOT CONVERGED, the file
    written with the nominal values and the reason, exit 1; every printed line < 100 chars.
    The same bag with the default limit converges and claims (exit 0)."""
    robot = load_params()
    out = tmp_path / 'stopped.yaml'
    r = verb('fit', str(leaning_mission), '--out', str(out), '--max-iter', '2')
    assert r.returncode == 1, r.stdout + r.stderr
    assert 'NOT CONVERGED: the iteration limit (2) was reached' in r.stdout, r.stdout
    assert 'NOTHING CLAIMED' in r.stdout and 'claims nothing' in r.stderr
    data = yaml.safe_load(out.read_text())
    assert data['fit']['converged'] is False and 'NOT CONVERGED' in data['fit']['claims_withdrawn']
    assert not any(data['fit']['identifiable'].values())
    assert data['glory_sim']['com_offset'] == [0.0, 0.0, 0.0]
    assert data['robot']['rolling_resistance'] == robot.rolling_resistance
    assert max(len(line) for line in r.stdout.splitlines()) < 100
    done = verb('fit', str(leaning_mission), '--out', str(tmp_path / 'done.yaml'))
    assert done.returncode == 0, done.stdout + done.stderr
    fit = yaml.safe_load((tmp_path / 'done.yaml').read_text())['fit']
    assert fit['converged'] is True and fit['claims_withdrawn'] == ''
    assert abs(fit['estimate']['com_offset'][0] - 0.002) < 5e-4
    # every line but the command to copy (its path is the user's): under 100 characters
    prose = [ln for ln in done.stdout.splitlines() if not ln.startswith('  bringup.py sim ')]
    assert max(len(line) for line in prose) < 100, done.stdout
    assert f'  bringup.py sim --set robot_file={tmp_path / "done.yaml"}' in done.stdout


def _override(path: Path, bag: Path, rr_factor: float, rr_std: float) -> Path:
    """A fitted file for `bag` claiming rolling resistance x rr_factor (std rr_std x nominal)."""
    robot = load_params()
    rr = robot.rolling_resistance * rr_factor
    names = ('com_x', 'com_y', 'com_z', 'spin_damping', 'camera_latency', 'slope_x', 'slope_y')
    path.write_text(
        yaml.safe_dump(
            {
                'robot': {'rolling_resistance': rr, 'spin_damping': robot.spin_damping},
                'fit': {
                    'bag': str(bag),
                    'estimate': {'rolling_resistance': rr, 'com_offset': [0.0, 0.0, 0.0]},
                    'std': {'rolling_resistance': rr_std * robot.rolling_resistance},
                    'identifiable': {'rolling_resistance': True} | dict.fromkeys(names, False),
                },
            }
        )
    )
    return path


def test_predict_says_when_the_model_predicts_worse_than_the_nominal_and_why(mission, tmp_path):
    """The mission's robot is the nominal one. A file claiming 15 % more rolling resistance
    to 0.5 % predicts it worse: said, with both drifts and the 30 sigma difference; the same
    claim with a 10 % std is within 3 sigma of the nominal: the fit cannot tell them apart."""
    far = _override(tmp_path / 'far.yaml', mission, 1.15, 0.005)
    r = verb('predict', str(mission), '--robot', str(far))
    assert r.returncode == 0, r.stderr
    out = ' '.join(r.stdout.split())
    assert 'predicts the mission WORSE than the nominal model: rms drift' in out, r.stdout
    assert 'on the mission it was fitted to' in out
    assert 'rolling_resistance (30 sigma)' in out and 'does not describe the robot' in out
    near = _override(tmp_path / 'near.yaml', mission, 1.15, 0.1)
    r = verb('predict', str(mission), '--robot', str(near))
    out = ' '.join(r.stdout.split())
    assert 'WORSE' in out and 'cannot tell this robot from the nominal one' in out, r.stdout
    assert 'rolling_resistance, 1.5 sigma' in out
    assert max(len(line) for line in r.stdout.splitlines()) < 100


def test_fit_and_predict_read_one_robot_of_an_arena_bag(tmp_path):
    """Robot 2's recording under /robot2 (issue 26): `predict --robot robot2` replays it with
    a robot YAML given as --robot-file; a robot the bag does not hold is one line, exit 2."""
    robot = load_params()
    c = np.zeros((1200, 4), dtype=int)
    c[100:400, 1] = 1
    c[401:700, 1] = -1
    bag = tmp_path / 'arena'
    truth = FitParams.nominal(robot)
    record_mission(bag, robot, truth, OpenLoop(c), 12.0, quat0=QUAT0, namespace='/robot2')
    nominal = tmp_path / 'nominal.yaml'
    r = verb('predict', str(bag), '--robot', 'robot2', '--robot-file', str(nominal))
    assert r.returncode == 2 and str(nominal) in r.stderr  # the YAML is read: it is missing
    r = verb('predict', str(bag), '--robot', 'robot2')
    assert r.returncode == 0, r.stderr
    rows = [line.split() for line in r.stdout.splitlines() if line.strip()[:1].isdigit()]
    assert rows and all(float(row[1]) < 2.0 for row in rows), r.stdout  # its own track, cm
    r = verb('fit', str(bag), '--robot', 'robot1', '--out', str(tmp_path / 'f.yaml'))
    assert r.returncode == 2, r.stdout + r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and 'no topics under /robot1 (robots found: robot2)' in lines[0]
    assert not (tmp_path / 'f.yaml').exists()
