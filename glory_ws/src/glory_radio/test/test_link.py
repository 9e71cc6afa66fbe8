"""Transmit scheduler with injected time: pacing, overflow policy, heartbeats, port state."""

from __future__ import annotations

import math

from glory_radio.link import OfferOutcome, TxOptions, TxScheduler, stop_age_ticks
from glory_radio.protocol import LinkProfile, StreamDecoder
from glory_radio.protocol_v2 import FrameKind, StreamDecoderV2
from glory_radio.serial_io import Backoff
import pytest


def run(sched: TxScheduler, offers: list[float], until: float, step: float = 1e-4):
    """Drive the scheduler like the node's thread: offer at the given times, poll often."""
    out = []
    times = sorted(offers)
    i = 0
    t = 0.0
    while t < until:
        while i < len(times) and times[i] <= t:
            sched.offer((i % 2, 0, 0, 0), t)
            i += 1
        data, _ = sched.poll(t)
        if data:
            out.append((t, data))
        t += step
    return out


def connected(**kw) -> TxScheduler:
    s = TxScheduler(TxOptions(**kw))
    s.set_connected(True, 0.0)
    return s


def test_sustained_overload_is_paced_to_the_link_budget_and_drops_are_counted():
    """200 steps/s offered for 10 s against 103.3 steps/s carried."""
    s = connected(heartbeat_period=1.0)
    offers = [k / 200.0 for k in range(2000)]
    out = run(s, offers, 10.0)
    st = s.stats
    budget = TxOptions().max_step_rate
    assert budget == pytest.approx(620 / 6)
    # Carried: the budget (one frame per 6/620 s) for 10 s, within a frame plus the burst.
    assert abs(st.steps_sent - budget * 10.0) <= TxOptions().burst_bytes / 6 + 1.5
    # Every offered step is accounted for: sent, dropped (counted) or still queued.
    assert st.steps_sent + st.dropped_overflow + st.dropped_stale + s.queued == 2000
    assert st.dropped_overflow > 900
    # Never ahead of the air by more than burst_bytes: over any prefix of the run,
    # bytes written <= 620 B/s * elapsed + burst_bytes + one frame (+ leading delimiter).
    burst = TxOptions().burst_bytes
    total = 0
    for t, d in out:
        total += len(d)
        assert total <= 620.0 * t + burst + 7
    assert st.bytes_sent <= 620 * 10.0 + burst + 7


def test_at_100_steps_per_second_nothing_is_dropped():
    s = connected(heartbeat_period=1.0)
    out = run(s, [k / 100.0 for k in range(500)], 5.2)
    assert s.stats.steps_sent == 500 and s.stats.dropped == 0
    frames = StreamDecoder().feed(b''.join(d for _, d in out))
    assert [f.directions[0] for f in frames if not f.heartbeat] == [k % 2 for k in range(500)]


def test_queue_is_bounded_and_drops_the_oldest():
    s = connected(queue_depth=3, max_age=10.0)
    for k in range(10):
        s.offer((k % 2, 0, 0, 1), 0.0)
    assert s.queued == 3 and s.stats.dropped_overflow == 7
    data = b''
    t = 0.0
    while s.queued:
        d, wait = s.poll(t)
        data += d or b''
        t += wait if math.isfinite(wait) else 0.01
    got = [f.directions for f in StreamDecoder().feed(data) if not f.heartbeat]
    assert got == [(1, 0, 0, 1), (0, 0, 0, 1), (1, 0, 0, 1)]  # the newest three: k = 7, 8, 9


def test_latest_wins_with_depth_one():
    s = connected(queue_depth=1)
    s.offer((1, 0, 0, 0), 0.0)
    s.offer((0, 1, 0, 0), 0.0)
    data, _ = s.poll(0.0)
    frames = StreamDecoder().feed(data)
    assert [f.directions for f in frames] == [(0, 1, 0, 0)]


def test_stale_steps_are_dropped_not_sent():
    s = connected(max_age=0.05)
    s.offer((1, 0, 0, 0), 0.0)
    data, _ = s.poll(0.2)  # the step waited 0.2 s > max_age
    assert s.stats.dropped_stale == 1 and s.stats.steps_sent == 0
    assert StreamDecoder().feed(data)[0].heartbeat


