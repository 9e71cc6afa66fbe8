"""The v2 receiver's settings (the emulator node's parameters; the C port takes them as
``grx2_init`` arguments): watchdog, step clock, stop sequence, counters, freshness, loss."""

from __future__ import annotations

from dataclasses import dataclass

from glory_common.params import setting, validate_fields

from glory_radio.protocol_v2 import MAX_BATCH


@dataclass(frozen=True)
class McuV2Options:
    """The v2 receiver's settings (also the emulator node's parameters)."""

    watchdog_timeout: float = setting(
        0.3,
        'hold (or run the stop sequence) after this long without a valid frame',
        unit='s',
        min=0.0,
        min_open=True,
        max=10.0,
    )
    step_rate: float = setting(
        100.0,
        'stepper step clock of the microcontroller: steps executed per second',
        unit='steps/s',
        min=1.0,
        max=1000.0,
    )
    stop_max_age: float = setting(
        1.0,
        'run the stop sequence only if received at most this long before the trigger',
        unit='s',
        min=0.0,
        min_open=True,
        max=10.0,
    )
    counter_reserve: int = setting(
        256,
        'counter ticks (10 ms) reserved per non-volatile counter write (EEPROM wear vs. the '
        'gap after a reboot)',
        unit='ticks',
        min=1,
        max=65536,
    )
    max_frame_age: float = setting(
        0.5,
        "refuse a frame whose time lags the robot's clock by more than this (delayed, "
        'recorded or replayed)',
        unit='s',
        min=0.02,
        max=10.0,
    )
    max_clock_lead: float = setting(
        10.0,
        "refuse a frame more than this ahead of the robot's clock; less: the clock follows it "
        '(a bridge restart, a base station clock step)',
        unit='s',
        min=0.0,
        max=3600.0,
    )
    clock_drift_ppm: int = setting(
        5,
        "the RTC's rated drift with margin: the clock moves back at most this fast",
        unit='ppm',
        min=0,
        max=1000,
    )
    max_clock_pullback: float = setting(
        2.0,
        'the clock moves back by at most this much in all since it last agreed with the base '
        'station (drift while the robot was off)',
        unit='s',
        min=0.0,
        max=600.0,
    )
    sync_timeout: float = setting(
        2.5,
        'no long frame for this long: unsynced (short frames ignored until the next long one)',
        unit='s',
        min=0.1,
        max=60.0,
    )
    max_loss: float = setting(
        0.25,
        'stop when more than this share of the frames sent is lost over loss_window '
        '(selective jamming)',
        min=0.0,
        max=1.0,
    )
    loss_window: float = setting(
        1.0,
        'the loss rate is judged over at least this long (between two long frames)',
        unit='s',
        min=0.1,
        max=60.0,
    )
    catchup: float = setting(
        0.25,
        'while as many steps wait as the last frame carried, the step clock runs this '
        'fraction faster (a backlog drains; 0: never)',
        min=0.0,
        max=0.5,
    )
    playout_depth: int = setting(
        20,
        'steps waiting for the step clock at most; more drops the oldest',
        unit='steps',
        min=MAX_BATCH,
        max=1000,
    )

    def __post_init__(self) -> None:
        validate_fields(self)

    @property
    def period_us(self) -> int:
        return round(1e6 / self.step_rate)

    @property
    def catchup_period_us(self) -> int:
        return self.period_us - round(self.period_us * self.catchup)

    def us(self, name: str) -> int:
        """The option ``name`` (seconds) in microseconds."""
        return round(getattr(self, name) * 1e6)
