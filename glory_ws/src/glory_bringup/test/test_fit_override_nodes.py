"""A `mission.py fit --out` override reaches every node it names (issue 17).

The fit of a synthetic excitation bag (a hidden robot with a COM offset, a slope, a camera
latency) writes the override; each of its node blocks names only that node's parameters
(glory_sim: the simulator's table, glory_planner: the planner's), and the real nodes, given
the file as `robot_file` / `robot_params` (what `bringup.py --set robot_file=FILE` passes),
take them for the parameters left at their defaults.
"""

from __future__ import annotations

import math
from pathlib import Path
import subprocess
import sys

from glory_common.params import fill_defaults
from glory_planner.planner_node import PARAMS as PLANNER_PARAMS
from glory_sim.fit.excite import ExcitationConfig, excitation_commands
from glory_sim.fit.replay import FitParams
from glory_sim.fit.synth import OpenLoop, record_mission
from glory_sim.model import load_params, preset_quaternion, robot_file_block
from glory_sim.sim_node import PARAMS as SIM_PARAMS
from glory_testing import script_path
import pytest
import yaml

pytestmark = pytest.mark.slow

MISSION = Path(__file__).resolve().parents[1] / 'scripts' / 'mission.py'
SIM = script_path('glory_sim', 'sim_node.py')
PLANNER = script_path('glory_planner', 'planner_node.py')
# eight directions of 5 s, twice: the latency to ~2.3 ms, within the 2.5 ms that claim it
# (its 5 ms target at 2 sigma; eight once, 41 s: 3.2 ms, not claimed)
EIGHT = (0.0, 180.0, 90.0, 270.0, 45.0, 225.0, 135.0, 315.0)
SHORT = ExcitationConfig(directions_deg=EIGHT * 2, push_s=2.5, coast_s=2.5)
SHORT_S = 81.0
TRUTH = FitParams(
    com_offset=(0.0021, -0.0012, 0.0015),
    rolling_resistance=0.77 * 1.3,
    spin_damping=0.1,
    missed_step_prob=0.01,
    camera_latency=1.0 / 30.0,
    floor_slope=(math.tan(math.radians(0.3)), -math.tan(math.radians(0.2))),
)


@pytest.fixture(scope='module')
def override(tmp_path_factory) -> Path:
    robot = load_params()
    cmds, _ = excitation_commands(robot, SHORT, duration=SHORT_S)
    tmp = tmp_path_factory.mktemp('override')
    record_mission(
        tmp / 'bag',
        TRUTH.robot(robot),
        TRUTH,
        OpenLoop(cmds),
        SHORT_S,
        quat0=preset_quaternion('paper_6_1'),
        seed=3,
    )
    out = tmp / 'fitted.yaml'
    r = subprocess.run(
        [sys.executable, str(MISSION), 'fit', str(tmp / 'bag'), '--out', str(out)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    assert f'bringup.py sim --set robot_file={out}' in r.stdout
    return out


@pytest.mark.parametrize(
    ('table', 'block', 'expected'),
    [
        (
            SIM_PARAMS,
            'glory_sim',
            {'com_offset', 'floor_slope', 'camera_latency', 'missed_step_prob'},
        ),
        (
            PLANNER_PARAMS,
            'glory_planner',
            {
                'friction',
                'bias_prior_mean',
                'bias_prior',
                'friction_prior_rel',
                'floor_slope_prior',
            },
        ),
    ],
)
def test_each_block_names_that_nodes_parameters(override, table, block, expected):
    values = {p.name: p.default for p in table}
    data = robot_file_block(override, block)
    assert set(data) == expected
    assert set(fill_defaults(table, values, data, f'{override}: {block}')) == expected
    fitted = yaml.safe_load(override.read_text())
    assert fitted['fit']['identifiable']['camera_latency']
    if block == 'glory_sim':
        assert values['camera_latency'] == pytest.approx(TRUTH.camera_latency, abs=0.015)
        assert values['floor_slope'] == pytest.approx(TRUTH.floor_slope, abs=0.0017)
    else:
        assert values['bias_prior_mean'] == pytest.approx(TRUTH.com_offset, abs=5e-4)
        assert values['floor_slope_prior'] == pytest.approx(TRUTH.floor_slope, abs=0.0017)
        assert 0.05 <= values['friction_prior_rel'] < 0.5  # identified: tighter than unknown


def test_the_nodes_take_the_fitted_values_from_the_file(override, start_node):
    sim = start_node(SIM, params={'robot_file': str(override), 'camera_rate': 0.0})
    sim.wait_log('simulator ready', 60)
    planner = start_node(PLANNER, params={'robot_params': str(override)})
    planner.wait_log('from robot_params', 60)
    sim_line = next(ln for ln in sim.log().splitlines() if 'from robot_file' in ln)
    for name in ('com_offset', 'floor_slope', 'camera_latency', 'missed_step_prob'):
        assert f'{name} = ' in sim_line, sim_line
    plan_line = next(ln for ln in planner.log().splitlines() if 'from robot_params' in ln)
    for name in ('friction', 'bias_prior_mean', 'bias_prior', 'friction_prior_rel'):
        assert f'{name} = ' in plan_line, plan_line
    # a parameter given explicitly wins over the file (a second simulator: another name, one
    # name per domain)
    sim2 = start_node(
        SIM,
        params={'robot_file': str(override), 'camera_rate': 0.0, 'com_offset': [0.001, 0.0, 0.0]},
        ros_args=['-r', '__node:=glory_sim_explicit'],
        name='sim_explicit',
    )
    sim2.wait_log('simulator ready', 60)
    line = next(ln for ln in sim2.log().splitlines() if 'from robot_file' in ln)
    assert 'com_offset' not in line and 'floor_slope = ' in line