def test_heartbeats_fill_short_pauses_of_the_planner_and_a_silent_planner_gets_nothing():
    s = connected(heartbeat_period=0.1, command_timeout=0.35)
    assert s.poll(0.0) == (None, math.inf)  # no command yet: nothing on the air
    s.offer((0, 0, 0, 0), 0.0)
    d0, _ = s.poll(0.0)
    assert d0[0] == 0 and s.stats.steps_sent == 1  # leading delimiter after connecting
    assert s.poll(0.05)[0] is None
    for t in (0.1, 0.21, 0.32):  # the planner pauses (shorter than command_timeout)
        assert StreamDecoder().feed(s.poll(t)[0])[0].heartbeat
    assert s.stats.heartbeats_sent == 3 and s.stats.planner_silences == 0
    # command_timeout without a command: the planner is gone, nothing is sent any more
    assert s.poll(0.36) == (None, math.inf)
    assert s.poll(5.0) == (None, math.inf)
    assert s.stats.heartbeats_sent == 3 and s.stats.planner_silences == 1
    # While steps flow, no heartbeats.
    for k in range(50):
        s.offer((0, 0, 0, 0), 6.0 + 0.01 * k)
        s.poll(6.0 + 0.01 * k)
    assert s.stats.heartbeats_sent == 3 and s.stats.steps_sent == 51


@pytest.mark.parametrize(
    'bad', [(2, 0, 0, 0), (0, 0, -3, 0), (0.5, 0, 0, 0), (float('nan'), 0, 0, 0), (0, 0, 0), ()]
)
def test_malformed_steps_are_refused_counted_and_never_sent(bad):
    s = connected()
    assert s.offer(bad, 0.0) == OfferOutcome.REFUSED
    assert s.queued == 0 and s.stats.refused_malformed == 1
    assert s.poll(0.0) == (None, math.inf)  # nothing sent: a refused command is no command


def test_port_down_drops_queue_and_new_steps():
    s = connected()
    s.offer((1, 0, 0, 0), 0.0)
    s.offer((1, 0, 0, 0), 0.0)
    s.set_connected(False, 0.01)
    assert s.queued == 0 and s.stats.dropped_port_down == 2
    assert s.offer((1, 0, 0, 0), 0.02) == OfferOutcome.DROPPED
    assert s.poll(0.03) == (None, math.inf)
    s.set_connected(True, 1.0)
    s.offer((0, 1, 0, 0), 1.0)
    data, _ = s.poll(1.0)
    assert data[0] == 0
    assert [f.directions for f in StreamDecoder().feed(data)] == [(0, 1, 0, 0)]


def test_profile_options_change_the_pacing():
    s = connected(profile=LinkProfile(crc='crc32', history=1), heartbeat_period=1.0)
    run(s, [k / 200.0 for k in range(400)], 2.0)
    assert abs(s.stats.steps_sent - 620 / 9 * 2.0) <= 1.5


@pytest.mark.parametrize(
    'bad',
    [
        {'link_bitrate': 0.0},
        {'link_bitrate': float('inf')},
        {'queue_depth': 0},
        {'max_age': 0.0},
        {'heartbeat_period': -1.0},
        {'bits_per_byte': 7},
    ],
)
def test_bad_tx_options_are_refused(bad):
    with pytest.raises(ValueError, match=next(iter(bad))):
        TxOptions(**bad)


def test_backoff_doubles_and_caps_and_resets():
    b = Backoff(0.5, 3.0)
    assert [b.next_delay() for _ in range(5)] == [0.5, 1.0, 2.0, 3.0, 3.0]
    b.reset()
    assert b.next_delay() == 0.5


def v2_scheduler(**options):
    from glory_radio.framers import V2Framer
    from glory_radio.keys import LinkKey
    from glory_radio.nvstore import TxCounter

    opts = TxOptions(**options)
    s = TxScheduler(opts, 0.0, V2Framer(LinkKey(bytes(16)), TxCounter(None), opts.sync_period))
    s.set_connected(True, 0.0)
    return s


