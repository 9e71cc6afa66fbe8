"""The fit on a real recorded bag: simulator (rendered camera) -> tracker, driven by
``mission.py excite``, recorded by ``mission.py record``, fitted by glory_sim.fit.

Real processes and DDS, lockstep on simulated time: the simulator runs a robot with a COM
offset and missed steps; the excitation (shortened to 20 s) is the only command publisher;
the track is the real tracker's on the rendered 800x600 frames. The fit must find the COM
offset the simulator was given.
"""

from __future__ import annotations

from pathlib import Path
import signal

from glory_sim.fit.api import load_plan
from glory_sim.fit.solver import fit_plan
from glory_sim.model import load_params
from glory_testing import script_path, wait_for
import numpy as np
import pytest

SIM = script_path('glory_sim', 'sim_node.py')
TRACKER = script_path('glory_vision', 'tracker_node.py')
MISSION = Path(__file__).parents[1] / 'scripts' / 'mission.py'
COM = (0.002, -0.0015, 0.001)


@pytest.mark.slow
@pytest.mark.timeout(1500)
def test_fit_finds_the_simulated_com_offset_from_a_recorded_bag(start_node, tmp_path):
    bag = tmp_path / 'excite_bag'
    topics = ['/glory/pose', '/glory/motor_cmd', '/glory/weights', '/glory/sim/odom']
    rec = start_node(MISSION, 'record', str(bag), '--images', 'skip', '--topics', *topics)
    rec.wait_log('mission record: ready', 60)
    sim = start_node(
        SIM,
        params={
            'lockstep': True,
            'expect_tracker': True,
            'expect_planner': True,
            'image_reliability': 'reliable',
            'consumer_timeout': 10.0,
            'com_offset': list(COM),
            'missed_step_prob': 0.01,
            'seed': 4,
        },
    )
    tracker = start_node(TRACKER, params={'use_sim_time': True, 'image_reliability': 'reliable'})
    excite = start_node(
        MISSION, 'excite', '--duration', '20', '--timeout', '120', params={'use_sim_time': True}
    )
    wait_for(lambda: not excite.alive(), 1200, 0.5)
    assert excite.popen.returncode == 0, excite.log()[-3000:]
    for n in (sim, tracker):
        assert n.alive(), n.log()[-3000:]
    rec.signal(signal.SIGINT)
    wait_for(lambda: not rec.alive(), 60, 0.2)
    assert 'closed' in rec.log(), rec.log()[-2000:]
    robot = load_params()
    plan, _, record = load_plan(str(bag), robot)
    assert record.has_weights and len(plan.pose_t) > 400
    res = fit_plan(plan, robot)
    print(
        f'fit of a recorded bag: COM {np.round(np.array(res.params.com_offset) * 1e3, 3)} mm '
        f'(sim {np.array(COM) * 1e3} mm), rr {res.params.rolling_resistance:.3f} (sim '
        f'{robot.rolling_resistance}), missed {res.params.missed_step_prob:.4f} (sim 0.01), '
        f'rms {res.rms_mm:.2f} mm (nominal {res.rms_nominal_mm:.2f} mm), '
        f'{res.seconds:.1f} s'
    )
    err = np.abs(np.subtract(res.params.com_offset, COM))
    assert err.max() < 0.5e-3, (res.params.com_offset, COM)
    assert abs(res.params.rolling_resistance / robot.rolling_resistance - 1) < 0.05
    assert res.missed.observable and abs(res.params.missed_step_prob - 0.01) < 0.01
    assert res.rms_mm < 0.5 * res.rms_nominal_mm
