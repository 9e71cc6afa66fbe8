"""Protocol v2 against the issue's attacker: noise, forgery, replay (smaller counts here).

The full counts (10^6 frames each) run in ``bench/bench_radio.py --security``, about a minute
per experiment in Python; here 10^5 (noise) and 5 x 10^4 (forgery, replay) keep the package's
tests near 30 s.
"""

from __future__ import annotations

from glory_radio.channel import ChannelOptions
from glory_radio.keys import LinkKey
from glory_radio.mcu_v2 import Reason
from glory_radio.nvstore import EepromCounterStore
from glory_testing.radio_injection_v2 import (
    Receiver,
    deliver,
    end_us,
    frames_of,
    judge,
    noisy_run,
    on_time,
    random_frames,
    time_counter,
    transmit,
)
import numpy as np
import pytest

KEY = LinkKey(bytes.fromhex('8f3a2b1c0d9e8f7a6b5c4d3e2f1a0b9c'))
WRONG = LinkKey(bytes.fromhex('8f3a2b1c0d9e8f7a6b5c4d3e2f1a0b9d'))
HARSH = ChannelOptions(ber=1e-3, p_drop=1e-3, p_insert=1e-3, p_burst=1e-3, burst_max=32, seed=7)


@pytest.mark.slow
def test_harsh_channel_executes_no_wrong_step():
    tx, rx, verdict, channel = noisy_run(KEY, 100_000, HARSH, seed=11)
    assert channel['bit_flips'] > 4000 and channel['bursts'] > 500
    assert rx.mcu.stats.mac_fail > 1000  # damage reached the MAC, and the MAC caught it
    assert verdict.wrong == 0, verdict.first_wrong
    assert verdict.exact > 0.85 * tx.steps
    assert (
        verdict.exact + verdict.reversal_holds + verdict.watchdog_holds + verdict.stop_steps
        == verdict.executed
    )


def test_random_content_frames_execute_nothing():
    """Forged frames between live ones (the receiver synced, so they reach the MAC check)."""
    live = transmit(KEY, 2_000, seed=9, batch=3, sync_every=1)
    forged = random_frames(50_000, seed=1)
    rx = Receiver(KEY)
    live_frames = frames_of(live)
    rx.run(
        (t, f)
        for k, (t, lf) in enumerate(on_time(live))
        for f in [lf, *forged[25 * k : 25 * k + 25]]
    )
    t = end_us(live) + 10_000
    rx.idle(t + 2 * 10**6)
    verdict = judge(rx.applied, live.frames)
    assert verdict.wrong == 0, verdict.first_wrong
    s = rx.mcu.stats
    assert s.frames_ok == len(live_frames)
    c = rx.mcu.clock.stats
    # the forged well-formed frames: refused for their time (before any MAC) or by the MAC
    assert s.mac_fail > 10_000 and c.stale_time + c.ahead_time > 1_000
    assert s.mac_fail + s.stale_counter + c.stale_time + c.ahead_time > 20_000
    garbage = np.random.default_rng(2).integers(0, 256, 10**6, dtype=np.uint8).tobytes()
    n = len(rx.applied)
    deliver(rx, [garbage[i : i + 1000] for i in range(0, len(garbage), 1000)], 2 * 10**9)
    assert [a for a in rx.applied[n:] if a.reason != Reason.WATCHDOG] == []


def test_valid_looking_frames_under_a_wrong_key_execute_nothing():
    tx = transmit(WRONG, 50_000, seed=2)
    rx = Receiver(KEY)
    # in chunks of 60 bytes (0.1 s of the link), each at the time its last byte was sent
    rx.run(
        (int(tx.byte_us[min(i + 59, len(tx.wire) - 1)]), tx.wire[i : i + 60])
        for i in range(0, len(tx.wire), 60)
    )
    rx.idle(int(tx.byte_us[-1]) + 10**6)
    assert rx.applied == []
    s = rx.mcu.stats
    assert s.frames_ok == 0 and s.mac_fail > 1000 and s.mac_fail + s.unsynced == 50_000


def live_ok(rx: Receiver, start: int, live) -> None:
    """Everything executed from ``start`` on is the live transmission, none of it missing."""
    new = rx.applied[start:]
    verdict = judge(new, live.frames)
    assert verdict.wrong == 0, verdict.first_wrong
    assert verdict.exact + verdict.reversal_holds == live.steps


@pytest.mark.slow
def test_replay_in_order_shuffled_interleaved_after_bridge_restart_and_mcu_reboot(tmp_path):
    counter_file = tmp_path / 'bridge.counter'
    store = EepromCounterStore(tmp_path / 'mcu.eeprom')
    counter, clock = time_counter(counter_file)
    mission = transmit(KEY, 50_000, seed=3, counter=counter, clock=clock)  # "recorded"
    rx = Receiver(KEY, store=store)
    rx.run(on_time(mission))
    t = end_us(mission) + 10**6
    rx.idle(t)
    assert judge(rx.applied, mission.frames).wrong == 0
    recorded = frames_of(mission)
    rng = np.random.default_rng(4)

    def replay_executes_nothing(frames, t0):
        n = len(rx.applied)
        t_end = deliver(rx, frames, t0, 10_000)
        rx.idle(t_end + 10**6)
        assert [a for a in rx.applied[n:] if a.reason != Reason.WATCHDOG] == []
        return t_end + 10**6

    def live_from(t0, seed, counter):
        live = transmit(KEY, 2_000, seed=seed, counter=counter, clock=clock, t0_us=t0)
        return live, on_time(live)

    # 1. In order, 2. shuffled.
    t = replay_executes_nothing(recorded, t + 2 * 10**6)
    t = replay_executes_nothing([recorded[i] for i in rng.permutation(len(recorded))], t)
    # 3. Interleaved with live traffic: the live steps all execute, none of the replayed.
    live, timed = live_from(t, 5, counter)
    n = len(rx.applied)
    rx.run(
        (tf, f)
        for tf, lf in timed
        for f in [*(recorded[int(i)] for i in rng.integers(0, len(recorded), 2)), lf]
    )
    t = end_us(live) + 10**6
    rx.idle(t)
    live_ok(rx, n, live)
    # 4. After a bridge restart (its counter file kept): replay, then the new bridge's traffic.
    counter, _ = time_counter(counter_file, clock)
    t = replay_executes_nothing(recorded, t + 10**6)
    live, timed = live_from(t, 6, counter)
    n = len(rx.applied)
    rx.run(timed)
    t = end_us(live) + 10**6
    rx.idle(t)
    live_ok(rx, n, live)
    # 5. After a reboot of the microcontroller (its EEPROM kept): replay, then live traffic.
    rx = Receiver(KEY, store=EepromCounterStore(tmp_path / 'mcu.eeprom'), now_us=t)
    t = replay_executes_nothing(recorded, t + 10**6)
    live, timed = live_from(t, 7, counter)
    n = len(rx.applied)
    rx.run(timed)
    rx.idle(end_us(live) + 10**6)
    verdict = judge(rx.applied[n:], live.frames)
    assert verdict.wrong == 0
    # The boot gap is the reservation's span after the last write (2.56 s): the reboot came
    # more than that after it, so nothing of the live traffic is lost.
    assert verdict.exact + verdict.reversal_holds == live.steps
    assert rx.mcu.stats.frames_ok > 1900
