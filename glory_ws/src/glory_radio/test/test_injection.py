"""Error injection: 10^6 frames through bit flips, dropped and inserted bytes, garbage bursts.

The full 10^6-frame run (default profile) takes about 15 s here; the other profiles and
the watchdog case run on fewer frames. bench/bench_radio.py prints the same experiment.
"""

from __future__ import annotations

from glory_radio.channel import ChannelOptions
from glory_radio.mcu import McuOptions
from glory_radio.protocol import LinkProfile
from glory_testing.radio_injection import run_injection
import numpy as np
import pytest

# real processes, or more than a few seconds each: `make test-fast` leaves them out
pytestmark = pytest.mark.slow

# Per byte: 1e-3 bit error rate (8e-3 of bytes hit), 1e-3 dropped, 1e-3 inserted, 1e-3
# garbage bursts of 1..32 bytes: about 8% of frames damaged, far worse than a usable radio.
HARSH = ChannelOptions(ber=1e-3, p_drop=1e-3, p_insert=1e-3, p_burst=1e-3, burst_max=32, seed=7)


@pytest.mark.slow
def test_one_million_frames_no_wrong_step_executed():
    rep = run_injection(1_000_000, HARSH, LinkProfile(), seed=11)
    assert rep.frames_sent == 1_000_000
    # The channel really did damage: tens of thousands of segments were rejected.
    assert rep.channel['bit_flips'] > 40_000 and rep.channel['bursts'] > 5_000
    assert rep.decoder['rejected_crc'] > 10_000
    assert 0.85 < rep.frames_decoded / rep.frames_sent < 0.97
    # The claim: zero commands executed that were not sent.
    assert rep.wrong == 0
    assert rep.steps_exact > 0.85 * rep.steps_sent
    assert rep.steps_exact + rep.holds_reversal + rep.holds_watchdog == rep.steps_executed


@pytest.mark.parametrize(
    'profile',
    [LinkProfile(history=1), LinkProfile(crc='crc32'), LinkProfile(repeat=2)],
)
def test_other_profiles_no_wrong_step_executed(profile):
    rep = run_injection(150_000, HARSH, profile, seed=5)
    assert rep.wrong == 0
    if profile.history:
        # One lost frame is recovered from the next one.
        assert rep.steps_recovered > 0.5 * rep.mcu['gaps']
    if profile.repeat == 2:
        assert rep.mcu['duplicates'] > 0.8 * rep.frames_sent


def test_history_recovers_more_steps_than_the_plain_frame():
    plain = run_injection(100_000, HARSH, LinkProfile(), seed=3)
    hist = run_injection(100_000, HARSH, LinkProfile(history=1), seed=3)
    assert hist.steps_exact > plain.steps_exact


def test_long_outages_trip_the_watchdog_and_nothing_wrong_executes():
    """Bursts of up to 4000 garbage bytes (~6 s of link time at 620 B/s)."""
    noisy = ChannelOptions(ber=1e-4, p_burst=2e-5, burst_max=4000, seed=2)
    rep = run_injection(200_000, noisy, LinkProfile(), McuOptions(watchdog_timeout=0.3))
    assert rep.holds_watchdog > 0 and rep.mcu['watchdog_trips'] == rep.holds_watchdog
    assert rep.wrong == 0


def test_pure_garbage_never_executes_anything():
    """10^6 random bytes (0x00 included) and no frames at all: nothing runs."""
    from glory_radio.mcu import Mcu
    from glory_radio.protocol import StreamDecoder

    garbage = np.random.default_rng(9).integers(0, 256, size=1_000_000, dtype=np.uint8).tobytes()
    dec = StreamDecoder()
    mcu = Mcu()
    frames = dec.feed(garbage)
    executed = [a for i, fr in enumerate(frames) for a in mcu.on_frame(fr, 0.01 * i)]
    # A random segment passes CRC-16 with p = 2^-16 after the length/COBS checks: the few
    # that might are counted here; with this seed there are none.
    assert dec.stats.bytes_in == len(garbage)
    # About 1 in 256 bytes is 0x00: thousands of segments, a few of the frame's length.
    assert dec.stats.length > 3000 and dec.stats.crc + dec.stats.cobs > 0
    assert frames == [] and executed == []
