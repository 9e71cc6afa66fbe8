"""The frame formats as the transmitter uses them: v1 (one step per frame) and v2 (batches,
stop sequences, long frames for resynchronisation); ``link.TxScheduler`` decides what to send
and when, a framer turns it into bytes."""

from __future__ import annotations

from collections.abc import Sequence
import math

from glory_radio.keys import LinkKey
from glory_radio.nvstore import TxCounter
from glory_radio.protocol import FrameEncoder, LinkProfile
from glory_radio.protocol_v2 import MAX_BATCH, FrameEncoderV2, FrameKind, code_of


class V1Framer:
    """Protocol v1 (unauthenticated): one step per frame, no stop sequence."""

    version = 1
    max_batch = 1
    supports_stop = False

    def __init__(self, profile: LinkProfile) -> None:
        self.encoder = FrameEncoder(profile)
        self.long_frames = 0

    def on_connect(self, now: float) -> None:
        """Nothing to do: v1 frames carry their whole state."""

    def steps(self, steps: Sequence[tuple[int, ...]], now: float) -> bytes:
        return self.encoder.step(steps[0])

    def heartbeat(self, now: float) -> bytes:
        return self.encoder.heartbeat()

    def stop(self, steps: Sequence[tuple[int, ...]], now: float, age: int = 0) -> bytes:
        raise NotImplementedError('protocol v1 has no stop sequence')


#: long frames in a row after connecting or after a planner silence (the robot is unsynced
#: then and ignores short frames): a noisy link (BER 2e-3) loses about one 14-byte frame in 4
RESYNC_LONG_FRAMES = 3


class V2Framer:
    """Protocol v2: authenticated batches; ``RESYNC_LONG_FRAMES`` long frames first after
    connecting (or a planner silence), then one every ``sync_period``; counters from
    ``counter`` (a ``nvstore.TxCounter``)."""

    version = 2
    max_batch = MAX_BATCH
    supports_stop = True

    def __init__(self, key: LinkKey, counter: TxCounter, sync_period: float = 1.0) -> None:
        self.encoder = FrameEncoderV2(key, counter)
        self.counter = counter
        self.sync_period = sync_period
        self._last_long = -math.inf
        self._resync_left = RESYNC_LONG_FRAMES
        self.long_frames = 0

    def on_connect(self, now: float) -> None:
        self._last_long = -math.inf
        self._resync_left = RESYNC_LONG_FRAMES

    def _frame(
        self, kind: FrameKind, steps: Sequence[Sequence[int]], now: float, age: int = 0
    ) -> bytes:
        """A long frame when a resync is due or ``sync_period`` passed (or the encoder needs
        one: the counter moved more than 63 ticks); the state changes only once it is built
        (a counter that cannot be reserved raises, and nothing is consumed)."""
        want = self._resync_left > 0 or now - self._last_long >= self.sync_period
        data = self.encoder.encode(kind, [code_of(s) for s in steps], want, age)
        if self.encoder.last_long:
            self._resync_left = max(0, self._resync_left - 1)
            self._last_long = now
            self.long_frames += 1
        return data

    def steps(self, steps: Sequence[tuple[int, ...]], now: float) -> bytes:
        return self._frame(FrameKind.STEPS, steps, now)

    def heartbeat(self, now: float) -> bytes:
        return self._frame(FrameKind.STEPS, (), now)

    def stop(self, steps: Sequence[tuple[int, ...]], now: float, age: int = 0) -> bytes:
        """A stop frame; ``age``: the sequence's age now, counter ticks (protocol_v2)."""
        return self._frame(FrameKind.STOP, steps, now, age)
