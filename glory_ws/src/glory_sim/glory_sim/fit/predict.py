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


#: the fitted model predicts worse than the nominal one when its rms drift exceeds the
#: nominal's by this share and by WORSE_MARGIN_M (below: the same prediction, within noise)
WORSE_SHARE = 0.1
WORSE_MARGIN_M = 0.0005


@dataclass(frozen=True)
class DriftComparison:
    """Two open-loop predictions of one mission (m): rms and final drift of the model given
    (`mine`) and of the nominal one; `worse` when the given one predicts worse."""

    mine_rms: float
    nominal_rms: float
    mine_final: float
    nominal_final: float

    @property
    def worse(self) -> bool:
        excess = self.mine_rms - self.nominal_rms
        return excess > WORSE_MARGIN_M and excess > WORSE_SHARE * self.nominal_rms

    @property
    def better(self) -> bool:
        excess = self.nominal_rms - self.mine_rms
        return excess > WORSE_MARGIN_M and excess > WORSE_SHARE * self.mine_rms

    def text(self) -> str:
        """One sentence: both drifts and the comparison."""
        verdict = (
            'WORSE than the nominal model'
            if self.worse
            else 'better than the nominal model'
            if self.better
            else 'as well as the nominal model (within 10 % or 0.05 cm)'
        )
        return (
            f'this model predicts the mission {verdict}: rms drift {self.mine_rms * 100:.2f} cm '
            f'vs {self.nominal_rms * 100:.2f} cm, at the end {self.mine_final * 100:.2f} cm vs '
            f'{self.nominal_final * 100:.2f} cm'
        )


def compare(mine: Prediction, nominal: Prediction) -> DriftComparison:
    """Compare two predictions of the same plan (see DriftComparison)."""

    def rms(p: Prediction) -> float:
        return float(np.sqrt(np.mean(p.drift**2))) if len(p.drift) else float('nan')

    def final(p: Prediction) -> float:
        return float(p.drift[-1]) if len(p.drift) else float('nan')

    return DriftComparison(rms(mine), rms(nominal), final(mine), final(nominal))
