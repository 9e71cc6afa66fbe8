"""The planner node's /diagnostics content (no ROS): level, message and key values."""

from __future__ import annotations

from typing import Any

from glory_common.node import DiagLevel
import numpy as np

from .outcomes import Phase
from .planner import Planner


def planner_diagnostics(
    pl: Planner, commands_sent: int, goals_accepted: int, stop_stats: dict[str, Any]
) -> tuple[DiagLevel, str, dict[str, Any]]:
    """(level, message, values) of the planner's status: WARN while HOLDING or REJECTED,
    ERROR while the commands go nowhere or two trackers publish; the counters of the inputs,
    the goals and the stop sequences, the weights and the estimate."""
    level = DiagLevel.WARN if pl.phase in (Phase.HOLDING, Phase.REJECTED) else DiagLevel.OK
    if pl.output_lost or pl.inputs.sources_refused:
        level = DiagLevel.ERROR
    est = pl.est
    values = {
        'strategy': pl.strategy.name,
        'commands_sent': commands_sent,
        'goals_accepted': goals_accepted,
        'goals_rejected': pl.goals.n_rejected,
        'poses_used': est.accepted,
        'poses_rejected': est.rejected,
        'poses_low_confidence': pl.inputs.poses_low_confidence,
        'poses_unpaired': pl.inputs.pairing.unpaired_poses,
        'orientation_fixes_used': est.orientation_used,
        'orientation_fixes_gated': est.orientation_rejected,
        'weights_steps': pl.steps.tolist(),
        'weights_messages_used': pl.weights.used,
        'weights_messages_ignored': pl.weights.ignored,
        'com_bias_estimate_m': np.round(est.bias, 5).tolist(),
        'friction_estimate': f'{est.friction:.3f}',
        'floor_disturbance_estimate': np.round(est.disturbance, 4).tolist(),
        'cruise_speed': f'{pl.strategy.cruise_speed_cap():.3f}',
        **{f'stop_sequence_{k}': v for k, v in stop_stats.items()},
    }
    return level, f'{pl.phase.name}: {pl.text}', values
