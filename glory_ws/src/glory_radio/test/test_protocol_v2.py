"""Protocol v2 codec: packing, the documented bytes, the MAC, framing, malformed payloads."""

from __future__ import annotations

import hashlib

from cobs import cobs
from glory_radio.keys import LinkKey
from glory_radio.mcu_v2 import FrameOutcome, McuV2
from glory_radio.nvstore import TxCounter
from glory_radio.protocol import CODE_OF, LinkProfile, encode_steps
from glory_radio.protocol_v2 import (
    MAX_BATCH,
    FrameEncoderV2,
    FrameKind,
    FrameV2Error,
    StreamDecoderV2,
    build_payload,
    counter_time_us,
    mac,
    pack_steps,
    pack_stop,
    parse_payload_v2,
    steps_field_len,
    stop_age,
    unpack_steps,
    unpack_stop,
    wire_len,
)
from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

KEY = LinkKey(bytes.fromhex('000102030405060708090a0b0c0d0e0f'))
codes_st = st.lists(st.integers(0, 80), min_size=0, max_size=MAX_BATCH)


@given(codes_st)
def test_steps_pack_and_unpack_for_every_batch_size(codes):
    data = pack_steps(codes)
    assert len(data) == steps_field_len(len(codes))
    assert unpack_steps(data) == tuple(codes)


def test_field_lengths_five_steps_in_four_bytes():
    assert [steps_field_len(n) for n in range(11)] == [0, 1, 2, 3, 4, 4, 5, 6, 7, 8, 8]


@pytest.mark.parametrize(
    'field',
    [
        bytes([81]),  # a single pad where a step belongs
        bytes([82]),  # out of range for one digit
        (82**2).to_bytes(2, 'little'),
        (82**5).to_bytes(4, 'little'),
        (81 * 82**3 + 81 * 82**4).to_bytes(4, 'little'),  # two pads: not canonical
        (81 + 82).to_bytes(4, 'little'),  # pad inside the group
        bytes(9),
    ],
)
def test_non_canonical_step_fields_are_rejected(field):
    with pytest.raises(FrameV2Error):
        unpack_steps(field)


def test_stop_runs_round_trip_and_limits():
    seq = [40] * 300 + [41] * 3 + [13]
    body = pack_stop(seq, age=7)  # the age byte (7 ticks = 70 ms since its computation) first
    assert body == bytes([7, 40, 255, 40, 45, 41, 3, 13, 1])
    assert unpack_stop(body) == tuple(seq) and stop_age(body) == 7
    assert pack_stop([]) == b'' and unpack_stop(b'') == () and stop_age(b'') == 0  # a clear
    with pytest.raises(ValueError, match='500'):
        pack_stop([40] * 501)
    with pytest.raises(ValueError, match='runs'):
        pack_stop([40, 41] * 5)
    with pytest.raises(ValueError, match='age'):
        pack_stop([40], age=256)
    bad_bodies = (
        bytes([0, 40]),  # half a run
        bytes([40, 1]),  # runs without the age byte
        bytes([0, 81, 1]),  # code 81
        bytes([0, 40, 0]),  # count 0
        bytes([0, 40, 255, 41, 255]),  # 510 steps
        bytes([0] + [40, 1, 41, 1] * 4 + [42, 1]),  # 9 runs
    )
    for bad in bad_bodies:
        with pytest.raises(FrameV2Error):
            unpack_stop(bad)


