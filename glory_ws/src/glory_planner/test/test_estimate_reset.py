"""Issue 24 Sec. 4: an estimate that turns non-finite is dropped at once (the planner holds)
and reset from the next good fixes within 1 s; the mission still ends at its goal. Also the
intake's refusals: fixes from refused sources and implausible fixes are never used."""

import math

from glory_planner.inputs import MAX_FIX_M
from glory_planner.mission import Mission, MissionSpec
from glory_planner.outcomes import Phase
import numpy as np
import pytest


def _run(mission: Mission, t_from: float, t_to: float, each=None) -> float:
    """Tick the in-process closed loop (Mission.run's loop) from ``t_from`` to ``t_to``."""
    dt = 1.0 / mission.spec.step_rate
    t = t_from
    for k in range(int(round(t_from / dt)), int(round(t_to / dt))):
        t = k * dt
        mission.play(t)
        mission.camera.tick(t, mission.model, mission.planner)
        mission.sender.tick(t, dt, mission.planner)
        mission.robot.tick(t, mission.planner)
        mission.model.step()
        mission.track.tick(k, t, dt, mission.model, mission.planner)
        if each is not None:
            each(t)
    return t


@pytest.mark.slow
def test_a_non_finite_fix_injected_into_the_estimator_is_recovered_from():
    m = Mission(MissionSpec(goal=(1.6, 2.4), duration=40.0, stop_when_settled=0.0))
    pl = m.planner
    _run(m, 0.0, 6.0)  # rolling
    assert pl.phase in (Phase.ACCELERATING, Phase.CRUISING), pl.text
    assert pl.status(6.0).speed > 0.1
    t_inject = 6.0
    # a NaN fix straight into the filter (the intake itself refuses non-finite fixes)
    pl.est.update_position(pl.est.t, np.array([math.nan, math.nan]))
    assert not np.isfinite(pl.est.x).all()
    seen = {'holding': None, 'back': None}

    def watch(t: float) -> None:
        if seen['holding'] is None and pl.phase == Phase.HOLDING:
            seen['holding'] = (t, pl.text)
        ok = pl.est.initialised and np.isfinite(pl.est.x).all() and np.isfinite(pl.est.P).all()
        if seen['back'] is None and t > t_inject and ok:
            seen['back'] = t

    _run(m, t_inject, 40.0, watch)
    assert pl.inputs.estimate_resets == 1
    t_hold, text = seen['holding']
    assert t_hold - t_inject <= 0.02 and 'non-finite' in text, text  # at the next step
    assert seen['back'] is not None and seen['back'] - t_inject <= 1.0, seen
    res = m.result()
    assert res.final_error <= 0.02, (res.final_error, res.final_text)
    assert np.isfinite(res.est_xy[-1]).all()
    # the estimate after the reset tracks the ball (not the configured start)
    assert np.hypot(*(res.est_xy[-1] - res.true_xy[-1])) < 0.02


def test_fixes_from_refused_sources_or_implausible_are_not_used():
    m = Mission(MissionSpec(goal=(0.6, -0.4)))
    pl = m.planner
    assert pl.on_pose(0.0, 0.0, 0.0, None, 0.0, 0.0)
    pl.inputs.sources_refused = 'two trackers publish glory/pose'
    assert not pl.on_pose(0.1, 0.0, 0.0, None, 0.0, 0.1)
    assert pl.inputs.silent(0.1) and 'two trackers' in pl.inputs.loss_reason()
    pl.inputs.sources_refused = ''
    assert not pl.on_pose(0.2, MAX_FIX_M * 2, 0.0, None, 0.0, 0.2)
    assert not pl.on_pose(0.2, 0.0, -1e300, None, 0.0, 0.2)
    assert pl.on_pose(0.2, 0.001, 0.0, None, 0.0, 0.2)
    assert not pl.inputs.silent(0.2)
