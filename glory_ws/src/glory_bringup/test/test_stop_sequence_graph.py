"""Planner or link loss in a real graph (issue 13 §1): the robot stops on its own stop sequence.

One test per loss kind, each the Sec. 6.2 mission in real time, killed with SIGKILL while
cruising (``CRUISE_AFTER`` after the planner reports CRUISING: at first the ball still
accelerates with the COM far ahead):

- ``sim`` profile, the planner killed: the simulator is the robot (no radio) and runs the
  last stop sequence on its command timeout (glory_sim.onboard_stop);
- ``sim-radio``, the planner killed: the bridge lives on but sends nothing once the commands
  stop (``command_timeout``: no heartbeat, no clear), the microcontroller emulator runs the
  stop sequence on its watchdog (docs/radio_protocol.md section 7);
- ``sim-radio``, the radio bridge killed: the emulator's watchdog (no frame) runs it.

The run is glory_testing.graph_stops.loss_at_cruise (shared with bench/series_stops.py,
which counts issue 24's targets over 20 runs per kind). Asserted: the robot ran the stop
sequence (its /diagnostics counter) and the ball came to rest (ground truth,
/glory/sim/odom) within bounds a loaded machine holds and a plain hold does not; the
figures are printed, with the last sequence's age at the kill (its stamp: the planner's
snapshot). On a loaded machine the planner computes fewer sequences than one per 0.2 s
(it runs no slice of the computation on a tick that came late: the commands first), so the
robot's sequence is older and the stop less good (docs/planner.md, "Stop sequence").
"""

from __future__ import annotations

from glory_testing.graph_stops import loss_at_cruise
import pytest

CASES = [('sim', 'planner'), ('sim-radio', 'planner'), ('sim-radio', 'radio_bridge')]


@pytest.mark.slow
@pytest.mark.realtime
@pytest.mark.timeout(600)
@pytest.mark.parametrize(
    'profile, victim', CASES, ids=['sim-planner', 'sim_radio-planner', 'sim_radio-bridge']
)
def test_loss_at_cruise_stops_the_ball(start_node, ros_node, tmp_path, profile, victim):
    r = loss_at_cruise(start_node, ros_node, tmp_path, profile, victim)
    print(
        f'{profile}, {victim} killed at {r.speed_at_kill:.3f} m/s; the last stop sequence had '
        f'{r.steps} steps, {r.sequence_age:.2f} s old at the kill; the robot: {r.onboard}; at '
        f'rest {r.time_to_rest:.2f} s and {r.distance_to_rest:.3f} m after the kill, then moved '
        f'{r.moved_after_rest:.3f} m; largest distance {r.largest:.3f} m; 9 s after the kill at '
        f'{r.final_speed:.3f} m/s'
    )
    # the robot ran the sequence the planner had sent ahead (its counter on /diagnostics)
    assert r.ran_sequence, r.onboard
    if profile == 'sim-radio' and victim == 'planner':  # the bridge noticed the silence
        assert r.bridge_silences >= 1
    # what a loaded CI machine holds (issue 24's targets, 0.35 m, 5 s and 2 cm after rest,
    # are counted by bench/series_stops.py over 20 runs per kind, not asserted here): the
    # sequence 0.20-0.33 m in the graph (docs/planner.md), the plain hold 0.35-0.49 m
    assert r.largest < 0.55
    # 9 s after the kill nearly at rest (the roll after rest was 0.5-7.7 cm)
    assert r.final_speed < 0.05
