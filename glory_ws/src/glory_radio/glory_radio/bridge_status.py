"""The radio bridge's /diagnostics judgement, pure: level, message and values from the
scheduler's state, the writer's port state and the counter's clock (no rclpy)."""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any

from glory_common.node import DiagLevel

from glory_radio.link import TxScheduler


@dataclass(frozen=True)
class BridgeSnapshot:
    """What the bridge reports, taken under the scheduler's lock."""

    stats: dict[str, int]
    queued: int
    silent: bool
    silent_for: float  # s since the last command (inf: none yet)
    counter_error: str
    port_state: str
    port_error: str
    bytes_per_s: float  # measured over the last period
    clock_steps_back: int = 0
    clock_offset_s: float = 0.0


def snapshot(sched: TxScheduler, now: float, **rest: Any) -> BridgeSnapshot:
    return BridgeSnapshot(
        sched.stats.as_dict(),
        sched.queued,
        sched.planner_silent(now),
        sched.silent_for(now),
        sched.counter_error,
        **rest,
    )


#: What every status of a v1 link says (:func:`judge`).
V1_LINK = 'UNAUTHENTICATED link (protocol v1)'


def judge(s: BridgeSnapshot, v1: bool, bad_before: int) -> tuple[DiagLevel, str]:
    """The level and message for one diagnostics period (``bad_before``: drops and refusals
    counted at the previous report). On a v1 link every message says it is UNAUTHENTICATED
    (at least WARN): another condition (a silent planner, a drop) never hides the downgrade."""
    level, message = _judge(s, v1, bad_before)
    if v1 and V1_LINK not in message:
        message = f'{message}; {V1_LINK}'
    return level, message


def _judge(s: BridgeSnapshot, v1: bool, bad_before: int) -> tuple[DiagLevel, str]:
    if s.port_state != 'open':
        return DiagLevel.ERROR, f'port {s.port_state}: {s.port_error}'
    if s.counter_error:
        return DiagLevel.ERROR, f'{s.counter_error}; nothing is sent'
    if s.silent and s.silent_for < math.inf:
        return DiagLevel.WARN, (
            f'planner silent: no command for {s.silent_for:.1f} s; nothing sent, the robot '
            'stops on its watchdog'
        )
    msg = '; no command yet (nothing sent)' if s.silent else ''
    if s.stats['dropped'] + s.stats['refused_malformed'] > bad_before:
        return DiagLevel.WARN, 'connected; steps dropped or refused since the last report' + msg
    if s.clock_steps_back:
        return DiagLevel.WARN, (
            f'connected; the system clock stepped back: frame times run {s.clock_offset_s:.2f} '
            's ahead of it (until the bridge restarts)' + msg
        )
    if v1:
        return DiagLevel.WARN, f'connected; {V1_LINK}' + msg
    return DiagLevel.OK, 'connected (authenticated, protocol v2)' + msg


def values(s: BridgeSnapshot, budget_bytes_per_s: float) -> dict[str, Any]:
    """The key/values of the report (the scheduler's counters included)."""
    return {
        'port_state': s.port_state,
        'bytes_per_s': f'{s.bytes_per_s:.1f}',
        'link_load': f'{s.bytes_per_s / budget_bytes_per_s:.3f}',
        **s.stats,
        'queued': s.queued,
        'planner_silent': s.silent,
        'command_age_s': f'{s.silent_for:.2f}' if s.silent_for < math.inf else 'none',
        'counter_error': s.counter_error,
        'clock_steps_back': s.clock_steps_back,
        'clock_offset_s': f'{s.clock_offset_s:.3f}',
    }
