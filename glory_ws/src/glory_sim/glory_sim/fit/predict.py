"""Open-loop prediction: the recorded commands through the model alone, drift against the track.

As the paper compares its model with the experiment (Sec. 6, Figs. 6-7): one rollout from the
first tracked state (the position and velocity that make the model follow the track's first
second, `replay.initial_state`; the initial orientation and weights of the plan), no
correction afterwards.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from glory_sim.model import RobotParams

from .replay import FitParams, ReplayPlan, Rollout, initial_state, rollout, sample

DRIFT_TIMES_S = (1.0, 2.0, 5.0, 10.0, 20.0, 30.0, 60.0)


@dataclass
class Prediction:
    """Open-loop prediction at the pose stamps: t (s from the start), model xy (m), drift (m)."""

    t: np.ndarray
    xy: np.ndarray
    drift: np.ndarray
    rollout: Rollout
    from_commands: bool

    def drift_at(self, seconds: float) -> float:
        """Drift (m) at `seconds` after the start (nan beyond the track)."""
        if not len(self.t) or seconds > self.t[-1] + 1e-9:
            return float('nan')
        return float(np.interp(seconds, self.t, self.drift))


def predict(
    plan: ReplayPlan,
    robot: RobotParams,
    fp: FitParams,
    *,
    level: str = 'static',
    from_commands: bool = False,
    seed: int = 0,
) -> Prediction:
    """Open-loop rollout of the whole plan with `fp`. from_commands: replay the commands as
    sent, with missed steps drawn at fp.missed_step_prob (seeded), instead of the moves the
    weights recorded."""
    p0, v0 = initial_state(plan, robot, fp, level=level)
    ro = rollout(
        plan,
        robot,
        fp,
        0,
        plan.n_steps,
        p0,
        v0,
        plan.quat0,
        0.0,
        level,
        missed_seed=seed if (from_commands or not plan.exact_moves) else None,
    )
    xy, _ = sample(ro, plan.pose_t, fp.camera_latency)
    drift = np.hypot(*(plan.pose_xy - xy).T)
    used_commands = from_commands or not plan.exact_moves
    return Prediction(plan.pose_t - plan.t0, xy, drift, ro, used_commands)