def run_v2(s, rate: float, seconds: float, dt: float = 0.0005):
    """Offer steps at ``rate``; poll every ``dt``; the written chunks with their times."""
    out, k = [], 0
    for i in range(int((seconds + 0.1) / dt)):  # and 0.1 s more: the last batch goes out
        t = i * dt
        while k * (1.0 / rate) <= t and k < rate * seconds:
            s.offer((0, 1, 0, 0), t)
            k += 1
        while (data := s.poll(t)[0]) is not None:
            out.append((t, data))
    return out


def test_v2_batches_steps_at_100_and_200_steps_per_s_within_the_load_target():
    s = v2_scheduler()
    run_v2(s, 100.0, 10.0)
    st = s.stats
    assert st.dropped == 0 and st.steps_sent == 1000
    assert st.steps_sent / st.step_frames_sent == pytest.approx(3.0, abs=0.05)
    assert st.bytes_sent / 10.0 / 620.0 < 0.60  # at most 60 % of the link
    s = v2_scheduler(batch_steps=5)
    run_v2(s, 200.0, 10.0)
    st = s.stats
    assert st.dropped == 0 and st.steps_sent == 2000
    assert st.bytes_sent / 10.0 / 620.0 < 0.75
    assert st.long_frames_sent >= 10  # one per sync_period


def test_v2_a_lone_step_goes_out_after_batch_gap_and_stop_frames_go_between_batches():
    s = v2_scheduler()
    s.offer((1, 0, 0, 0), 0.0)
    assert s.poll(0.001)[0] is not None  # the first frame after connecting: a long heartbeat
    assert s.poll(0.010)[0] is None  # one step waits for two more ...
    assert s.poll(0.016)[0] is not None  # ... or for batch_gap (15 ms) of silence
    assert s.stats.steps_sent == 1
    assert s.set_stop([(0, -1, 0, 0)] * 30, 0.02) == OfferOutcome.QUEUED
    assert s.set_stop([(0, 2, 0, 0)], 0.02) == OfferOutcome.REFUSED
    assert s.set_stop([(0, 0, 0, 0), (1, 0, 0, 0)] * 5, 0.02) == OfferOutcome.REFUSED  # 10 runs
    for k in range(3):
        s.offer((0, 0, 0, 1), 0.03 + 0.001 * k)
    assert s.poll(0.05)[0] is not None and s.stats.step_frames_sent == 2  # the batch first
    assert s.poll(0.09)[0] is not None and s.stats.stop_frames_sent == 1  # then the stop
    # The planner keeps commanding but does not renew it: repeated every stop_period, and
    # cleared once older than stop_timeout, then none.
    sent = []
    for k in range(150):
        t = 0.1 + 0.01 * k
        s.offer((0, 0, 0, 0), t)
        while (data := s.poll(t)[0]) is not None:
            sent += [(t, f) for f in StreamDecoderV2().feed(data) if f.kind == FrameKind.STOP]
    assert [(round(t, 2), len(f.codes)) for t, f in sent] == [(0.59, 30), (1.03, 0)]
    assert s._stop is None and s.stats.stop_clears_sent == 1
    # A new one goes at the next gap, not a stop_period after the last stop frame.
    s.set_stop([(0, -1, 0, 0)] * 20, 1.6)
    s.offer((0, 0, 0, 0), 1.6)
    (first,) = StreamDecoderV2().feed(s.poll(1.6)[0])
    assert first.kind == FrameKind.STOP and len(first.codes) == 20


def test_every_stop_frame_states_the_sequence_s_age_since_its_computation():
    """Issue 24: the robot judges a stop sequence by when it was computed. Computed 0.25 s
    before it reached the bridge, its first frame says 26 ticks (rounded up: never younger),
    its repeat a stop_period later 76; the clear comes stop_timeout after the computation,
    not after the arrival."""
    s = v2_scheduler()
    s.offer((0, 0, 0, 0), 0.0)
    s.poll(0.001)
    s.set_stop([(0, -1, 0, 0)] * 30, 0.302, computed=0.052)
    sent = []
    for k in range(120):
        t = 0.31 + 0.01 * k
        s.offer((0, 0, 0, 0), t)
        while (data := s.poll(t)[0]) is not None:
            sent += [(t, f) for f in StreamDecoderV2().feed(data) if f.kind == FrameKind.STOP]
    got = [(round(t, 2), len(f.codes), f.age) for t, f in sent]
    assert got[0][1:] == (30, 26) and got[1][1:] == (30, 76)
    assert round(got[1][0] - got[0][0], 2) == 0.5  # stop_period
    assert got[-1][1:] == (0, 0) and 1.05 <= got[-1][0] <= 1.1  # cleared: 1 s after 0.052 s
    assert stop_age_ticks(0.0) == 0 and stop_age_ticks(0.0101) == 2 and stop_age_ticks(9) == 255


