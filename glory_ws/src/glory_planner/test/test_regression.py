"""Behaviour pinned to the planner before its split into parts (issue 23, commit f7620e5).

The in-process missions are deterministic: these figures are the old code's, printed by it
to full precision. A refactor that changes the arithmetic (its order included: the closed
loop amplifies a rounding difference into another decision) fails here; a change of
behaviour that is meant must update them and say why.
"""

from dataclasses import replace

from glory_planner.mission import Mission, MissionSpec, StopRequest, run_mission
from glory_planner.outcomes import Phase
import numpy as np
import pytest


def test_sec_6_2_closed_loop_and_its_stop_sequence_are_the_old_code_s():
    m = Mission(MissionSpec(duration=8.0, stop_when_settled=0.0))
    r = m.run()
    assert len(r.t) == 800
    true_xy = [
        [0.011719047672716578, 0.01098559930399373],
        [0.29976511227858094, 0.4497295328413537],
        [0.770809008244001, 1.1571461460742913],
    ]
    est_xy = [
        [0.01278724270180662, 0.008743898373784434],
        [0.30024484101437754, 0.45169809010592393],
        [0.7700594199754389, 1.1558082212729852],
    ]
    assert np.allclose(r.true_xy[[99, 399, 799]], true_xy, rtol=0, atol=1e-9)
    assert np.allclose(r.est_xy[[99, 399, 799]], est_xy, rtol=0, atol=1e-9)
    assert r.friction_est == pytest.approx(0.7716546570392281, rel=1e-9)
    assert r.top_speed == pytest.approx(0.228511339126419, rel=1e-9)
    assert int(np.sum(r.phase.astype(int))) == 1235  # the phase at every step
    # the stop sequence: phase A's cheaper rollouts (STRIDE 25, 1 s settling, the ideal brake
    # deciding every 3 steps) and the renewal every 0.2 s (issue 24: stop_cruise_time 0.1 s,
    # so the loss is predicted 0.5 s after the snapshot for a 0.3 s delay instead of 0.55 s)
    # choose other runs than the old code's (cost 0.3876 m then)
    plan = m.planner.stop_sequence(0.3)
    assert [(list(s), c) for s, c in plan.runs] == [
        ([0, 0, 1, -1], 1),
        ([1, -1, 1, -1], 59),
        ([1, -1, 1, 0], 1),
        ([1, -1, 1, 1], 40),
        ([0, 0, 0, 0], 1),
        ([-1, 1, -1, 0], 92),
        ([-1, 0, -1, 0], 16),
        ([0, 0, -1, 0], 7),
    ]
    assert plan.outcome.cost == pytest.approx(0.3824305375643552, rel=1e-9)


def test_sec_6_2_paper_strategy_and_its_stop_are_the_old_code_s():
    spec = MissionSpec(duration=10.0, stop_when_settled=0.0, strategy='paper')
    r = run_mission(spec)
    xy = [[0.060626721194654835, 0.09033306741619768], [0.7156430978818141, 1.0752809710021338]]
    assert np.allclose(r.true_xy[[199, 999]], xy, rtol=0, atol=1e-9)
    assert [r.phase[199], r.phase[999]] == [Phase.CRUISING, Phase.CRUISING]
    r = run_mission(replace(spec, events=(StopRequest(6.0),)))
    xy = [[0.387280484395936, 0.5811783377917265], [0.3857828151934007, 0.5771904734554951]]
    assert np.allclose(r.true_xy[[599, 999]], xy, rtol=0, atol=1e-9)
    assert [r.phase[599], r.phase[999]] == [Phase.CRUISING, Phase.HOLDING]
