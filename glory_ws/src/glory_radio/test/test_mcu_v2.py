"""The v2 receiver's rules: counters, authentication, playout, watchdog, stop sequence, NV."""

from __future__ import annotations

from glory_radio.keys import LinkKey
from glory_radio.mcu_v2 import FrameOutcome, McuState, McuV2, McuV2Options, Reason
from glory_radio.nvstore import EepromCounterStore, TxCounter
from glory_radio.protocol import CODE_OF
from glory_radio.protocol_v2 import FrameEncoderV2, FrameKind, StreamDecoderV2
import pytest

KEY = LinkKey(bytes(range(16)))
OTHER = LinkKey(bytes(range(1, 17)))
MS = 1000


class Link:
    """A transmitter (encoder + counter) and a receiver (decoder + McuV2) with a clock: the
    counter is the transmitter's time ``t + t0`` in 10 ms ticks, the receiver's clock ``t``."""

    def __init__(self, key=KEY, rx_key=KEY, store=None, counter=None, options=None, t0=0):
        self.t = 0
        self.counter = counter or TxCounter(None, wall_us=lambda: self.t + t0)
        self.enc = FrameEncoderV2(key, self.counter)
        self.store = store if store is not None else EepromCounterStore()
        self.mcu = McuV2(rx_key, options or McuV2Options(), self.store, 0)
        self.dec = StreamDecoderV2()
        self.out = []
        self.outcomes = []

    def frame(self, kind=FrameKind.STEPS, steps=(), long=False) -> bytes:
        return self.enc.encode(kind, [CODE_OF[tuple(s)] for s in steps], long)

    def rx(self, wire: bytes, dt_ms: int = 30) -> list:
        self.t += dt_ms * MS
        for f in self.dec.feed(wire):
            self.outcomes.append(self.mcu.on_frame(f, self.t))
        return self.run(0)

    def run(self, ms: int) -> list:
        """Advance ``ms`` milliseconds in 1 ms ticks; the steps executed meanwhile."""
        got = []
        end = self.t + ms * MS
        while True:
            got += self.mcu.tick(self.t)
            if self.t >= end:
                break
            self.t += MS
        self.out += got
        return got


F = (1, 0, 0, 0)
B = (-1, 0, 0, 0)
Z = (0, 0, 0, 0)


def dirs(applied):
    return [a.directions for a in applied]


def test_long_frame_syncs_then_short_frames_play_out_one_per_step_period():
    link = Link()
    link.frame(steps=[F])  # an encoder's first frame is long (lost here) ...
    assert link.rx(link.frame(steps=[F, Z, F])) == []  # ... unsynced: short frames are ignored
    assert link.mcu.stats.unsynced == 1
    link.rx(link.frame(steps=[F, F], long=True))
    link.run(20)
    link.rx(link.frame(steps=[Z, F, F]), dt_ms=10)
    got = link.run(100)
    assert dirs(link.out) == [F, F, Z, F, F]
    steps = [a for a in link.out if a.reason == Reason.STEP]
    assert [a.t_us for a in steps[:2]] == [60 * MS, 70 * MS]  # the step clock, 10 ms
    assert steps[2].t_us == 90 * MS  # the next frame arrived at 90 ms: at once
    # counters: the send times in 10 ms ticks (30 ms, 80 ms)
    assert [(a.counter, a.index) for a in steps] == [(3, 0), (3, 1), (8, 0), (8, 1), (8, 2)]
    assert got and link.mcu.state == McuState.RUNNING


def test_replayed_frames_never_execute():
    link = Link()
    recorded = [link.frame(steps=[F], long=True)] + [link.frame(steps=[F]) for _ in range(5)]
    for w in recorded:
        link.rx(w)
    link.run(100)
    n = len(link.out)
    for w in recorded + recorded[::-1]:
        link.rx(w, dt_ms=5)
    link.run(50)
    assert len(link.out) == n
    s = link.mcu.stats
    assert s.stale_counter == 2  # the long frame, twice
    assert s.mac_fail == 10  # short frames land on a new counter: their MAC fails


def test_wrong_key_executes_nothing_and_counts_mac_failures():
    link = Link(key=OTHER)
    for k in range(20):
        link.rx(link.frame(steps=[F, F, F], long=k % 5 == 0))
    link.run(500)
    assert link.out == []
    assert link.mcu.stats.mac_fail == 4 and link.mcu.stats.unsynced == 16


