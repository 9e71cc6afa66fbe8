"""The v2 C receiver (firmware/glory_rx2.c): BLAKE2s against the official vectors, and the
receiver executing exactly what the Python reference executes on noisy, forged and replayed
streams. Compiled with the machine's gcc (-std=c99 -Wall -Wextra -Werror -pedantic) and
driven through ctypes; skipped when no C compiler is installed.
"""

from __future__ import annotations

import ctypes
import hashlib
from pathlib import Path
import shutil
import subprocess
import time

from glory_radio.channel import ChannelOptions, NoisyChannel
from glory_radio.keys import LinkKey
from glory_radio.mcu_v2 import McuV2, McuV2Options
from glory_radio.nvstore import EepromCounterStore, TxCounter
from glory_radio.protocol_v2 import FrameEncoderV2, StreamDecoderV2, mac
from glory_radio.robot_clock import ModelRtc
from glory_testing import radio_freshness as fr
from glory_testing.radio_injection_v2 import (
    end_us,
    frames_of,
    on_time,
    through_channel,
    time_counter,
    transmit,
)
import numpy as np
import pytest

pytestmark = pytest.mark.slow

FIRMWARE = Path(__file__).resolve().parents[1] / 'firmware'
SOURCES = ('glory_rx2.c', 'grx2_blake2s.c')
KEY = LinkKey(bytes.fromhex('c0ffee00112233445566778899aabbcc'))
DECODER = 'frames_wellformed rejected_length rejected_cobs rejected_format rejected_code'.split()
MCU = (
    'frames_ok mac_fail stale_counter boot_gap unsynced beyond_top exhausted nv_fail steps '
    'heartbeats stop_frames stop_runs stop_steps refused_reversal watchdog_trips '
    'playout_overflow dropped_on_watchdog dropped_on_probation nv_writes'
).split()
CLOCK = 'stale_time ahead_time no_clock clock_jumps clock_forward_us clock_back_us'.split()
CLOCK += ['rtc_write_fail']
LOSS = 'lost_frames loss_windows loss_trips loss_resets'.split()
COUNTERS = DECODER + MCU + CLOCK + LOSS  # the order of grx2_counters()
U32 = (1 << 32) - 1


class Applied(ctypes.Structure):
    _fields_ = [
        ('directions', ctypes.c_int8 * 4),
        ('counter', ctypes.c_int64),
        ('index', ctypes.c_int16),
        ('reason', ctypes.c_uint8),
        ('t_us', ctypes.c_uint32),
    ]


class Config(ctypes.Structure):
    _fields_ = [
        *[(n, ctypes.c_uint32) for n in ('watchdog_us', 'period_us', 'catchup_us', 'stop_us')],
        ('reserve', ctypes.c_uint32),
        ('playout_depth', ctypes.c_uint16),
        ('max_age_us', ctypes.c_int64),
        ('max_lead_us', ctypes.c_int64),
        ('max_pullback_us', ctypes.c_int64),
        ('drift_ppm', ctypes.c_uint32),
        ('sync_timeout_us', ctypes.c_uint32),
        ('max_loss_permille', ctypes.c_uint32),
        ('loss_window_us', ctypes.c_uint32),
        ('nv_lead', ctypes.c_uint32),  # 0: the reserve (the Python store writes no more)
    ]


NV_WRITE = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_uint64)
CLOCK_READ = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint64))
CLOCK_WRITE = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_uint64)


class Hw(ctypes.Structure):
    _fields_ = [
        ('nv_write', NV_WRITE),
        ('clock_read', CLOCK_READ),
        ('clock_write', CLOCK_WRITE),
        ('ctx', ctypes.c_void_p),
    ]


def compile_lib(tmp_path_factory, name: str, sources=SOURCES, flags=()) -> ctypes.CDLL:
    cc = shutil.which('gcc') or shutil.which('cc')
    if cc is None:
        pytest.skip('no C compiler')
    out = tmp_path_factory.mktemp('grx2') / f'lib{name}.so'
    base = ['-std=c99', '-O2', '-Wall', '-Wextra', '-Werror', '-pedantic', '-shared', '-fPIC']
    subprocess.run(
        [cc, *base, *flags, *(str(FIRMWARE / s) for s in sources), '-o', str(out)],
        check=True,
        capture_output=True,
        text=True,
    )
    return ctypes.CDLL(str(out))


