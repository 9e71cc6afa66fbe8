"""The numbers the no-contact proof rests on, and the stop capsule (pure; docs/planner.md,
"Several robots").

Two balls of shell radius R touch when their centres are 2R apart; the scheme keeps them
``2R + contact_gap`` apart (the issue's 2R + 2 cm) whatever happens. A robot's reservation
says where its centre should be at every time; around that reserved point the scheme
allows, per robot:

- ``tracking_margin`` e: how far the true centre may be from the reserved one while the robot
  follows its reservation (estimate error + the follower's error; the robot brakes and
  re-plans itself beyond ``self_deviation`` < e, the others treat it as failed beyond e);
- the **stop capsule**: a robot that stops (its planner or link lost, the camera lost, or a
  brake of its own) from the reserved speed v ends at rest on the segment from its position
  along its direction of motion of length L(v) = w tau + w^2 / (2 a), w = v + catch_up_speed
  (``stop_reaction`` tau: detection + the watchdog; ``stop_decel`` a: the weakest of the
  robot's brakes), widened by ``stop_margin`` m (the brake's lateral spread and the drift
  after rest).

Invariant (I) of the reservations: at every time, the stop capsules of any two robots are at
least ``separation`` = 2R + contact_gap + 2 (e + m) apart (segment to segment).
"""

from __future__ import annotations

from dataclasses import dataclass

from glory_common.params import ParamError, setting, validate_fields
import numpy as np


@dataclass(frozen=True)
class ArenaPlanConfig:
    """Several robots in one arena: the proof's margins and the protocol's times (SI)."""

    contact_gap: float = setting(
        0.02, 'gap kept between two shells (centres at least 2R + this apart)', unit='m', min=0.0
    )
    tracking_margin: float = setting(
        0.07,
        'bound of |true - reserved| centre while a robot follows its reservation',
        unit='m',
        min=0.0,
        max=0.5,
    )
    self_deviation: float = setting(
        0.055,
        'a robot farther than this from its own reservation (by its estimate) brakes and '
        're-plans (below tracking_margin: the estimate error is the rest)',
        unit='m',
        min=0.0,
        min_open=True,
        max=0.5,
    )
    stop_margin: float = setting(
        0.03, 'lateral spread of a stop and drift after rest', unit='m', min=0.0, max=0.5
    )
    stop_reaction: float = setting(
        0.5,
        'rolled at the reserved speed before any stop brakes (detection, watchdog)',
        unit='s',
        min=0.0,
        max=5.0,
    )
    stop_decel: float = setting(
        0.07,
        'deceleration every stop of the robot reaches at least',
        unit='m/s^2',
        min=0.0,
        min_open=True,
    )
    catch_up_speed: float = setting(
        0.03,
        'a follower may roll this much faster than its reservation to catch up',
        unit='m/s',
        min=0.0,
        max=0.1,
    )
    follow_gain: float = setting(
        1.5, 'speed per metre behind the reservation', unit='1/s', min=0.0, min_open=True
    )
    follow_lead: float = setting(
        0.3,
        'the reserved speed is asked this early (the loop answers that late)',
        unit='s',
        min=0.0,
        max=2.0,
    )
    schedule_speed_max: float = setting(
        0.16, 'the fastest a reservation rolls', unit='m/s', min=0.01, max=0.3
    )
    schedule_fraction: float = setting(
        0.85,
        'a reservation rolls at most this share of the cruise and of the curve limits',
        min=0.1,
        max=1.0,
    )
    schedule_accel: float = setting(
        0.05,
        'acceleration and deceleration of a reservation',
        unit='m/s^2',
        min=0.005,
        max=0.2,
    )
    plan_period: float = setting(
        0.2, 'time grid of the planning check', unit='s', min=0.02, max=1.0
    )
    verify_period: float = setting(
        0.05, 'time grid of the check of a finished plan', unit='s', min=0.01, max=0.5
    )
    start_delay_step: float = setting(
        0.4,
        'start delays tried in steps of (rounded to a whole number of plan_period)',
        unit='s',
        min=0.02,
        max=5.0,
    )
    max_start_delay: float = setting(
        40.0, 'longest start delay tried', unit='s', min=0.0, max=600.0
    )
    detour_offsets: tuple[float, ...] = setting(
        (0.5, 0.9, 1.3),
        'lateral offsets of the detours tried, each side of the line: through one point '
        'half way, and along a lane from a quarter to three quarters of the way',
        unit='m',
        item='float',
        min=0.05,
    )
    speed_scales: tuple[float, ...] = setting(
        (1.0, 0.6),
        'reservation speeds tried, as shares of the fastest',
        item='float',
        min=0.1,
        max=1.0,
    )
    commit_delay: float = setting(
        0.6,
        'a new reservation moves this long after it is published (every peer sees it first)',
        unit='s',
        min=0.0,
        max=10.0,
    )
    batch_window: float = setting(
        0.3,
        'goals announced this close in time are planned together',
        unit='s',
        min=0.0,
        max=5.0,
    )
    publish_period: float = setting(
        0.1, 'period of the reservation messages', unit='s', min=0.01, max=1.0
    )
    peer_timeout: float = setting(
        0.4,
        'a peer silent this long is failed: an obstacle braking, then at rest',
        unit='s',
        min=0.05,
        max=10.0,
    )
    pending_timeout: float = setting(
        3.0,
        'a peer waiting for its plan (PENDING: at rest) may be silent this long before it is '
        'failed: it is planning (a batch of three takes a second of CPU on a loaded machine); '
        'a plan is checked against its rest before the start',
        unit='s',
        min=0.05,
        max=60.0,
    )
    rest_speed: float = setting(
        0.01, 'a ball slower than this for rest_time is at rest', unit='m/s', min=0.0
    )
    rest_time: float = setting(1.0, 'see rest_speed', unit='s', min=0.0, max=30.0)
    retry_period: float = setting(
        1.0, 'a delayed goal is planned again this often', unit='s', min=0.05, max=60.0
    )
    delay_timeout: float = setting(
        30.0,
        'a goal still without a contact-free route after this long is rejected',
        unit='s',
        min=0.0,
        max=3600.0,
    )

    def __post_init__(self) -> None:
        validate_fields(self)
        if self.pending_timeout < self.peer_timeout:
            raise ParamError(
                f'parameter pending_timeout: {self.pending_timeout!r} must be at least '
                f'peer_timeout {self.peer_timeout!r} (a waiting peer is allowed more silence)'
            )
        if self.self_deviation >= self.tracking_margin:
            raise ParamError(
                f'parameter self_deviation: {self.self_deviation!r} must be below '
                f'tracking_margin {self.tracking_margin!r} (the estimate error is the rest)'
            )


