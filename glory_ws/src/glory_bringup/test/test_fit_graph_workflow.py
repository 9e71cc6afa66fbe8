"""docs/fit.md's workflow through the real graph on one hidden robot (issue 27 section 3).

``bringup.py sim-free --set robot_file=HIDDEN`` (real-time simulator with the hidden robot,
rendered camera, tracker), ``mission.py record`` alongside, ``mission.py excite`` (60 s), then
``mission.py fit BAG --out FILE``, every process real, on the harness's own ROS domain
(glory_testing.fit_graph). Each parameter the fit claims must be within 3 of its stated
sigmas of the truth and within its target; each it does not claim, or a fit that withdrew
every claim, must say why. The 5 x 3 evaluation is bench/eval_fit_graph.py.
"""

from __future__ import annotations

from glory_testing.fit_graph import hidden_robots, judge, run_workflow
import pytest
import yaml


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_the_documented_fit_workflow_claims_only_what_holds(ros_env, tmp_path):
    robot = hidden_robots(2)[1]  # COM (-2.61, 1.95, -1.0) mm, a 0.13 deg slope
    run = run_workflow(robot, tmp_path / 'run', ros_env, duration=60.0)
    assert run.excite_rc == 0, run.excite_out[-2000:]
    assert run.fit_rc in (0, 1), run.fit_out[-3000:]
    assert run.fitted is not None, run.fit_out[-3000:]
    record = yaml.safe_load(run.fitted.read_text())
    fit = record['fit']
    # what the replay replayed: the executed moves (/glory/weights' cumulative step counts:
    # exact), and the simulator's drops (diagnostics). The commanded count is the bag's motor
    # commands, which a recorder on a loaded machine can miss (CI saw 5185 recorded for 5776
    # executed), so only the executed share is bounded here.
    assert fit['moves_executed'] >= 0.95 * fit['moves_commanded'], fit
    assert set(fit['commands_not_executed']) == {'stale', 'overflowed', 'refused'}, fit
    if run.fit_rc == 1:  # nothing claimed: the reason is said and the file holds nominal values
        assert fit['claims_withdrawn'] and 'nothing claimed' in fit['claims_withdrawn']
        assert not any(fit['identifiable'].values())
        assert record['glory_sim']['com_offset'] == [0.0, 0.0, 0.0]
        return
    verdicts = judge(robot, record)
    claimed = [v for v in verdicts if v.claimed]
    assert {'com_x', 'com_y', 'rolling_resistance'} <= {v.name for v in claimed}, fit
    for v in claimed:
        assert v.within_3_sigma and v.within_target, (v, run.fit_out[-3000:])
    for v in verdicts:
        assert v.claimed or v.reason, v