@pytest.fixture(scope='module')
def lib(tmp_path_factory):
    so = compile_lib(tmp_path_factory, 'glory_rx2')
    so.grx2_blake2s.argtypes = [ctypes.c_char_p, ctypes.c_size_t, ctypes.c_char_p]
    so.grx2_blake2s.argtypes += [ctypes.c_size_t, ctypes.c_char_p, ctypes.c_size_t]
    so.grx2_init.argtypes = [
        ctypes.c_void_p,
        ctypes.c_char_p,
        ctypes.POINTER(Config),
        ctypes.c_uint64,
        ctypes.POINTER(Hw),
        ctypes.c_uint32,
    ]
    so.grx2_feed.argtypes = [ctypes.c_void_p, ctypes.c_uint8, ctypes.c_uint32]
    so.grx2_tick.argtypes = [
        ctypes.c_void_p,
        ctypes.c_uint32,
        ctypes.POINTER(Applied),
        ctypes.c_int,
    ]
    so.grx2_mac.argtypes = [
        ctypes.c_void_p,
        ctypes.c_uint64,
        ctypes.c_uint8,
        ctypes.c_char_p,
        ctypes.c_char_p,
        ctypes.c_uint8,
        ctypes.c_char_p,
    ]
    so.grx2_counters.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint64)]
    return so


def c_blake2s(lib, data: bytes, key: bytes = b'', outlen: int = 32) -> bytes:
    out = ctypes.create_string_buffer(outlen)
    assert lib.grx2_blake2s(out, outlen, key, len(key), data, len(data)) == 0
    return out.raw


def selftest_seq(n: int, seed: int) -> bytes:
    """RFC 7693 Appendix E's deterministic input (a Fibonacci generator)."""
    a, b, out = (0xDEAD4BAD * seed) & 0xFFFFFFFF, 1, bytearray()
    for _ in range(n):
        t = (a + b) & 0xFFFFFFFF
        a, b = b, t
        out.append(t >> 24)
    return bytes(out)


def test_blake2s_official_vectors(lib):
    # RFC 7693 Appendix B: BLAKE2s-256("abc").
    assert c_blake2s(lib, b'abc').hex() == (
        '508c5e8c327c14e2e1a72ba34eeb452f37458b209ed63a294d999b4c86675982'
    )
    # RFC 7693 Appendix E: the self-test's grand hash over unkeyed and keyed hashes.
    grand = hashlib.blake2s(digest_size=32)
    ctx = b''
    for outlen in (16, 20, 28, 32):
        for inlen in (0, 3, 64, 65, 255, 1024):
            data = selftest_seq(inlen, inlen)
            ctx += c_blake2s(lib, data, b'', outlen)
            ctx += c_blake2s(lib, data, selftest_seq(outlen, outlen), outlen)
    grand_c = c_blake2s(lib, ctx)
    grand.update(ctx)
    assert grand_c.hex() == ('6a411f08ce25adcdfb02aba641451cec53c598b24f4fc787fbdc88797f4c1dfe')
    # The BLAKE2 reference KAT (blake2s-kat.txt), key 00..1f: inputs '' and 00.
    key = bytes(range(32))
    assert c_blake2s(lib, b'', key).hex() == (
        '48a8997da407876b3d79c0d92325ad3b89cbb754d86ab71aee047ad345fd2c49'
    )
    assert c_blake2s(lib, b'\0', key).hex() == (
        '40d15fee7c328830166ac3f918650f807e7e01e177258cdc0a39b11f598066f1'
    )


def test_blake2s_equals_hashlib_on_random_inputs(lib):
    rng = np.random.default_rng(0)
    for _ in range(300):
        key = rng.bytes(int(rng.integers(0, 33)))
        data = rng.bytes(int(rng.integers(0, 300)))
        n = int(rng.integers(1, 33))
        assert (
            c_blake2s(lib, data, key, n) == hashlib.blake2s(data, digest_size=n, key=key).digest()
        )