@dataclass(frozen=True)
class SeparationBounds:
    """The proof's bounds for balls of shell radius ``radius`` (m) under ``config``."""

    radius: float
    config: ArenaPlanConfig

    @property
    def contact(self) -> float:
        """Centre distance at which two shells touch, 2R (m)."""
        return 2.0 * self.radius

    @property
    def keep(self) -> float:
        """Centre distance the scheme guarantees, 2R + contact_gap (m)."""
        return 2.0 * self.radius + self.config.contact_gap

    @property
    def separation(self) -> float:
        """Required distance between two reserved stop capsules (m): keep + 2 (e + m)."""
        c = self.config
        return self.keep + 2.0 * (c.tracking_margin + c.stop_margin)

    @property
    def resting_separation(self) -> float:
        """Required distance between a reserved capsule and a failed ball at rest known by
        its tracked centre (m): keep + e + 2 m (the capsule's margins, and the drift of the
        ball at rest, measured otherwise)."""
        c = self.config
        return self.keep + c.tracking_margin + 2.0 * c.stop_margin

    def stop_length(self, speed: np.ndarray | float) -> np.ndarray:
        """L(v), m: how far a robot reserved at ``speed`` (m/s) may roll before rest
        (module docstring); 0 at rest only when catch_up_speed is 0."""
        c = self.config
        w = np.asarray(speed, dtype=float) + c.catch_up_speed
        return w * c.stop_reaction + w * w / (2.0 * c.stop_decel)