def test_known_frame_bytes_v2():
    """The worked example of docs/radio_protocol.md section 3: counter = the base station's
    time, 2026-01-01 00:00:00.05 UTC in 10 ms ticks."""
    steps = [(1, 0, -1, 0), (0, 0, 0, 0), (0, 1, 0, 0)]
    codes = [CODE_OF[s] for s in steps]
    assert codes == [32, 40, 43]
    body = pack_steps(codes)
    assert body == (32 + 40 * 82 + 43 * 82**2).to_bytes(3, 'little')
    c = 176_722_560_005
    assert counter_time_us(c) == 1_767_225_600_050_000
    # MAC = BLAKE2s-32 keyed, over version 2, the full 40-bit counter, head, body.
    msg = bytes([2]) + c.to_bytes(5, 'big') + bytes([c & 63]) + body
    tag = hashlib.blake2s(msg, digest_size=4, key=KEY.secret).digest()
    assert mac(KEY, c, c & 63, body) == tag
    short = build_payload(KEY, c, FrameKind.STEPS, False, body)
    assert short == bytes([0x05]) + body + tag
    assert short.hex(' ') == '05 5c 76 04 26 69 c1 7c'
    assert wire_len(FrameKind.STEPS, 3, False) == len(cobs.encode(short)) + 1 == 10
    # A long frame: the counter and the frame sequence (7) follow the head, both in the MAC.
    long = build_payload(KEY, c, FrameKind.STEPS, True, body, fseq=7)
    msg = bytes([2]) + c.to_bytes(5, 'big') + bytes([0x85, 0, 7]) + body
    tag = hashlib.blake2s(msg, digest_size=4, key=KEY.secret).digest()
    assert long == bytes([0x85, 0x29, 0x25, 0x7C, 0x44, 0x05, 0, 7]) + body + tag
    assert long.hex(' ') == '85 29 25 7c 44 05 00 07 5c 76 04 5d bc 53 06'
    assert wire_len(FrameKind.STEPS, 3, True) == len(cobs.encode(long)) + 1 == 17


def test_encoder_frames_decode_in_any_chunking():
    t = {'us': 0}
    counter = TxCounter(None, wall_us=lambda: t['us'])
    enc = FrameEncoderV2(KEY, counter)
    rng = np.random.default_rng(0)
    sent, wire = [], b''
    for k in range(300):
        kind = FrameKind.STOP if k % 7 == 3 else FrameKind.STEPS
        n = int(rng.integers(0, 9 if kind == FrameKind.STOP else 11))
        steps = [tuple(int(x) for x in rng.integers(-1, 2, 4)) for _ in range(n)]
        t['us'] = 30_000 * k  # a frame every 30 ms: 3 ticks apart, short frames reconstruct
        wire += enc.encode(kind, [CODE_OF[s] for s in steps], long=k % 5 == 0)
        sent.append((kind, tuple(CODE_OF[s] for s in steps), k % 5 == 0))
    dec = StreamDecoderV2()
    cuts = np.cumsum(rng.integers(1, 30, size=len(wire)))
    frames, start = [], 0
    for end in [*cuts[cuts < len(wire)].tolist(), len(wire)]:
        frames += dec.feed(wire[start:end])
        start = end
    assert [(f.kind, f.codes, f.long) for f in frames] == sent
    # counters are the send time in 10 ms ticks; fseq counts the frames sent
    assert [f.counter for f in frames if f.long] == [3 * k for k in range(0, 300, 5)]
    assert [f.fseq for f in frames if f.long] == [1 + k for k in range(0, 300, 5)]
    assert dec.stats.rejected == 0


def test_malformed_payloads_are_rejected_by_name():
    good = build_payload(KEY, 70, FrameKind.STEPS, True, pack_steps([1, 2]))
    bad_low = bytes([good[0] ^ 1]) + good[1:]
    with pytest.raises(FrameV2Error, match='format'):
        parse_payload_v2(bad_low)
    with pytest.raises(FrameV2Error, match='length'):
        parse_payload_v2(good[:4])
    with pytest.raises(FrameV2Error, match='length'):
        parse_payload_v2(bytes([0x80]) + bytes(10))  # too short for its counter and fseq
    assert parse_payload_v2(good).counter == 70


@pytest.mark.parametrize(
    ('crc', 'history'), [('crc16', 0), ('crc16', 1), ('crc32', 0), ('crc32', 1)]
)
def test_v1_frames_of_every_profile_are_recognised_and_never_executed(crc, history):
    """v1's segments are 5..8 bytes, three of those lengths inside v2's range: recognised as
    v1 whatever the profile, and never a v2 frame that passes authentication."""
    profile = LinkProfile(crc=crc, history=history)
    wire = encode_steps([(1, 0, 0, 0)] * 20, profile)
    dec = StreamDecoderV2()
    mcu = McuV2(KEY)
    outcomes = [mcu.on_frame(f, 0) for f in dec.feed(wire)]
    assert dec.stats.v1_frames == 20
    assert FrameOutcome.ACCEPTED not in outcomes and mcu.tick(10**6) == []


@settings(max_examples=50)
@given(st.binary(min_size=0, max_size=400))
def test_garbage_never_raises_and_yields_only_wellformed_frames(data):
    dec = StreamDecoderV2()
    for f in dec.feed(data):
        assert f.kind in (FrameKind.STEPS, FrameKind.STOP)