def config(opts: McuV2Options) -> Config:
    return Config(
        opts.us('watchdog_timeout'),
        opts.period_us,
        opts.catchup_period_us,
        opts.us('stop_max_age'),
        opts.counter_reserve,
        opts.playout_depth,
        opts.us('max_frame_age'),
        opts.us('max_clock_lead'),
        opts.us('max_clock_pullback'),
        opts.clock_drift_ppm,
        opts.us('sync_timeout'),
        round(opts.max_loss * 1000),
        opts.us('loss_window'),
        0,
    )


class CReceiver:
    """The C receiver with its hardware interface on Python models: the EEPROM
    (``EepromCounterStore``: the same as the Python receiver's) and an RTC whose world is the
    receive time (``ModelRtc``), its step clock the receive time mod 2^32 (it wraps)."""

    def __init__(self, lib, key=KEY, opts=None, store=None, now_us=0, rtc=None, hw=True):
        self.lib = lib
        self.store = store if store is not None else EepromCounterStore()
        self.rtc = rtc if rtc is not None else ModelRtc(now_us)
        self._own_world = rtc is None
        self.state = ctypes.create_string_buffer(16384)
        self.out = (Applied * 4096)()
        self._hw = Hw(
            NV_WRITE(lambda ctx, v: 0 if self.store.write(v) else 1),
            CLOCK_READ(self._read),
            CLOCK_WRITE(lambda ctx, v: 0 if self.rtc.write_us(v) else 1),
            None,
        )
        self.init_status = lib.grx2_init(
            self.state,
            key.secret,
            ctypes.byref(config(opts or McuV2Options())),
            self.store.load(),
            ctypes.byref(self._hw) if hw else None,
            now_us & U32,
        )

    def _read(self, ctx, out) -> int:
        t = self.rtc.read_us()
        if t is None:
            return 1
        out[0] = t
        return 0

    def run(self, chunks) -> list:
        result = []
        for t, data in chunks:
            if self._own_world:
                self.rtc.world_us = t
            for b in data:
                self.lib.grx2_feed(self.state, b, t & U32)
            n = self.lib.grx2_tick(self.state, t & U32, self.out, 4096)
            result += [
                (tuple(a.directions), a.counter, a.index, a.reason, a.t_us) for a in self.out[:n]
            ]
        return result

    def counters(self) -> dict[str, int]:
        c = (ctypes.c_uint64 * len(COUNTERS))()
        self.lib.grx2_counters(self.state, c)
        return dict(zip(COUNTERS, c, strict=True))


def run_c(lib, chunks, key=KEY, store=None, now_us=0, opts=None):
    rx = CReceiver(lib, key, opts, store, now_us)
    return rx.run(chunks), rx.counters()


def run_py(chunks, key=KEY, store=None, now_us=0, opts=None):
    dec = StreamDecoderV2()
    mcu = McuV2(key, opts or McuV2Options(), store or EepromCounterStore(), now_us)
    result = []
    for t, data in chunks:
        for f in dec.feed(data):
            mcu.on_frame(f, t)
        result += [
            (a.directions, a.counter, a.index, int(a.reason), a.t_us & U32) for a in mcu.tick(t)
        ]
    d = dec.stats.as_dict()
    values = {**d, **mcu.stats.as_dict(), **mcu.clock.stats.__dict__, **mcu.loss.stats.__dict__}
    return result, {k: values[k] for k in COUNTERS}


