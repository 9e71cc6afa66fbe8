"""Scenario runner: the shipped scenarios, the CSV contract, and bad scenario files."""

import csv
import importlib.util
import math
from pathlib import Path
import subprocess
import sys

from glory_common.rotations import quat_wxyz_rotate
from glory_sim.model import mass_properties
from glory_sim.scenario import (
    CSV_COLUMNS,
    ScenarioError,
    load_scenario,
    parse_scenario,
    run_scenario,
)
import numpy as np
import pytest

PKG = Path(__file__).resolve().parents[1]
SCRIPT = PKG / 'scripts' / 'simulate.py'
SCEN = PKG / 'scenarios'


def _simulate_main():
    spec = importlib.util.spec_from_file_location('simulate_script', SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.main


def test_exp61_settles_com_below_centre_after_rolling_r_times_tilt():
    scn = load_scenario(SCEN / 'exp61.yaml')
    assert scn.quat == pytest.approx((math.sqrt(0.5), 0, 0, math.sqrt(0.5)))
    traj = run_scenario(scn)
    m = traj.model
    mp = mass_properties(scn.params, m.weight_positions)
    c0 = np.array(quat_wxyz_rotate(scn.quat, mp.com))
    a = np.linalg.norm(c0)
    tilt0 = math.acos(-c0[2] / a)  # angle between the offset and the downward vertical
    assert tilt0 > math.radians(95)  # starts with the centre of mass slightly above the centre
    c1 = np.array(m.com_world())
    assert c1[2] == pytest.approx(-a, abs=1e-6)  # settled straight below the centre
    assert math.hypot(c1[0], c1[1]) < 1e-4
    assert math.hypot(*m.velocity[:2]) < 1e-3
    x, y = m.position
    dist = math.hypot(x, y)
    assert dist == pytest.approx(scn.params.shell_radius * tilt0, rel=0.01)
    # it rolled toward the side the centre of mass was shifted to
    assert (x * c0[0] + y * c0[1]) / (dist * math.hypot(c0[0], c0[1])) > 0.999
    assert traj.refused == 0


def test_csv_contract_and_plot(tmp_path):
    main = _simulate_main()
    out, png = tmp_path / 'traj.csv', tmp_path / 'p.png'
    assert (
        main(
            ['--scenario', str(SCEN / 'moving_weight.yaml'), '--out', str(out), '--plot', str(png)]
        )
        == 0
    )
    with open(out) as fh:
        rows = list(csv.reader(fh))
    assert tuple(rows[0]) == CSV_COLUMNS
    scn = load_scenario(SCEN / 'moving_weight.yaml')
    assert len(rows) == 2 + round(scn.duration / scn.dt)  # header, t = 0, one per step
    data = np.array(rows[1:], dtype=float)
    assert data[0, 0] == 0.0 and data[-1, 0] == pytest.approx(scn.duration)
    # weight 2 went out 150 steps and back 50: positions in m
    w2 = data[:, 11]
    assert w2.max() - w2[0] == pytest.approx(150 * 0.0003, abs=1e-9)
    assert w2[-1] - w2[0] == pytest.approx(100 * 0.0003, abs=1e-9)
    assert np.allclose(np.linalg.norm(data[:, 3:7], axis=1), 1.0, atol=1e-12)
    assert png.stat().st_size > 10_000


def test_schedule_reversal_is_refused_and_counted():
    scn = parse_scenario(
        {
            'duration': 0.05,
            'initial': {'weights': [0.13] * 4},
            'motors': {
                'schedule': [
                    {'t': 0.0, 'status': [1, 0, 0, 0]},
                    {'t': 0.02, 'status': [-1, 0, 0, 0]},
                ]
            },
        }
    )
    traj = run_scenario(scn)
    # t=0, 0.01: +1 twice; t=0.02 refused (reversal) -> hold; t=0.03, 0.04: -1 twice
    w1 = [r[10] for r in traj.rows]
    steps = np.round(np.diff(w1) / 0.0003).astype(int).tolist()
    assert steps == [1, 1, 0, -1, -1]
    assert traj.refused == 1


BAD = [
    ({}, 'missing required key "duration"'),
    ({'duration': -1}, 'duration: must be > 0'),
    ({'duration': 1, 'durration': 2}, 'unknown key'),
    ({'duration': 1, 'level': 'exact'}, 'level'),
    ({'duration': 1, 'initial': {'weights': [0.26, 0.31, 0.24, 0.18]}}, 'outside the travel'),
    ({'duration': 1, 'initial': {'orientation': 'upside'}}, 'unknown orientation preset'),
    ({'duration': 1, 'initial': {'orientation': [0, 0, 0, 0]}}, 'zero quaternion'),
    ({'duration': 1, 'motors': {'constant': [2, 0, 0, 0]}}, 'motor status must be'),
    (
        {
            'duration': 1,
            'motors': {'schedule': [{'t': 1, 'status': [0] * 4}, {'t': 0.5, 'status': [0] * 4}]},
        },
        'must increase',
    ),
    ({'duration': 1, 'robot': {'weight_mass': -1.125}}, "'weight_mass' = -1.125"),
    ({'duration': 1, 'robot': {'pitch': 0}}, "'pitch' = 0"),
    ({'duration': 1, 'disturbances': {'missed_step_prob': 2}}, 'missed_step_prob'),
    ({'duration': 1, 'seed': 'abc'}, 'seed'),
    ([1, 2, 3], 'expected a mapping'),
]


@pytest.mark.parametrize(('data', 'needle'), BAD)
def test_bad_scenarios_clear_error(data, needle):
    with pytest.raises(ScenarioError) as exc:
        parse_scenario(data, 'bad.yaml')
    assert needle in str(exc.value)
    assert str(exc.value).startswith('bad.yaml')


@pytest.mark.slow
def test_script_bad_files_exit_2_without_traceback(tmp_path, capsys):
    import yaml

    main = _simulate_main()
    out = str(tmp_path / 'o.csv')
    cases = {'notyaml.yaml': 'duration: [1,\n', 'missing.yaml': None}
    for data, _ in BAD[:6]:
        cases[f'b{len(cases)}.yaml'] = yaml.safe_dump(data)
    for name, text in cases.items():
        f = tmp_path / name
        if text is not None:
            f.write_text(text)
        assert main(['--scenario', str(f), '--out', out]) == 2, name
        err = capsys.readouterr().err
        assert 'error:' in err and 'Traceback' not in err and name in err
    assert not (tmp_path / 'o.csv').exists()
    # a real process: exit code 2, one clear line, no traceback
    r = subprocess.run(
        [sys.executable, str(SCRIPT), '--scenario', str(tmp_path / 'b2.yaml'), '--out', out],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2 and 'Traceback' not in r.stderr and 'duration' in r.stderr


def test_disturbed_scenario_is_seeded(tmp_path):
    base = {
        'duration': 3.0,
        'initial': {'weights': [0.13] * 4, 'orientation': [1, 0, 0, 0]},
        'disturbances': {
            'com_offset_std': 0.003,
            'floor_max_slope': 0.01,
            'missed_step_prob': 0.2,
        },
        'motors': {'constant': [0, 1, 0, 0]},
    }
    a = run_scenario(parse_scenario({**base, 'seed': 7}))
    b = run_scenario(parse_scenario({**base, 'seed': 7}))
    c = run_scenario(parse_scenario({**base, 'seed': 8}))
    assert a.rows == b.rows
    assert a.rows[-1] != c.rows[-1]
    off = a.model.disturbances.com_offset
    assert 0.0 < math.sqrt(sum(x * x for x in off)) < 0.02
    moved = round((a.rows[-1][11] - a.rows[0][11]) / 0.0003)
    assert 180 < moved < 300  # 300 commanded, ~20 % missed
    assert math.hypot(*a.model.position) > 0.01


@pytest.mark.slow
def test_help_works():
    r = subprocess.run(
        [sys.executable, str(SCRIPT), '--help'], capture_output=True, text=True, timeout=60
    )
    assert r.returncode == 0 and '--scenario' in r.stdout
