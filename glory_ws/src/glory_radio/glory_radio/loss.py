"""The loss-rate watchdog of the v2 receiver (pure, integer time; the C port is glory_rx2.c).

A jammer can drop step frames one by one without ever starving the link watchdog (a valid
frame every 0.3 s keeps it fed). Long frames state ``fseq``, the number of frames the bridge
sent (mod 2^16, authenticated), so between two accepted long frames the receiver knows how many
frames were sent and counts how many it accepted. Over a window of at least ``window_us`` (one
``sync_period``, 1 s, by default) it judges the share lost: above ``max_loss`` it trips (the
receiver stops as on a lost link and accepts no steps until a window with less loss).

A count that cannot be right (more accepted than sent, or more sent than the link can carry in
the elapsed time: a restarted bridge numbers from 0 again) starts a new window without a
verdict.
"""

from __future__ import annotations

from dataclasses import dataclass
import enum

from glory_radio.protocol_v2 import FSEQ_MOD

#: frames per second the link can carry at most (8-byte frames at 620 B/s: 77.5), with margin
MAX_FRAME_RATE = 100


class LossVerdict(enum.IntEnum):
    NONE = 0  # no window completed with this frame
    OK = 1
    TRIP = 2


@dataclass
class LossStats:
    lost_frames: int = 0  # frames the bridge sent that were not accepted (judged windows)
    loss_windows: int = 0
    loss_trips: int = 0
    loss_resets: int = 0  # windows dropped because the counts could not be right
    worst_loss_permille: int = 0  # the largest loss of a judged window (for the alarm)


class LossMonitor:
    """Counts accepted frames between long frames and judges the share lost per window."""

    def __init__(self, max_loss: float, window_us: int, min_frames: int = 8) -> None:
        self.max_loss_permille = round(max_loss * 1000)
        self.window_us = window_us
        self.min_frames = min_frames
        self.stats = LossStats()
        self._anchor: tuple[int, int] | None = None  # (fseq, step clock us) of a long frame
        self._received = 0

    def reset(self) -> None:
        """Forget the window (the receiver unsynced: the next long frame starts a new one)."""
        self._anchor = None
        self._received = 0

    def on_frame(self, fseq: int | None, now_us: int) -> LossVerdict:
        """One accepted frame (``fseq`` for a long one, None for a short one) at ``now_us``."""
        if self._anchor is None:
            if fseq is not None:
                self._anchor, self._received = (fseq, now_us), 0
            return LossVerdict.NONE
        self._received += 1
        if fseq is None:
            return LossVerdict.NONE
        f0, t0 = self._anchor
        elapsed = now_us - t0
        if elapsed < self.window_us:
            return LossVerdict.NONE
        sent = (fseq - f0) % FSEQ_MOD
        received, s = self._received, self.stats
        self._anchor, self._received = (fseq, now_us), 0
        if received > sent or sent > MAX_FRAME_RATE * (elapsed // 1000 + 1000) // 1000:
            s.loss_resets += 1
            return LossVerdict.NONE
        lost = sent - received
        permille = lost * 1000 // sent if sent else 0
        s.lost_frames += lost
        s.loss_windows += 1
        s.worst_loss_permille = max(s.worst_loss_permille, permille)
        if sent >= self.min_frames and permille > self.max_loss_permille:
            s.loss_trips += 1
            return LossVerdict.TRIP
        return LossVerdict.OK