def with_idle(chunks, until_us: int, step_us: int = 1000):
    t = chunks[-1][0]
    return chunks + [(t + k * step_us, b'') for k in range(1, (until_us - t) // step_us + 1)]


def test_the_frame_mac_fast_path_equals_the_python_codec(lib):
    rx = CReceiver(lib)
    rng = np.random.default_rng(1)
    tag = ctypes.create_string_buffer(4)
    for k in range(500):
        counter = int(rng.integers(0, 1 << 40))
        head = int(rng.integers(0, 256))
        body = rng.bytes(int(rng.integers(0, 17)))
        fseq = int(rng.integers(0, 1 << 16)) if k % 2 else None
        raw = None if fseq is None else fseq.to_bytes(2, 'big')
        lib.grx2_mac(rx.state, counter, head, raw, body, len(body), tag)
        assert tag.raw == mac(KEY, counter, head, body, fseq)


def assert_same(lib, chunks, cells=None, **kw):
    """C and Python execute exactly the same steps with the same counters (each on its own
    copy of the EEPROM ``cells``); the Python results."""

    def store():
        return EepromCounterStore(cells=[list(c) for c in cells]) if cells else None

    c_out, c_counters = run_c(lib, chunks, store=store(), **kw)
    py_out, py_counters = run_py(chunks, store=store(), **kw)
    assert c_counters == py_counters
    assert c_out == py_out
    return py_out, py_counters


def test_c_receiver_matches_python_on_a_noisy_stream(lib):
    # Now and then a pause longer than the watchdog (the bridge paused), the step clock
    # crossing its 32-bit wrap in C (the stream starts 5 s before it).
    rng = np.random.default_rng(2)
    pauses = {int(k): int(rng.integers(300_000, 900_000)) for k in rng.integers(0, 30_000, 60)}
    t0 = (1 << 32) - 5_000_000 + (1 << 44)
    tx = transmit(KEY, 30_000, seed=5, stop_every=20, t0_us=t0, pauses=pauses)
    channel = NoisyChannel(
        ChannelOptions(ber=2e-3, p_drop=2e-3, p_insert=2e-3, p_burst=2e-3, seed=3)
    )
    chunks = through_channel(tx, channel, seed=6)
    chunks = with_idle(chunks, chunks[-1][0] + 2_000_000, 5000)
    _, counters = assert_same(lib, chunks, now_us=t0)
    for key in (
        'rejected_length',
        'rejected_cobs',
        'mac_fail',
        'watchdog_trips',
        'stop_runs',
        'refused_reversal',
        'lost_frames',
        'loss_windows',
        'unsynced',
        'nv_writes',
        'stop_steps',
        'clock_back_us',
    ):
        assert counters[key] > 0, key


def test_c_receiver_matches_python_on_forgery_and_replay(lib, tmp_path):
    wrong = LinkKey(bytes(16))
    counter, clock = time_counter(None)
    mission = transmit(KEY, 5_000, seed=7, counter=counter, clock=clock)
    forged = transmit(wrong, 5_000, seed=8, t0_us=end_us(mission))
    rng = np.random.default_rng(3)
    garbage = rng.integers(0, 256, 50_000, dtype=np.uint8).tobytes()
    frames = frames_of(mission)
    t = end_us(forged) + 10**6
    live = transmit(KEY, 2_000, seed=9, counter=counter, clock=clock, t0_us=t)
    chunks = on_time(mission) + on_time(forged)
    chunks += [(t + 10 * i, garbage[i : i + 100]) for i in range(0, len(garbage), 100)]
    chunks += [(t + 10 * k, frames[int(i)]) for k, i in enumerate(rng.permutation(len(frames)))]
    chunks.sort(key=lambda c: c[0])
    for tl, f in on_time(live):
        chunks += [(tl, f), (tl, frames[int(rng.integers(0, len(frames)))])]
    chunks = with_idle(chunks, chunks[-1][0] + 10**6)
    _, counters = assert_same(lib, chunks)
    assert counters['stale_counter'] > 100 and counters['mac_fail'] > 1000
    # After a reboot with the EEPROM kept: the same streams, the same outcome in C and Python.
    store = EepromCounterStore()
    run_py(on_time(mission), store=store)
    later = [(tc + 10**8, d) for tc, d in chunks]
    c_out, c_counters = run_c(
        lib, later, store=EepromCounterStore(cells=[list(c) for c in store.cells]), now_us=10**8
    )
    py_out, py_counters = run_py(later, store=EepromCounterStore(cells=store.cells), now_us=10**8)
    assert c_out == py_out and c_counters == py_counters
    assert py_counters['stale_time'] > 0  # 10^8 us later: the replayed long frames are old


SCENARIOS = {
    'recorded at power-up': lambda tmp: fr.recorded_while_off(KEY),
    'held 1 s': lambda tmp: fr.held_back(KEY, fr.S),
    'held 4 s': lambda tmp: fr.held_back(KEY, 4 * fr.S),
    'held 1 h': lambda tmp: fr.held_back(KEY, 3600 * fr.S),
    'held stop frame 2 s': lambda tmp: fr.held_stop_frame(KEY, 2 * fr.S),
    'held stop frame 0.4 s': lambda tmp: fr.held_stop_frame(KEY, 400_000),
    'stop sequence 0.6 s old': lambda tmp: fr.aged_stop_sequence(KEY, 60),
    'stop sequence 1.1 s old': lambda tmp: fr.aged_stop_sequence(KEY, 110),
    'restart, +5 s': lambda tmp: fr.restart_and_clock_step(KEY, tmp / 'ctr', 5 * fr.S),
    'restart, -5 s': lambda tmp: fr.restart_and_clock_step(KEY, tmp / 'ctr', -5 * fr.S),
    'jammed 1 in 2': lambda tmp: fr.selectively_jammed(KEY, 2),
}


@pytest.mark.parametrize('name', SCENARIOS)
def test_c_receiver_on_the_freshness_scenarios(lib, tmp_path, name):
    """The cases of test_freshness.py on the C receiver: the same verdicts, and exactly the
    Python reference's steps (the C step clock wraps in every one: they start in 2026)."""
    sc = SCENARIOS[name](tmp_path)
    out, counters = assert_same(lib, sc.chunks, now_us=sc.power_up_us)
    moving = [a for a in out if a[3] == 0]
    assert [a for a in moving if a[1] in sc.held] == []
    if ('held' in name or 'recorded' in name) and '0.4' not in name:
        assert counters['stale_time'] >= 1  # refused for its time
    if '0.4' in name:  # within max_frame_age: accepted, and run on the watchdog once
        assert counters['stale_time'] == 0 and counters['stop_runs'] == 2
    if name.startswith('restart'):
        assert counters['stale_time'] == counters['ahead_time'] == 0
        assert counters['clock_jumps'] == (2 if '+' in name else 1)
    if name.startswith('jammed'):
        assert counters['loss_trips'] >= 1
    if name.startswith('stop sequence'):  # judged by when it was computed (issue 24)
        assert counters['stale_time'] == 0 and counters['watchdog_trips'] == 1
        assert counters['stop_runs'] == (1 if '0.6' in name else 0)
    assert len([a for a in moving if a[1] in sc.live]) > 50


def test_a_stale_stop_sequence_never_becomes_fresh_across_the_step_clock_wrap(lib):
    """The review's case: a stale, never-cleared stop sequence made fresh again by the 32-bit
    clock's wrap (71.6 min). Heartbeats keep the link up for 72 minutes; then steps and a
    silence: no sequence runs, in C as in Python."""
    t = {'us': 10**15}
    enc = FrameEncoderV2(KEY, TxCounter(None, wall_us=lambda: t['us']))
    chunks = [(t['us'], enc.stop([(1, 0, 0, 0)] * 2, long=True))]
    for k in range(200):  # 2 s of steps: the sequence goes stale
        t['us'] += 10_000
        chunks.append((t['us'], enc.steps([(0, 0, 0, 0)], long=k % 90 == 0)))
    for k in range(72 * 600):  # 72 minutes of heartbeats, a long one every second
        t['us'] += 100_000
        chunks.append((t['us'], enc.steps([], long=k % 10 == 0)))
    for _ in range(30):
        t['us'] += 10_000
        chunks.append((t['us'], enc.steps([(0, 0, 0, 0)], long=True)))
    chunks = with_idle(chunks, t['us'] + 10**6)
    out, counters = assert_same(lib, chunks, now_us=10**15)
    assert counters['stop_runs'] == 0 and counters['watchdog_trips'] == 1
    assert not [a for a in out if a[3] == 4]


def test_c_receiver_at_the_counter_top_and_the_eeprom_edges(lib):
    # A floor in the top window: exhausted, everything refused, in C as in Python.
    top = (1 << 40) - 1000
    store = EepromCounterStore()
    assert store.write(top)
    t = {'us': 10**15}
    enc = FrameEncoderV2(KEY, TxCounter(None, wall_us=lambda: t['us']))
    chunks = [(t['us'] + 1000, enc.steps([(1, 0, 0, 0)], long=True))]
    chunks = with_idle(chunks, t['us'] + 10**6)
    out, counters = assert_same(lib, chunks, cells=store.cells, now_us=10**15)
    assert out == [] and counters['exhausted'] == 1
    # A store that fails its write: the frame is refused (no accept without the reservation).
    failing = EepromCounterStore()
    failing.write = lambda value: False
    rx = CReceiver(lib, store=failing, now_us=10**15)
    assert rx.run(chunks) == [] and rx.counters()['nv_fail'] == 1
    # Without a hardware interface the receiver refuses to start and accepts nothing.
    rx = CReceiver(lib, now_us=10**15, hw=False)
    assert rx.init_status == -1 and rx.run(chunks) == []


@pytest.mark.slow
def test_fuzz_under_asan_and_ubsan_for_20_s():
    """bench/fuzz_radio.py's loop for 20 s: no sanitizer report, no invariant violated."""
    from glory_testing import radio_fuzz

    try:
        r = radio_fuzz.run(20.0, seed=int(time.time()) % 1000)
    except (FileNotFoundError, subprocess.CalledProcessError) as err:
        pytest.skip(f'no C compiler with AddressSanitizer/UBSan here: {err}')
    assert r.returncode == 0 and r.violations == 0, r.stderr
    assert 'runtime error' not in r.stderr and 'AddressSanitizer' not in r.stderr, r.stderr
    assert r.iterations > 100 and r.frames_ok > 100 and r.steps > 100


def test_ticking_only_when_grx2_idle_us_says_so_executes_the_same(lib):
    """grx2_idle_us (McuV2.next_event_us in C): a caller that skips its 1 ms ticks while the
    receiver has nothing to do (the AVR firmware) executes exactly what one ticking every
    millisecond executes, on a noisy stream with pauses and stop sequences."""
    lib.grx2_idle_us.argtypes = [ctypes.c_void_p, ctypes.c_uint32]
    lib.grx2_idle_us.restype = ctypes.c_uint32
    t0 = 10**15
    rng = np.random.default_rng(4)
    pauses = {int(k): int(rng.integers(300_000, 900_000)) for k in rng.integers(0, 600, 6)}
    tx = transmit(KEY, 600, seed=3, stop_every=20, t0_us=t0, pauses=pauses)
    channel = NoisyChannel(ChannelOptions(ber=1e-3, p_drop=1e-3, seed=8))
    chunks = through_channel(tx, channel, seed=9)
    outs = []
    for skip in (False, True):
        rx = CReceiver(lib, now_us=t0)
        out, i, fed, due = [], 0, True, t0
        for t in range(t0 + 1000, chunks[-1][0] + 2_000_000, 1000):
            while i < len(chunks) and chunks[i][0] < t:
                rx.rtc.world_us = chunks[i][0]
                for b in chunks[i][1]:
                    lib.grx2_feed(rx.state, b, chunks[i][0] & U32)
                fed = True
                i += 1
            rx.rtc.world_us = t
            if skip and not fed and t < due:
                continue
            n = lib.grx2_tick(rx.state, t & U32, rx.out, 4096)
            out += [(tuple(a.directions), a.counter, a.index, a.t_us) for a in rx.out[:n]]
            due, fed = t + lib.grx2_idle_us(rx.state, t & U32), False
        outs.append((out, rx.counters()))
    assert outs[0] == outs[1] and len(outs[0][0]) > 1000
    assert outs[0][1]['watchdog_trips'] >= 3 and outs[0][1]['stop_runs'] >= 1
