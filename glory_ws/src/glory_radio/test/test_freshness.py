"""Freshness (issue 25) on the Python receiver, time injected: frames the robot never heard do
not execute later, a legitimate restart or clock step gets through at once, the robot's clock
cannot be pulled back, and the edges the review found (counter top, EEPROM store, the loss
rate, a stale stop sequence). The same scenarios run on the C receiver in test_firmware_c2.py.
"""

from __future__ import annotations

from cobs import cobs
from glory_radio.keys import LinkKey
from glory_radio.mcu_v2 import FrameOutcome, McuV2, McuV2Options, Reason
from glory_radio.nvstore import BaseClock, EepromCounterStore, TxCounter
from glory_radio.protocol_v2 import COUNTER_MAX, FrameEncoderV2, FrameKind, StreamDecoderV2
from glory_radio.robot_clock import Freshness, FreshnessJudge, ModelRtc
from glory_testing import radio_freshness as fr
import pytest

KEY = LinkKey(bytes.fromhex('00112233445566778899aabbccddeeff'))
S = fr.S


def run(sc: fr.Scenario, options: McuV2Options | None = None, store=None):
    """The Python receiver through a scenario: (executed steps, the receiver)."""
    mcu = McuV2(KEY, options or McuV2Options(), store or EepromCounterStore(), sc.power_up_us)
    dec = StreamDecoderV2()
    out = []
    for t, data in sc.chunks:
        for f in dec.feed(data):
            mcu.on_frame(f, t)
        out += mcu.tick(t)
    return out, mcu


def moving(out, counters) -> list:
    return [a for a in out if a.reason == Reason.STEP and a.counter in counters]


def test_a_recording_played_at_power_up_executes_nothing_and_live_traffic_runs():
    sc = fr.recorded_while_off(KEY, age_us=2 * S)
    out, mcu = run(sc)
    assert moving(out, sc.held) == []
    assert mcu.clock.stats.stale_time >= 3  # its long frames, 2..5 s old: refused by time
    live = moving(out, sc.live)
    assert len(live) >= 90 and live[0].t_us - sc.marks['live'] < 0.1 * S


@pytest.mark.parametrize('late_s', [1, 4, 3600])
def test_frames_held_back_and_delivered_late_execute_nothing(late_s):
    sc = fr.held_back(KEY, late_s * S)
    out, mcu = run(sc)
    assert moving(out, sc.held) == []
    assert mcu.clock.stats.stale_time >= 2 and mcu.clock.stats.worst_lag_us > late_s * S * 0.9
    # the live bridge is followed again at once
    after = [a for a in moving(out, sc.live) if a.t_us >= sc.marks['live']]
    assert len(after) >= 90 and after[0].t_us - sc.marks['live'] < 0.1 * S


@pytest.mark.parametrize(('age_s', 'runs'), [(0.0, True), (0.6, True), (1.1, False)])
def test_a_stop_sequence_is_judged_by_when_it_was_computed_not_when_it_was_sent(age_s, runs):
    """Issue 24: a stop frame states the sequence's age at sending; the robot runs it on the
    watchdog (0.3 s after the silence) only if it was computed within stop_max_age +
    watchdog_timeout (1.3 s): sent 30 ms before the silence, 0.6 s old then, it runs; 1.1 s
    old it does not, although its frame was fresh (before issue 24 it would have run)."""
    sc = fr.aged_stop_sequence(KEY, round(age_s * 100))
    out, mcu = run(sc)
    ran = [a for a in out if a.reason == Reason.STOP]
    assert mcu.clock.stats.stale_time == 0  # every frame accepted: fresh frames
    assert bool(ran) == runs and mcu.stats.stop_runs == int(runs)
    assert mcu.stats.watchdog_trips == 1
    if runs:
        assert ran[0].t_us - sc.marks['silence'] < 0.4 * S


