"""The on-board microcontroller's rules, as a pure class with injected time (no rclpy).

What the robot executes for each valid frame of the radio protocol (``glory_radio.protocol``):

- Sequence numbers (mod 256): a frame with the last accepted ``seq`` is a duplicate and is
  dropped; a jump of ``d`` > 1 is a gap of ``d - 1`` lost frames (counted; with
  ``history = 1`` the previous frame's status carried in this frame recovers one lost step);
  a jump beyond ``max_gap + 1`` (or backwards) is out of window and dropped.
- Reversal rule (paper Sec. 5.4): a motor may not go from 1 to -1 (or back) in one step;
  such a status is refused and the step becomes a hold of all four motors, as the paper
  does by "changing all four of one possible decision to zero". It is judged against the
  last EXECUTED step, also across lost frames (conservative); only a heartbeat or a
  watchdog hold, which mean the motors stood still, reset it.
- Watchdog: when no valid frame came for ``watchdog_timeout`` seconds, all motors hold
  (one hold step is emitted) and the sequence window is reopened, so the next valid frame
  is accepted whatever its number (a restarted transmitter resumes after one timeout),
  except a repeat of the last accepted frame, which stays a duplicate.
- A heartbeat is a valid frame without a step: it feeds the watchdog and leaves the
  motors at rest (so the next step may go either way).

Frames that fail CRC or are malformed never reach this class: ``StreamDecoder`` drops them.
"""

from __future__ import annotations

from dataclasses import dataclass

from glory_radio.protocol import HEARTBEAT_CODE, SEQ_MODULO, Frame, unpack_status

HOLD = (0, 0, 0, 0)


@dataclass(frozen=True)
class McuOptions:
    """watchdog_timeout [s]: hold all motors after this long without a valid frame.
    max_gap [frames]: largest accepted gap in sequence numbers (must be < 127).
    """

    watchdog_timeout: float = 0.3
    max_gap: int = 32

    def __post_init__(self) -> None:
        if not self.watchdog_timeout > 0.0:
            raise ValueError(f'watchdog_timeout must be > 0 s, got {self.watchdog_timeout}')
        if not 0 <= self.max_gap < SEQ_MODULO // 2 - 1:
            raise ValueError(f'max_gap must be in 0..{SEQ_MODULO // 2 - 2}, got {self.max_gap}')


@dataclass(frozen=True)
class Applied:
    """One step the motors execute: directions, the frame's seq (-1: watchdog), reason.

    reason: 'step' (as received), 'recovered' (a lost frame's step from the next frame's
    history), 'reversal' (refused 1 <-> -1, executed as a hold), 'watchdog' (hold).
    """

    directions: tuple[int, int, int, int]
    seq: int
    reason: str


@dataclass
class McuStats:
    frames: int = 0
    steps: int = 0
    heartbeats: int = 0
    duplicates: int = 0
    out_of_window: int = 0
    gaps: int = 0
    lost_frames: int = 0
    recovered: int = 0
    history_mismatch: int = 0
    refused_reversal: int = 0
    watchdog_trips: int = 0

    def as_dict(self) -> dict[str, int]:
        return dict(self.__dict__)


class Mcu:
    """Microcontroller state machine. States: WAITING (no frame yet), RUNNING, HOLDING."""

    def __init__(self, options: McuOptions | None = None, now: float = 0.0) -> None:
        self.options = options or McuOptions()
        self.stats = McuStats()
        self.state = 'WAITING'
        self._last_seq: int | None = None
        self._resync = True  # accept any new seq (start, or after a watchdog hold)
        self._last_code = HEARTBEAT_CODE
        self._last_valid = now
        self._prev = HOLD  # directions executed in the last step

    def tick(self, now: float) -> list[Applied]:
        """Check the watchdog at time ``now`` [s]; returns the hold step when it fires."""
        if self.state == 'RUNNING' and now - self._last_valid > self.options.watchdog_timeout:
            self.state = 'HOLDING'
            self.stats.watchdog_trips += 1
            self._resync = True
            self._last_code = HEARTBEAT_CODE
            self._prev = HOLD
            return [Applied(HOLD, -1, 'watchdog')]
        return []

    def on_frame(self, frame: Frame, now: float) -> list[Applied]:
        """Apply one valid frame received at ``now`` [s]; returns the steps executed."""
        out = self.tick(now)
        d = 1 if self._last_seq is None else (frame.seq - self._last_seq) % SEQ_MODULO
        if d == 0:
            self.stats.duplicates += 1
            return out
        if self._resync:
            lost = 0  # unknown after a hold: nothing is recovered
        else:
            if d > self.options.max_gap + 1:
                self.stats.out_of_window += 1
                return out
            if d == 1 and len(frame.codes) > 1 and frame.codes[1] != self._last_code:
                # The frame claims a predecessor we did not receive: not consistent.
                self.stats.history_mismatch += 1
                return out
            lost = d - 1
        self._resync = False
        self.stats.frames += 1
        self._last_seq = frame.seq
        self._last_valid = now
        self.state = 'RUNNING'
        if lost:
            self.stats.gaps += 1
            self.stats.lost_frames += lost
            if len(frame.codes) > 1:
                # history = 1: the frame just before this one is recovered.
                self.stats.recovered += 1
                self._apply(frame.codes[1], (frame.seq - 1) % SEQ_MODULO, 'recovered', out)
        self._apply(frame.codes[0], frame.seq, 'step', out)
        self._last_code = frame.codes[0]
        return out

    def _apply(self, code: int, seq: int, reason: str, out: list[Applied]) -> None:
        if code == HEARTBEAT_CODE:
            self.stats.heartbeats += 1
            self._prev = HOLD
            return
        dirs = unpack_status(code)
        if any(p * d < 0 for p, d in zip(self._prev, dirs, strict=True)):
            self.stats.refused_reversal += 1
            dirs, reason = HOLD, 'reversal'
        self.stats.steps += 1
        self._prev = dirs
        out.append(Applied(dirs, seq, reason))
