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

from glory_radio.channel import ChannelOptions, NoisyChannel
from glory_radio.keys import LinkKey
from glory_radio.mcu_v2 import McuV2, McuV2Options
from glory_radio.nvstore import EepromCounterStore, TxCounter
from glory_radio.protocol_v2 import StreamDecoderV2, mac
from glory_testing.radio_injection_v2 import through_channel, transmit
import numpy as np
import pytest

pytestmark = pytest.mark.slow

FIRMWARE = Path(__file__).resolve().parents[1] / 'firmware'
KEY = LinkKey(bytes.fromhex('c0ffee00112233445566778899aabbcc'))
COUNTERS = (
    'frames_wellformed rejected_length rejected_cobs rejected_format rejected_code frames_ok '
    'mac_fail stale_counter boot_gap unsynced lost_frames counter_jumps steps heartbeats '
    'stop_frames stop_runs stop_steps refused_reversal watchdog_trips playout_overflow '
    'dropped_on_watchdog nv_writes'
).split()


class Applied(ctypes.Structure):
    _fields_ = [
        ('directions', ctypes.c_int8 * 4),
        ('counter', ctypes.c_int64),
        ('index', ctypes.c_int16),
        ('reason', ctypes.c_uint8),
        ('t_us', ctypes.c_uint32),
    ]


def compile_lib(tmp_path_factory, name: str) -> ctypes.CDLL:
    cc = shutil.which('gcc') or shutil.which('cc')
    if cc is None:
        pytest.skip('no C compiler')
    out = tmp_path_factory.mktemp('grx2') / f'lib{name}.so'
    flags = ['-std=c99', '-O2', '-Wall', '-Wextra', '-Werror', '-pedantic', '-shared', '-fPIC']
    subprocess.run(
        [cc, *flags, str(FIRMWARE / f'{name}.c'), '-o', str(out)],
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
        ctypes.c_uint32,
        ctypes.c_uint32,
        ctypes.c_uint32,
        ctypes.c_uint32,
        ctypes.c_uint32,
        ctypes.c_uint16,
        ctypes.c_uint64,
        ctypes.c_void_p,
        ctypes.c_void_p,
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
        ctypes.c_uint32,
        ctypes.c_uint8,
        ctypes.c_char_p,
        ctypes.c_uint8,
        ctypes.c_char_p,
    ]
    so.grx2_counters.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint32)]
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


def new_state(lib, key=KEY, opts=None, nv_floor=0, now_us=0):
    opts = opts or McuV2Options()
    state = ctypes.create_string_buffer(8192)
    lib.grx2_init(
        state,
        key.secret,
        round(opts.watchdog_timeout * 1e6),
        opts.period_us,
        opts.catchup_period_us,
        round(opts.stop_max_age * 1e6),
        opts.counter_reserve,
        opts.playout_depth,
        nv_floor,
        None,
        None,
        now_us,
    )
    return state


def test_the_frame_mac_fast_path_equals_the_python_codec(lib):
    state = new_state(lib)
    rng = np.random.default_rng(1)
    tag = ctypes.create_string_buffer(4)
    for _ in range(500):
        counter = int(rng.integers(0, 1 << 32))
        head = int(rng.integers(0, 256))
        body = rng.bytes(int(rng.integers(0, 17)))
        lib.grx2_mac(state, counter, head, body, len(body), tag)
        assert tag.raw == mac(KEY, counter, head, body)


def run_c(lib, chunks, key=KEY, nv_floor=0, now_us=0):
    state = new_state(lib, key, nv_floor=nv_floor, now_us=now_us)
    out = (Applied * 4096)()
    result = []
    for t, data in chunks:
        for b in data:
            lib.grx2_feed(state, b, t)
        n = lib.grx2_tick(state, t, out, 4096)
        result += [
            (tuple(out[i].directions), out[i].counter, out[i].index, out[i].reason, out[i].t_us)
            for i in range(n)
        ]
    counters = (ctypes.c_uint32 * len(COUNTERS))()
    lib.grx2_counters(state, counters)
    return result, dict(zip(COUNTERS, counters, strict=True))