def test_a_flipped_bit_anywhere_is_refused():
    link = Link()
    link.rx(link.frame(steps=[Z], long=True))
    wire = link.frame(steps=[F, F])
    for i in range(len(wire) - 1):
        for bit in range(8):
            damaged = bytearray(wire)
            damaged[i] ^= 1 << bit
            link.rx(b'\0' + bytes(damaged), dt_ms=1)
    link.run(50)
    assert [a for a in link.out if a.counter == 2] == []


def test_watchdog_holds_unsyncs_and_a_long_frame_resynchronises():
    link = Link()
    link.rx(link.frame(steps=[F, F], long=True))
    link.run(400)
    assert dirs(link.out) == [F, F, Z]
    assert link.out[-1].reason == Reason.WATCHDOG and link.mcu.state == McuState.HOLDING
    assert link.mcu.stats.watchdog_trips == 1
    link.rx(link.frame(steps=[F]))  # short: ignored until a long frame
    link.rx(link.frame(steps=[F], long=True))
    link.run(20)
    assert dirs(link.out) == [F, F, Z, F]


def test_reversal_rule_applies_to_the_executed_steps():
    link = Link()
    link.rx(link.frame(steps=[F, B, Z, B], long=True))
    link.run(50)
    assert dirs(link.out) == [F, Z, Z, B]
    assert link.out[1].reason == Reason.REVERSAL


def test_stop_sequence_runs_on_link_loss_then_holds():
    link = Link()
    link.rx(link.frame(FrameKind.STOP, [B, B, Z, Z], long=True))
    link.rx(link.frame(steps=[F, F, F]))
    link.run(500)
    got = link.out
    assert dirs(got) == [F, F, F, Z, B, Z, Z, Z]  # B right after F: refused (reversal)
    assert [a.reason for a in got[3:]] == [Reason.REVERSAL] + [Reason.STOP] * 3 + [Reason.WATCHDOG]
    assert link.mcu.stats.stop_runs == 1 and link.mcu.state == McuState.HOLDING
    # It ran once: a second loss holds at once.
    n = len(link.out)
    link.rx(link.frame(steps=[Z], long=True))
    link.run(500)
    assert dirs(link.out[n:]) == [Z, Z]


def test_stop_sequence_runs_when_the_steps_stop_but_the_link_lives():
    """Planner gone, bridge alive: heartbeats keep the link up, the steps stopped."""
    link = Link()
    link.rx(link.frame(FrameKind.STOP, [Z, (0, 1, 0, 0)], long=True))
    link.rx(link.frame(steps=[F]))
    for _ in range(6):
        link.rx(link.frame(steps=[]), dt_ms=100)  # heartbeats
    assert dirs(link.out) == [F, Z, (0, 1, 0, 0), Z]
    assert link.mcu.stats.watchdog_trips == 0 and link.mcu.state == McuState.RUNNING


def test_a_stale_stop_sequence_is_not_run():
    link = Link(options=McuV2Options(stop_max_age=0.5))
    link.rx(link.frame(FrameKind.STOP, [B, B], long=True))
    for _ in range(40):
        link.rx(link.frame(steps=[Z]), dt_ms=40)  # 1.6 s of steps, no new stop sequence
    got = link.run(400)
    assert [a.reason for a in got] == [Reason.WATCHDOG]


def test_an_empty_stop_frame_clears_the_sequence():
    link = Link()
    link.rx(link.frame(FrameKind.STOP, [B, B], long=True))
    link.rx(link.frame(FrameKind.STOP, []))
    link.rx(link.frame(steps=[Z]))
    link.run(400)
    assert [a.reason for a in link.out] == [Reason.STEP, Reason.WATCHDOG]


def test_forged_and_replayed_stop_frames_are_never_run():
    link = Link()
    forged = Link(key=OTHER, t0=50 * MS).frame(FrameKind.STOP, [F, F, F], long=True)
    old = link.frame(FrameKind.STOP, [F, F, F], long=True)  # recorded, never delivered now
    link.rx(link.frame(FrameKind.STOP, [], long=True))
    link.rx(link.frame(steps=[Z]))
    link.rx(forged)
    link.rx(old)  # counter 1 < 2: from the past
    link.run(400)
    assert [a.reason for a in link.out] == [Reason.STEP, Reason.WATCHDOG]
    assert link.mcu.stats.mac_fail == 1 and link.mcu.stats.stale_counter == 1


