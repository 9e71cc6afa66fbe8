"""``mission.py excite`` says what the robot executed, and when the run is not usable (issue 27).

The report's rules without ROS; then the verb against a real simulator process (real time,
camera off, on this loaded machine): the executed steps it reports are the ones a subscriber
of this test counts on ``/glory/weights`` itself, its exit code follows the executed share,
and a robot that misses half its steps (``missed_step_prob`` 0.5) is reported NOT USABLE.
"""

from __future__ import annotations

import argparse
from pathlib import Path
import re

from glory_bringup.mission_cli.excite import ExecutionReport, plan_commands
from glory_msgs.msg import WeightState
from glory_testing import script_path, wait_for
import numpy as np
import pytest

MISSION = Path(__file__).parents[1] / 'scripts' / 'mission.py'
SIM = script_path('glory_sim', 'sim_node.py')
DURATION = 6.0
REPORTED = re.compile(r'the robot executed (\d+) of the (\d+) steps \(([0-9.]+) %')


def test_the_report_says_what_ran_and_when_it_is_not_usable():
    ok = ExecutionReport(6000, 5640, 5600, {'commands_stale': 3}, 0.95)
    assert ok.usable and ok.share == pytest.approx(5600 / 5640)
    assert ok.lines() == [
        'sent 6000 commands (5640 motor steps)',
        'the simulator dropped 3 of them (3 stale)',
        'the robot executed 5600 of the 5640 steps (99.3 %, /glory/weights)',
    ]
    bad = ExecutionReport(6000, 5640, 5200, {'commands_stale': 466, 'commands_refused': 0}, 0.95)
    assert not bad.usable
    assert 'the simulator dropped 466 of them (466 stale, 0 refused)' in bad.lines()
    assert bad.lines()[-1].startswith('NOT USABLE: below 95 % of the designed excitation ran')
    blind = ExecutionReport(6000, 5640, None, None, 0.95)
    assert blind.usable and blind.share is None
    assert 'not known (no /glory/weights)' in blind.lines()[-1]


def _executed(msgs: list) -> int:
    steps = np.array([list(m.steps) for m in msgs], dtype=np.int64)
    return int(np.abs(np.diff(steps, axis=0)).sum()) if len(steps) > 1 else 0


def _designed() -> int:
    args = argparse.Namespace(
        duration=DURATION, rate=100.0, robot=None, initial_orientation='paper_6_1'
    )
    cmds, _ = plan_commands(args)
    return int(np.abs(cmds).sum())


@pytest.mark.slow
@pytest.mark.timeout(600)
@pytest.mark.parametrize('missed', [0.0, 0.5])
def test_excite_reports_the_executed_share(start_node, ros_node, missed):
    weights = ros_node.collect(WeightState, '/glory/weights', 200)
    sim = start_node(SIM, params={'camera_rate': 0.0, 'missed_step_prob': missed, 'seed': 3})
    sim.wait_log('simulator ready', 120)
    wait_for(lambda: len(weights) > 10, 60)
    excite = start_node(MISSION, 'excite', '--duration', str(DURATION), '--timeout', '60')
    wait_for(lambda: not excite.alive(), 300, 0.2)
    log = excite.log()
    assert 'paced on the simulator' in log, log
    m = REPORTED.search(log)
    assert m, log
    executed, designed, share = int(m.group(1)), int(m.group(2)), float(m.group(3))
    assert designed == _designed(), log
    counted = _executed(weights.messages)  # this test's own count, since before the start
    dropped = re.findall(r'dropped .*', log)
    print(
        f'excite (missed_step_prob {missed}): reported {executed} of {designed} steps '
        f'({share} %), counted {counted}; {dropped}'
    )
    assert abs(executed - counted) <= 4, (executed, counted, log)
    usable = executed / designed >= 0.95
    assert excite.popen.returncode == (0 if usable else 1), log
    assert ('NOT USABLE' in log) == (not usable), log
    if missed:
        assert not usable and 40.0 < share < 60.0, log
    assert sim.alive(), sim.log()[-2000:]