@pytest.mark.parametrize(('late_s', 'runs'), [(0.4, 1), (2.0, 0), (3600.0, 0)])
def test_a_held_stop_frame_is_judged_by_its_own_time(late_s, runs):
    """Delivered 0.4 s late (within max_frame_age) it is accepted, and it runs on the watchdog
    0.3 s later only because its frame time is then 0.7 s old (< stop_max_age + watchdog);
    later than the age it is refused and nothing runs (the robot had run the live sequence on
    its watchdog already, once)."""
    sc = fr.held_stop_frame(KEY, round(late_s * S))
    out, mcu = run(sc)
    late_runs = [a for a in out if a.reason == Reason.STOP and a.counter in sc.held]
    assert bool(late_runs) == bool(runs)
    assert mcu.stats.stop_runs == 1 + runs
    if not runs:
        assert mcu.clock.stats.stale_time == 1


def test_a_stop_frame_accepted_in_time_is_too_old_to_run_once_its_frame_time_is():
    """stop_max_age counts from the frame's time, not from when the robot received it."""
    opts = McuV2Options(stop_max_age=0.2, watchdog_timeout=0.3)
    sc = fr.held_stop_frame(KEY, round(0.45 * S))  # accepted; 0.45 + 0.3 > 0.2 + 0.3
    out, mcu = run(sc, opts)
    assert mcu.clock.stats.stale_time == 0  # accepted: it came within max_frame_age ...
    assert [a for a in out if a.counter in sc.held] == []  # ... but was too old to run


@pytest.mark.parametrize('step_s', [5, -5])
def test_a_bridge_restart_and_a_base_clock_step_get_through_at_once(tmp_path, step_s):
    sc = fr.restart_and_clock_step(KEY, tmp_path / 'counter', step_s * S)
    out, mcu = run(sc)
    for mark in ('restart', 'step'):
        first = min(a.t_us for a in moving(out, sc.live) if a.t_us >= sc.marks[mark])
        assert first - sc.marks[mark] < 2 * S, mark
    c = mcu.clock.stats
    assert c.stale_time == c.ahead_time == 0
    # The restarted bridge starts at its reservation (up to 2 s ahead): the robot follows it;
    # +5 s: followed too (a clock jump); -5 s: the bridge's clock never goes back.
    assert c.clock_jumps == (2 if step_s > 0 else 1)


def test_the_robot_clock_moves_back_only_at_the_rated_drift():
    """An attacker who delays every frame a little more each time gains at most
    clock_drift_ppm of the time it keeps it up: after 1000 s, 5 ms beyond max_frame_age."""
    rtc = ModelRtc(fr.T0)
    judge = FreshnessJudge(rtc, 500_000, 10 * S, 5, 2 * S)
    sent = fr.T0
    delay = 0
    accepted = 0
    for _ in range(10_000):  # a frame every 0.1 s for 1000 s, each 1 ms later than the last
        sent += 100_000
        delay += 1000
        rtc.world_us = sent + delay
        c = sent // 10_000
        if judge.judge(c) == Freshness.FRESH:
            judge.accept(c)
            accepted += 1
    assert judge.stats.clock_back_us <= 5 * 1000 + 10
    assert accepted < 600  # refused once the delay passed max_frame_age + 5 ms
    assert judge.stats.stale_time == 10_000 - accepted