def test_reboot_resumes_above_every_used_counter_and_never_reopens_a_replay():
    store = EepromCounterStore()
    link = Link(store=store)
    recorded = [link.frame(steps=[F], long=k % 10 == 0) for k in range(30)]
    for w in recorded:
        link.rx(w, dt_ms=10)
    link.run(400)
    assert link.mcu.stats.nv_writes == 1 and store.load() == 0 + 256  # counters 0..29
    # Power cycle (a short one: 0.1 s): a new receiver on the same EEPROM cells.
    link.t += 100 * MS
    mcu = McuV2(KEY, McuV2Options(), EepromCounterStore(cells=store.cells), link.t)
    link.mcu = mcu
    for w in recorded:
        link.rx(w, dt_ms=1)
    assert mcu.stats.frames_ok == 0
    # Live traffic: ignored until it passes the reservation (the boot gap: 2.56 s of counters
    # after the last write), then executed.
    n = len(link.out)
    outcomes = []
    for k in range(120):
        link.rx(link.frame(steps=[Z], long=k % 10 == 0))
        outcomes.append(link.outcomes[-1])
    link.run(50)
    assert FrameOutcome.BOOT_GAP in outcomes and FrameOutcome.ACCEPTED in outcomes
    assert set(outcomes[: outcomes.index(FrameOutcome.ACCEPTED)]) <= {
        FrameOutcome.BOOT_GAP,
        FrameOutcome.UNSYNCED,
    }
    assert all(a.counter >= 256 for a in link.out[n:] if a.reason == Reason.STEP)


def test_eeprom_writes_are_one_per_reserve_and_levelled_over_the_ring():
    store = EepromCounterStore(slots=4)
    link = Link(store=store, options=McuV2Options(counter_reserve=10))
    link.rx(link.frame(steps=[Z], long=True), dt_ms=10)
    for _ in range(99):
        link.rx(link.frame(steps=[Z]), dt_ms=10)  # one tick per frame: counters 0..99
    assert store.writes == 10 and link.mcu.stats.nv_writes == 10
    assert [c[2] for c in store.cells] == [3, 3, 2, 2]
    assert store.load() == 100
    # A torn cell (power cut mid-write) is ignored; the previous one still bounds the counters.
    newest = max(range(4), key=lambda i: store.cells[i][0])
    store.cells[newest][1] ^= 1
    assert store.load() == 90


def test_bridge_restart_with_its_counter_file_is_followed(tmp_path):
    path = tmp_path / 'ctr'
    clock = {'t': 0}
    link = Link(counter=TxCounter(path, reserve=100, wall_us=lambda: clock['t']))
    for k in range(20):
        clock['t'] = link.t
        link.rx(link.frame(steps=[F], long=k == 0))
    last = link.mcu.last_counter
    # The bridge restarts at once: its counters resume at its reservation, up to 1 s (100
    # ticks) ahead of the robot's clock; the robot follows them forward.
    link.counter = TxCounter(path, reserve=100, wall_us=lambda: clock['t'])
    assert link.counter.value == 100 > last
    link.enc = FrameEncoderV2(KEY, link.counter)
    link.rx(link.frame(steps=[Z], long=True))
    link.rx(link.frame(steps=[F]))
    link.run(30)
    assert [a.counter for a in link.out[-2:]] == [100, 101]
    clock = link.mcu.clock.stats
    assert clock.clock_jumps == 1 and clock.stale_time == clock.ahead_time == 0


def test_options_ranges():
    with pytest.raises(ValueError, match='watchdog_timeout'):
        McuV2Options(watchdog_timeout=0.0)
    with pytest.raises(ValueError, match='step_rate'):
        McuV2Options(step_rate=0.0)


def test_a_long_stop_sequence_runs_whole_beyond_the_playout_depth():
    link = Link()
    seq = [(0, -1, 0, 0)] * 200 + [Z] * 100 + [(0, 1, 0, 0)] * 150
    link.rx(link.frame(FrameKind.STOP, seq, long=True))
    link.rx(link.frame(steps=[Z]))
    link.run(5000)
    stop = [a for a in link.out if a.reason == Reason.STOP]
    assert dirs(stop) == seq and link.mcu.stats.stop_steps == 450
    assert [a.t_us for a in stop[:2]] == [361 * MS, 371 * MS]  # watchdog at 60 + 300 ms