def run_py(chunks, key=KEY, store=None, now_us=0):
    dec = StreamDecoderV2()
    mcu = McuV2(key, McuV2Options(), store or EepromCounterStore(), now_us)
    result = []
    for t, data in chunks:
        for f in dec.feed(data):
            mcu.on_frame(f, t)
        result += [(a.directions, a.counter, a.index, int(a.reason), a.t_us) for a in mcu.tick(t)]
    d = dec.stats.as_dict()
    counters = {
        'frames_wellformed': d['frames_wellformed'],
        'rejected_length': d['rejected_length'],
        'rejected_cobs': d['rejected_cobs'],
        'rejected_format': d['rejected_format'],
        'rejected_code': d['rejected_code'],
        **mcu.stats.as_dict(),
    }
    return result, counters


def with_idle(chunks, until_us: int, step_us: int = 1000):
    t = chunks[-1][0]
    return chunks + [(t + k * step_us, b'') for k in range(1, (until_us - t) // step_us + 1)]


def test_c_receiver_matches_python_on_a_noisy_stream(lib):
    tx = transmit(KEY, 30_000, seed=5, stop_every=20)
    channel = NoisyChannel(
        ChannelOptions(ber=2e-3, p_drop=2e-3, p_insert=2e-3, p_burst=2e-3, seed=3)
    )
    chunks = through_channel(tx, channel, seed=6)
    # Now and then a pause longer than the watchdog (the link lost), then idle to the end.
    rng = np.random.default_rng(2)
    shift, paused = 0, []
    for t, data in chunks:
        if rng.random() < 0.002:
            shift += int(rng.integers(300_000, 900_000))
        paused.append((t + shift, data))
    chunks = with_idle(paused, paused[-1][0] + 2_000_000, 5000)
    c_out, c_counters = run_c(lib, chunks)
    py_out, py_counters = run_py(chunks)
    assert c_counters == py_counters
    assert c_out == py_out
    for key in (
        'rejected_length',
        'rejected_cobs',
        'mac_fail',
        'watchdog_trips',
        'stop_runs',
        'refused_reversal',
        'lost_frames',
        'unsynced',
        'nv_writes',
        'stop_steps',
    ):
        assert py_counters[key] > 0, key


def test_c_receiver_matches_python_on_forgery_and_replay(lib, tmp_path):
    wrong = LinkKey(bytes(16))
    counter = TxCounter(None)
    mission = transmit(KEY, 5_000, seed=7, counter=counter)
    forged = transmit(wrong, 5_000, seed=8, counter=TxCounter(None, start=10_000))
    rng = np.random.default_rng(3)
    garbage = rng.integers(0, 256, 50_000, dtype=np.uint8).tobytes()
    frames = [mission.wire[a:b] for a, b in mission.frame_spans]
    live = transmit(KEY, 2_000, seed=9, counter=counter)
    live_frames = [live.wire[a:b] for a, b in live.frame_spans]
    stream = frames + [forged.wire[a:b] for a, b in forged.frame_spans]
    stream += [garbage[i : i + 100] for i in range(0, len(garbage), 100)]
    stream += [frames[int(i)] for i in rng.permutation(len(frames))]
    for f in live_frames:
        stream += [f, frames[int(rng.integers(0, len(frames)))]]
    chunks = with_idle(
        [(20_000 * k, f) for k, f in enumerate(stream)], 20_000 * len(stream) + 10**6
    )
    c_out, c_counters = run_c(lib, chunks)
    py_out, py_counters = run_py(chunks)
    assert c_out == py_out and c_counters == py_counters
    assert py_counters['stale_counter'] > 100 and py_counters['mac_fail'] > 1000
    # After a reboot with the EEPROM kept: the same streams, the same outcome in C and Python.
    store = EepromCounterStore()
    run_py(chunks[: len(frames)], store=store)
    floor = store.load()
    later = [(t + 10**8, d) for t, d in chunks]
    c_out, c_counters = run_c(lib, later, nv_floor=floor, now_us=10**8)
    py_out, py_counters = run_py(later, store=EepromCounterStore(cells=store.cells), now_us=10**8)
    assert c_out == py_out and c_counters == py_counters
    assert py_counters['boot_gap'] > 0