def test_the_drift_allowance_after_a_long_power_off_is_capped():
    """Off for 30 days with a fast RTC: frames up to max_frame_age + max_clock_pullback old are
    accepted (then the clock agrees again), never older."""
    rtc = ModelRtc(fr.T0 + 30 * 86_400 * S)
    floor_counter = fr.T0 // 10_000 + 256
    judge = FreshnessJudge(rtc, 500_000, 10 * S, 5, 2 * S, floor_counter * 10_000 - 2_560_000)
    now = rtc.world_us
    assert judge.judge((now - 2_600_000) // 10_000) == Freshness.STALE
    assert judge.judge((now - 2_400_000) // 10_000) == Freshness.FRESH
    judge.accept((now - 2_400_000) // 10_000)
    assert judge.now_us() == now - 2_000_000  # pulled back by the cap, not more
    assert judge.judge((now - 2_000_000 - 600_000) // 10_000) == Freshness.STALE


def test_an_rtc_that_lost_time_refuses_everything_and_says_so():
    sc = fr.held_back(KEY, S)
    rtc = ModelRtc(fr.T0, valid=False)
    mcu = McuV2(KEY, McuV2Options(), None, fr.T0, rtc)
    dec = StreamDecoderV2()
    outcomes = [mcu.on_frame(f, t) for t, d in sc.chunks for f in dec.feed(d)]
    assert set(outcomes) == {FrameOutcome.NO_CLOCK, FrameOutcome.UNSYNCED}
    assert mcu.tick(fr.T0 + 10 * S) == [] and mcu.clock.stats.no_clock > 0


def test_a_robot_clock_behind_its_eeprom_floor_is_raised_to_it():
    store = EepromCounterStore()
    assert store.write(fr.T0 // 10_000 + 256)
    rtc = ModelRtc(0)  # an RTC reset to 1970
    mcu = McuV2(KEY, McuV2Options(), store, 0, rtc)
    assert mcu.clock.boot_raise_us > 0 and rtc.read_us() == fr.T0


def test_selective_jamming_trips_the_loss_watchdog_and_clean_traffic_resumes():
    sc = fr.selectively_jammed(KEY, drop_every=2)
    out, mcu = run(sc)
    loss = mcu.loss.stats
    assert loss.loss_trips >= 1 and mcu.stats.dropped_on_probation > 0
    jammed = [a for a in out if sc.marks['jam'] + 1.2 * S < a.t_us < sc.marks['clean']]
    assert not [a for a in jammed if a.reason == Reason.STEP]  # held while jammed
    after = [a for a in out if a.t_us > sc.marks['clean'] + 2.5 * S and a.reason == Reason.STEP]
    assert len(after) >= 30  # resumed after a clean window


def test_a_noisy_share_of_losses_does_not_trip():
    sc = fr.selectively_jammed(KEY, drop_every=10)  # 10 % of the short frames lost
    out, mcu = run(sc)
    assert mcu.loss.stats.loss_trips == 0 and mcu.loss.stats.lost_frames > 5


def test_a_short_frame_needs_a_long_frame_within_the_sync_timeout():
    t = {'us': 0}
    enc = FrameEncoderV2(KEY, TxCounter(None, wall_us=lambda: t['us']))
    mcu = McuV2(KEY)
    dec = StreamDecoderV2()

    def send(long=False):
        for f in dec.feed(enc.steps([(0, 0, 0, 0)], long)):
            return mcu.on_frame(f, t['us'] + 1000)

    assert send(True) == FrameOutcome.ACCEPTED
    outcomes = []
    for _ in range(100):  # 3 s of short frames only (the long ones jammed)
        t['us'] += 30_000
        outcomes.append(send())
    assert outcomes[:80] == [FrameOutcome.ACCEPTED] * 80
    assert outcomes[-10:] == [FrameOutcome.UNSYNCED] * 10


def test_the_counter_top():
    """A counter in the top window exhausts the receiver (rekey); the bridge stops before."""
    top = COUNTER_MAX - 100
    t = {'us': top * 10_000}
    counter = TxCounter(None, wall_us=lambda: t['us'])
    with pytest.raises(Exception, match='rekey'):
        counter()
    # A receiver whose EEPROM floor is in the top window refuses everything.
    store = EepromCounterStore()
    assert store.write(top)
    mcu = McuV2(KEY, McuV2Options(), store, 0)
    assert mcu.exhausted
    low = FrameEncoderV2(KEY, TxCounter(None, wall_us=lambda: 10**6))
    f = StreamDecoderV2().feed(low.steps([(0, 0, 0, 0)], True))[0]
    assert mcu.on_frame(f, 10**6) == FrameOutcome.EXHAUSTED


def test_nothing_raises_at_the_top_and_everything_after_it_is_refused():
    """The review: past 2^32 Python raised OverflowError and any short frame, even forged,
    killed the emulator's reader thread. Now an authentic counter in the top window exhausts
    the receiver, and every frame after it, short or long, forged or not, is refused."""
    top = COUNTER_MAX - 100
    enc = FrameEncoderV2(KEY, lambda: top)  # a counter at the top (the bridge stops before)
    mcu = McuV2(KEY, McuV2Options(), None, 0, ModelRtc(top * 10_000))
    dec = StreamDecoderV2()
    assert mcu.on_frame(dec.feed(enc.steps([(0, 0, 0, 0)], True))[0], 0) == (
        FrameOutcome.EXHAUSTED
    )
    short = cobs.encode(bytes([0x01, 2, 3, 4, 5])) + b'\0'  # a short heartbeat, any tag
    assert mcu.on_frame(dec.feed(short)[0], 1000) == FrameOutcome.EXHAUSTED
    assert mcu.exhausted and mcu.stats.exhausted == 2 and mcu.tick(10**6) == []


def test_eeprom_edges():
    store = EepromCounterStore(slots=4)
    assert store.write((1 << 40) - 1)  # all ones in 40 bits: a valid reservation, not blank
    assert store.load() == (1 << 40) - 1
    assert EepromCounterStore(slots=4, cells=store.cells).load() == (1 << 40) - 1
    assert not store.write(1 << 40)  # wider than the cell: refused, nothing changed
    assert store.load() == (1 << 40) - 1 and store.write_failures == 1
    blank = EepromCounterStore(slots=4)
    assert blank.load() == 0


def test_a_failed_eeprom_write_refuses_the_frame():
    class FailingStore(EepromCounterStore):
        def write(self, value: int) -> bool:
            return False

    t = {'us': 10**6}
    enc = FrameEncoderV2(KEY, TxCounter(None, wall_us=lambda: t['us']))
    mcu = McuV2(KEY, McuV2Options(), FailingStore(), 0)
    f = StreamDecoderV2().feed(enc.steps([(1, 0, 0, 0)] * 3, True))[0]
    assert mcu.on_frame(f, 10**6) == FrameOutcome.NV_FAIL
    assert mcu.tick(2 * 10**6) == [] and mcu.stats.nv_fail == 1


def test_a_stale_stop_sequence_found_by_the_step_watchdog_is_forgotten():
    """The review's C wrap case, in Python: a sequence found stale must not come back."""
    t = {'us': 0}
    enc = FrameEncoderV2(KEY, TxCounter(None, wall_us=lambda: t['us']))
    mcu = McuV2(KEY)
    dec = StreamDecoderV2()

    def send(kind=FrameKind.STEPS, codes=(40,), long=False):
        for f in dec.feed(enc.encode(kind, list(codes), long)):
            mcu.on_frame(f, t['us'])
        return mcu.tick(t['us'])

    send(FrameKind.STOP, (41, 41), long=True)
    for k in range(200):  # 2 s of steps: the sequence ages past stop_max_age + watchdog
        t['us'] += 10_000
        send(long=k % 90 == 0)
    for k in range(10):  # heartbeats: the link lives, the steps stopped
        t['us'] += 100_000
        send(codes=(), long=k == 5)
    assert mcu.stats.stop_runs == 0  # stale when the step watchdog looked: forgotten
    t['us'] += 10**6
    mcu.tick(t['us'])  # and the link watchdog finds none either
    assert mcu.stats.watchdog_trips == 1 and mcu.stats.stop_runs == 0


def test_the_bridge_clock_never_goes_back():
    wall = {'us': 1000 * S}
    clock = BaseClock(lambda: wall['us'])
    assert clock.now_us() == 1000 * S
    wall['us'] -= 5 * S  # the system clock stepped back
    assert clock.now_us() == 1000 * S and clock.steps_back == 1
    wall['us'] += S
    assert clock.now_us() == 1001 * S  # on at the clock's rate from where it was
    assert BaseClock(lambda: 10 * S, floor_us=20 * S).now_us() == 20 * S


def test_an_alarm_that_trips_for_another_reason_still_says_what_was_refused_and_why():
    """The loss-rate watchdog's ERROR in a period where frames were also refused as old: the
    message names both (the refusal's reason is never hidden behind the first alarm)."""
    from glory_common.node import DiagLevel
    from glory_radio.keys import LinkKey
    from glory_radio.mcu_v2 import McuV2Options
    from glory_radio.nvstore import EepromCounterStore
    from glory_radio.receiver import ReceiverV2
    from glory_radio.robot_clock import ModelRtc

    rx = ReceiverV2(
        LinkKey(bytes(range(16))), McuV2Options(), EepromCounterStore(None), 0.0, 10, ModelRtc()
    )
    rx.health()
    rx.mcu.clock.stats.stale_time += 3
    rx.mcu.clock.stats.worst_lag_us = 4_000_000
    rx.mcu.loss.stats.loss_trips += 1
    h = rx.health()
    assert h.level == DiagLevel.ERROR
    assert 'loss-rate watchdog' in h.message
    assert "3 were up to 4.0 s older than the robot's clock allows (held back" in h.message
