"""The C receiver (firmware/glory_rx.c) executes exactly what the Python reference executes.

Compiled with the machine's gcc (-std=c99 -Wall -Wextra -Werror -pedantic) and driven
through ctypes with the same noisy byte streams, chunks and receive times as
``StreamDecoder`` + ``Mcu``; skipped when no C compiler is installed.
"""

from __future__ import annotations

import ctypes
from pathlib import Path
import shutil
import subprocess

from glory_radio.channel import ChannelOptions, NoisyChannel
from glory_radio.mcu import Mcu, McuOptions
from glory_radio.protocol import FrameEncoder, LinkProfile, StreamDecoder
from glory_testing.radio_injection import planner_like_codes
import numpy as np
import pytest

pytestmark = pytest.mark.slow

FIRMWARE = Path(__file__).resolve().parents[1] / 'firmware'
REASONS = ('step', 'recovered', 'reversal', 'watchdog')
COUNTERS = (
    'frames_ok rejected_length rejected_cobs rejected_crc rejected_code frames steps '
    'heartbeats duplicates out_of_window gaps lost_frames recovered history_mismatch '
    'refused_reversal watchdog_trips'
).split()


class Applied(ctypes.Structure):
    _fields_ = [
        ('directions', ctypes.c_int8 * 4),
        ('seq', ctypes.c_int16),
        ('reason', ctypes.c_uint8),
    ]


@pytest.fixture(scope='module')
def lib(tmp_path_factory):
    cc = shutil.which('gcc') or shutil.which('cc')
    if cc is None:
        pytest.skip('no C compiler')
    out = tmp_path_factory.mktemp('grx') / 'libglory_rx.so'
    subprocess.run(
        [
            cc,
            '-std=c99',
            '-O2',
            '-Wall',
            '-Wextra',
            '-Werror',
            '-pedantic',
            '-shared',
            '-fPIC',
            str(FIRMWARE / 'glory_rx.c'),
            '-o',
            str(out),
        ],
        check=True,
        capture_output=True,
        text=True,
    )
    so = ctypes.CDLL(str(out))
    so.grx_init.argtypes = [
        ctypes.c_void_p,
        ctypes.c_uint8,
        ctypes.c_uint8,
        ctypes.c_uint8,
        ctypes.c_uint32,
        ctypes.c_uint32,
    ]
    so.grx_feed_buf.argtypes = [
        ctypes.c_void_p,
        ctypes.c_char_p,
        ctypes.c_uint32,
        ctypes.c_uint32,
        ctypes.POINTER(Applied),
        ctypes.c_int,
        ctypes.POINTER(ctypes.c_uint32),
    ]
    so.grx_tick.argtypes = [ctypes.c_void_p, ctypes.c_uint32, ctypes.POINTER(Applied)]
    so.grx_counters.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint32)]
    return so


def run_c(lib, chunks, profile, max_gap, watchdog_us):
    state = ctypes.create_string_buffer(512)
    lib.grx_init(state, profile.history, profile.crc == 'crc32', max_gap, watchdog_us, 0)
    out = (Applied * 64)()
    consumed = ctypes.c_uint32()
    result = []

    def take(n):
        result.extend(
            (tuple(out[i].directions), out[i].seq, REASONS[out[i].reason]) for i in range(n)
        )

    for now_us, data in chunks:
        while data:
            take(lib.grx_feed_buf(state, data, len(data), now_us, out, 64, ctypes.byref(consumed)))
            data = data[consumed.value :]
        take(lib.grx_tick(state, now_us, out))
    counters = (ctypes.c_uint32 * 16)()
    lib.grx_counters(state, counters)
    return result, dict(zip(COUNTERS, counters, strict=True))


def run_py(chunks, profile, max_gap, watchdog_us):
    dec = StreamDecoder(profile)
    # Receive times are whole microseconds and the timeout sits half a microsecond off
    # them, so float rounding cannot decide a comparison differently from C's integers.
    mcu = Mcu(McuOptions(watchdog_timeout=(watchdog_us + 0.5) * 1e-6, max_gap=max_gap))
    result = []
    for now_us, data in chunks:
        now = now_us * 1e-6
        for frame in dec.feed(data):
            result += [(a.directions, a.seq, a.reason) for a in mcu.on_frame(frame, now)]
        result += [(a.directions, a.seq, a.reason) for a in mcu.tick(now)]
    d = dec.stats.as_dict()
    counters = {
        k: d[k]
        for k in ('frames_ok', 'rejected_length', 'rejected_cobs', 'rejected_crc', 'rejected_code')
    }
    counters.update(mcu.stats.as_dict())
    return result, counters


def noisy_chunks(profile, n, channel, seed):
    codes = planner_like_codes(n, seed=seed)
    enc = FrameEncoder(profile)
    rx = NoisyChannel(channel).apply(b''.join(enc.code(int(c)) for c in codes))
    rng = np.random.default_rng(seed)
    cuts = np.cumsum(rng.integers(1, 40, size=len(rx)))
    cuts = [0, *cuts[cuts < len(rx)].tolist(), len(rx)]
    # ~100 frames/s; now and then a pause longer than the watchdog.
    t, chunks = 0, []
    for a, b in zip(cuts, cuts[1:], strict=False):
        t += (b - a) * 1613 + (int(rng.integers(0, 400_000)) if rng.random() < 0.003 else 0)
        chunks.append((t % (1 << 32), rx[a:b]))
    return chunks


@pytest.mark.parametrize(
    'profile',
    [
        LinkProfile(),
        LinkProfile(history=1),
        LinkProfile(crc='crc32'),
        LinkProfile(crc='crc32', history=1),
    ],
)
def test_c_receiver_matches_python_reference(lib, profile):
    channel = ChannelOptions(ber=2e-3, p_drop=2e-3, p_insert=2e-3, p_burst=2e-3, seed=3)
    chunks = noisy_chunks(profile, 40_000, channel, seed=5)
    c_out, c_counters = run_c(lib, chunks, profile, max_gap=32, watchdog_us=300_000)
    py_out, py_counters = run_py(chunks, profile, max_gap=32, watchdog_us=300_000)
    assert c_counters == py_counters
    assert c_out == py_out
    # The run exercised every rule.
    for key in (
        'rejected_length',
        'rejected_cobs',
        'rejected_crc',
        'gaps',
        'watchdog_trips',
        'refused_reversal',
    ):
        assert py_counters[key] > 0, key
    if profile.history:
        assert py_counters['recovered'] > 0


def test_c_receiver_on_pure_noise_and_duplicates(lib):
    rng = np.random.default_rng(1)
    noise = rng.integers(0, 256, size=200_000, dtype=np.uint8).tobytes()
    enc = FrameEncoder(LinkProfile(repeat=2))
    frames = b''.join(enc.step((1, 0, 0, 0)) for _ in range(50))
    chunks = [(1000 * i, noise[i * 1000 : (i + 1) * 1000]) for i in range(200)]
    chunks.append((300_000, frames))
    c_out, c_counters = run_c(lib, chunks, LinkProfile(), 32, 300_000)
    py_out, py_counters = run_py(chunks, LinkProfile(), 32, 300_000)
    assert c_out == py_out and c_counters == py_counters
    # The first copy of the first frame merges with the tail of the noise (lost); every
    # other second copy is a duplicate.
    assert c_counters['duplicates'] == 49
    assert [d for d, _, _ in c_out] == [(1, 0, 0, 0)] * 50
