"""Error-injection experiment: send N frames through a noisy channel, check what executes.

Shared by the tests and ``bench/bench_radio.py``. The transmitted steps are planner-like
(random per-motor walks that obey the no-reversal rule, about 1% heartbeats). The received
byte stream is fed to ``StreamDecoder`` in random-sized chunks and the valid frames to
``Mcu``. Every step the microcontroller executes is matched against the transmitted frames
(the n-th transmitted frame has seq n mod 256): a step is *wrong* when no transmitted frame
at or after the last matched one, within the sequence window, carries that seq and status.
A hold that the reversal rule or the watchdog produced is legitimate and counted apart.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from glory_radio.channel import ChannelOptions, NoisyChannel
from glory_radio.mcu import Mcu, McuOptions
from glory_radio.protocol import (
    CODE_OF,
    HEARTBEAT_CODE,
    SEQ_MODULO,
    FrameEncoder,
    LinkProfile,
    StreamDecoder,
)
import numpy as np


def planner_like_codes(n: int, seed: int = 0, p_heartbeat: float = 0.01) -> np.ndarray:
    """``n`` status codes from random walks of the four motors without 1 <-> -1 reversals."""
    rng = np.random.default_rng(seed)
    d = rng.integers(-1, 2, size=(n, 4))
    reversal = np.zeros_like(d, dtype=bool)
    reversal[1:] = d[1:] * d[:-1] == -1
    d[reversal] = 0
    codes = ((d + 1) * np.array([1, 3, 9, 27])).sum(axis=1)
    codes[rng.random(n) < p_heartbeat] = HEARTBEAT_CODE
    return codes.astype(np.int64)


@dataclass
class InjectionReport:
    frames_sent: int = 0
    wire_bytes: int = 0
    received_bytes: int = 0
    frames_decoded: int = 0
    steps_sent: int = 0
    steps_executed: int = 0
    steps_exact: int = 0
    steps_recovered: int = 0
    holds_reversal: int = 0
    holds_watchdog: int = 0
    wrong: int = 0
    decoder: dict[str, int] = field(default_factory=dict)
    mcu: dict[str, int] = field(default_factory=dict)
    channel: dict[str, int] = field(default_factory=dict)

    @property
    def frame_loss(self) -> float:
        return 1.0 - self.frames_decoded / max(self.frames_sent, 1)


def run_injection(
    n_frames: int,
    channel: ChannelOptions,
    profile: LinkProfile | None = None,
    mcu_options: McuOptions | None = None,
    rate: float = 100.0,
    seed: int = 0,
) -> InjectionReport:
    """Run the experiment; ``rate`` [frames/s] sets the receive times seen by the watchdog."""
    profile = profile or LinkProfile()
    codes = planner_like_codes(n_frames, seed)
    enc = FrameEncoder(profile)
    wire = b''.join([enc.code(int(c)) for c in codes])
    noisy = NoisyChannel(channel)
    rx = noisy.apply(wire)
    rep = InjectionReport(frames_sent=n_frames, wire_bytes=len(wire), received_bytes=len(rx))
    rep.steps_sent = int((codes != HEARTBEAT_CODE).sum())
    dec = StreamDecoder(profile)
    mcu = Mcu(mcu_options)
    rng = np.random.default_rng(seed + 1)
    # Receive time of a byte: its position at the transmitter's byte rate.
    byte_time = 1.0 / (rate * profile.bytes_per_step)
    cuts = np.cumsum(rng.integers(1, 8 * profile.wire_len, size=len(rx) // profile.wire_len + 2))
    cuts = cuts[cuts < len(rx)]
    # Index of the next transmitted frame that may still match, and how far ahead the
    # microcontroller may legitimately jump (any seq after a watchdog hold).
    state = [0, mcu.options.max_gap + 2]
    start = 0
    code_list = codes.tolist()
    for end in [*cuts.tolist(), len(rx)]:
        now = end * byte_time
        for frame in dec.feed(rx[start:end]):
            for ap in mcu.on_frame(frame, now):
                _check(ap, code_list, state, mcu.options.max_gap + 2, rep)
        for ap in mcu.tick(now):
            _check(ap, code_list, state, mcu.options.max_gap + 2, rep)
        start = end
    rep.frames_decoded = dec.stats.frames_ok
    rep.decoder = dec.stats.as_dict()
    rep.mcu = mcu.stats.as_dict()
    rep.channel = dict(noisy.stats.__dict__)
    return rep


def _check(ap, codes: list[int], state: list[int], window: int, rep: InjectionReport) -> None:
    """Match one executed step to the transmitted frames; updates ``state``."""
    rep.steps_executed += 1
    last, ahead = state
    if ap.reason == 'watchdog':
        rep.holds_watchdog += 1
        state[1] = SEQ_MODULO
        return
    # The first transmitted frame at or after ``last`` with this seq.
    j = last + (ap.seq - last) % SEQ_MODULO
    if j >= len(codes) or j - last >= ahead:
        rep.wrong += 1
        return
    sent = codes[j]
    if ap.reason == 'reversal':
        # A refused step must be a real transmitted step (not a heartbeat).
        if sent == HEARTBEAT_CODE:
            rep.wrong += 1
            return
        rep.holds_reversal += 1
    elif sent == HEARTBEAT_CODE or CODE_OF[ap.directions] != sent:
        rep.wrong += 1
        return
    else:
        rep.steps_exact += 1
        if ap.reason == 'recovered':
            rep.steps_recovered += 1
    state[0], state[1] = j + 1, window