def test_a_counter_file_that_cannot_be_written_stops_sending_and_reports_error(tmp_path):
    """The review: a failed counter write killed the writer thread while /diagnostics said
    connected. Now nothing is sent (a counter is never used unreserved), counter_error says why
    and the bridge's status is ERROR; once the file can be written again, frames go out."""
    import os

    from glory_common.node import DiagLevel
    from glory_radio import bridge_status
    from glory_radio.framers import V2Framer
    from glory_radio.keys import LinkKey
    from glory_radio.nvstore import TxCounter

    path = tmp_path / 'radio.key.counter'
    blocker = tmp_path / f'.{path.name}.{os.getpid()}.tmp'
    blocker.mkdir()  # the temporary file cannot be created (even as root): the write fails
    t = {'us': 10**15}
    opts = TxOptions()
    framer = V2Framer(LinkKey(bytes(16)), TxCounter(path, wall_us=lambda: t['us']))
    s = TxScheduler(opts, 0.0, framer)
    s.set_connected(True, 0.0)
    s.offer((1, 0, 0, 0), 0.0)
    data, wait = s.poll(0.05)  # the batch is due (batch_gap passed)
    assert data is None and wait > 0 and 'cannot be written' in s.counter_error
    assert s.stats.counter_failures == 1 and not path.exists()
    snap = bridge_status.snapshot(s, 1.0, port_state='open', port_error='', bytes_per_s=0.0)
    level, message = bridge_status.judge(snap, v1=False, bad_before=0)
    assert level == DiagLevel.ERROR and 'nothing is sent' in message
    blocker.rmdir()
    s.offer((1, 0, 0, 0), 0.06)
    data, _ = s.poll(0.1)
    assert data and s.counter_error == '' and int(path.read_text()) > 0


def test_a_v1_link_is_said_unauthenticated_in_every_bridge_status():
    """A silent planner, drops, a port error: none hides that the link is protocol v1 (the
    status said only 'planner silent' before, cold CI ci32); v2's messages are unchanged."""
    from glory_common.node import DiagLevel
    from glory_radio.bridge_status import BridgeSnapshot, judge

    stats = {'dropped': 0, 'refused_malformed': 0}

    def snap(**kw):
        base = dict(
            stats=stats,
            queued=0,
            silent=False,
            silent_for=0.0,
            counter_error='',
            port_state='open',
            port_error='',
            bytes_per_s=0.0,
        )
        return BridgeSnapshot(**{**base, **kw})

    cases = {
        'connected': snap(),
        'planner silent': snap(silent=True, silent_for=0.4),
        'no command yet': snap(silent=True, silent_for=math.inf),
        'dropped': snap(stats={'dropped': 3, 'refused_malformed': 0}),
        'port closed': snap(port_state='closed', port_error='gone'),
    }
    for name, s in cases.items():
        level, message = judge(s, v1=True, bad_before=0)
        assert 'UNAUTHENTICATED link (protocol v1)' in message, (name, message)
        assert level >= DiagLevel.WARN, (name, level)
        level2, message2 = judge(s, v1=False, bad_before=0)
        assert 'UNAUTHENTICATED' not in message2, (name, message2)
    assert judge(cases['connected'], v1=False, bad_before=0) == (
        DiagLevel.OK,
        'connected (authenticated, protocol v2)',
    )
    assert judge(cases['connected'], v1=True, bad_before=0) == (
        DiagLevel.WARN,
        'connected; UNAUTHENTICATED link (protocol v1)',
    )
