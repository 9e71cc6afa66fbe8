"""Codec tests: layout, CRC against an independent implementation, stream decoding."""

from __future__ import annotations

import itertools

import crc
from glory_radio.protocol import (
    HEARTBEAT_CODE,
    HOLD_CODE,
    PROTOCOL_VERSION,
    Frame,
    FrameEncoder,
    FrameError,
    LinkProfile,
    StreamDecoder,
    build_payload,
    encode_frame,
    pack_status,
    parse_payload,
    unpack_status,
)
from hypothesis import given, settings
from hypothesis import strategies as st
import pytest

PROFILES = [
    LinkProfile(),
    LinkProfile(history=1),
    LinkProfile(crc='crc32'),
    LinkProfile(crc='crc32', history=1),
]
direction = st.sampled_from((-1, 0, 1))
status = st.tuples(direction, direction, direction, direction)


def test_status_packing_covers_0_to_80_one_to_one():
    all_statuses = list(itertools.product((-1, 0, 1), repeat=4))
    codes = [pack_status(s) for s in all_statuses]
    assert sorted(codes) == list(range(81))
    assert all(unpack_status(pack_status(s)) == s for s in all_statuses)
    assert pack_status((0, 0, 0, 0)) == HOLD_CODE == 40
    assert pack_status((-1, -1, -1, -1)) == 0 and pack_status((1, 1, 1, 1)) == 80
    # Spoke 1 is the least significant trit.
    assert pack_status((1, 0, 0, 0)) == 41 and pack_status((0, 0, 0, 1)) == 67


@pytest.mark.parametrize(
    'bad', [(2, 0, 0, 0), (0, 0, 0, -2), (0.5, 0, 0, 0), (float('nan'), 0, 0, 0), (0, 0, 0)]
)
def test_bad_directions_are_refused_with_the_spoke_named(bad):
    with pytest.raises(ValueError, match='spoke|4 motor'):
        pack_status(bad)


@pytest.mark.parametrize('code', [-1, 81, 255])
def test_unpack_refuses_codes_outside_0_80(code):
    with pytest.raises(ValueError):
        unpack_status(code)


def test_known_frame_bytes_v1():
    """The documented example frame (docs/radio_protocol.md), byte for byte."""
    wire = encode_frame(Frame(5, (pack_status((1, 0, -1, 0)),)), LinkProfile())
    # payload 05 20 crc16(01 05 20); COBS; delimiter
    c = crc.Calculator(crc.Crc16.IBM_3740).checksum(bytes([PROTOCOL_VERSION, 5, 0x20]))
    assert wire == bytes([0x05, 0x05, 0x20, c >> 8, c & 0xFF, 0x00])
    assert wire.hex(' ') == '05 05 20 20 3b 00'
    assert LinkProfile().wire_len == len(wire) == 6


@pytest.mark.parametrize('profile', PROFILES)
@given(seq=st.integers(0, 255), codes=st.lists(st.integers(0, 81), min_size=2, max_size=2))
@settings(max_examples=200, deadline=None)
def test_crc_matches_independent_crc_package(profile, seq, codes):
    codes = tuple(HEARTBEAT_CODE if c == 81 else c for c in codes)[: 1 + profile.history]
    payload = build_payload(Frame(seq, codes), profile)
    body = payload[: 2 + profile.history]
    config = crc.Crc16.IBM_3740 if profile.crc == 'crc16' else crc.Crc32.CRC32
    expected = crc.Calculator(config).checksum(bytes([PROTOCOL_VERSION]) + body)
    width = 2 if profile.crc == 'crc16' else 4
    assert payload[len(body) :] == expected.to_bytes(width, 'big')
    assert len(payload) == profile.payload_len
    assert parse_payload(payload, profile) == Frame(seq, codes)


def test_budget_figures_at_6200_bit_s():
    rates = {(p.crc, p.history): round(p.max_rate(6200, 10), 1) for p in PROFILES}
    assert rates == {
        ('crc16', 0): 103.3,
        ('crc16', 1): 88.6,
        ('crc32', 0): 77.5,
        ('crc32', 1): 68.9,
    }
    assert round(LinkProfile(repeat=2).max_rate(), 1) == 51.7
    # The paper's 100 steps/s fits only the default profile.
    assert LinkProfile().max_rate() >= 100 > LinkProfile(history=1).max_rate()


@pytest.mark.parametrize(
    ('profile', 'kwargs'),
    [({'crc': 'md5'}, 'crc'), ({'history': 2}, 'history'), ({'repeat': 0}, 'repeat')],
)
def test_bad_profile_options_are_named(profile, kwargs):
    with pytest.raises(ValueError, match=kwargs):
        LinkProfile(**profile)


def test_parse_rejects_each_malformation_by_name():
    p = LinkProfile()
    good = build_payload(Frame(1, (40,)), p)
    with pytest.raises(FrameError) as e:
        parse_payload(good[:-1], p)
    assert e.value.reason == 'length'
    with pytest.raises(FrameError) as e:
        parse_payload(good[:-1] + bytes([good[-1] ^ 1]), p)
    assert e.value.reason == 'crc'
    # A CRC-valid frame with a status code that is not 0..80 or the heartbeat.
    body = bytes([1, 99])
    from glory_radio.protocol import crc_bytes

    with pytest.raises(FrameError) as e:
        parse_payload(body + crc_bytes(p, body), p)
    assert e.value.reason == 'code'
    # Another protocol version's CRC seed: every frame fails CRC.
    other = crc.Calculator(crc.Crc16.IBM_3740).checksum(bytes([PROTOCOL_VERSION + 1, 1, 40]))
    with pytest.raises(FrameError) as e:
        parse_payload(bytes([1, 40]) + other.to_bytes(2, 'big'), p)
    assert e.value.reason == 'crc'


@pytest.mark.parametrize('profile', PROFILES)
@given(
    steps=st.lists(st.one_of(status, st.none()), min_size=1, max_size=60),
    cuts=st.lists(st.integers(0, 600), max_size=20),
)
@settings(max_examples=100, deadline=None)
def test_stream_round_trip_with_arbitrary_chunking(profile, steps, cuts):
    enc = FrameEncoder(profile, start_seq=250)
    wire = b''.join(enc.heartbeat() if s is None else enc.step(s) for s in steps)
    dec = StreamDecoder(profile)
    frames = []
    bounds = sorted({c for c in cuts if c < len(wire)} | {0, len(wire)})
    for a, b in itertools.pairwise(bounds):
        frames += dec.feed(wire[a:b])
    got = [f for f in frames]
    # repeat copies decode as duplicate frames: one per copy.
    assert len(got) == len(steps) * profile.repeat
    assert [f.directions for f in got] == [s for s in steps]
    assert [f.seq for f in got] == [(250 + i) % 256 for i in range(len(steps))]
    if profile.history:
        prev = [HEARTBEAT_CODE] + [HEARTBEAT_CODE if s is None else pack_status(s) for s in steps]
        assert [f.codes[1] for f in got] == prev[:-1]
    assert dec.stats.rejected == 0


@given(
    garbage=st.binary(min_size=1, max_size=80),
    steps=st.lists(status, min_size=3, max_size=6),
)
@settings(max_examples=300, deadline=None)
def test_resync_within_one_frame_after_garbage(garbage, steps):
    """Garbage between two frames costs at most the one frame right after it."""
    p = LinkProfile()
    enc = FrameEncoder(p)
    first = enc.step((0, 0, 0, 0))
    rest = [enc.step(s) for s in steps]
    dec = StreamDecoder(p)
    frames = dec.feed(first + garbage + b''.join(rest))
    genuine = [f for f in frames if f.seq in range(len(steps) + 1)]
    seqs = [f.seq for f in genuine]
    assert seqs[0] == 0
    # Everything from the second frame after the garbage is decoded, in order.
    assert seqs[-(len(steps) - 1) :] == list(range(2, len(steps) + 1))
    # The frame right after the garbage survives exactly when the garbage ended in 0x00.
    assert (1 in seqs) == garbage.endswith(b'\x00')


def test_every_1_and_2_bit_error_in_a_stream_is_caught():
    """Exhaustive: flip 1 or 2 bits anywhere in 3 frames; no decoded frame is ever wrong."""
    for profile in (LinkProfile(), LinkProfile(history=1)):
        enc = FrameEncoder(profile)
        wire = enc.step((1, 0, -1, 0)) + enc.step((0, 1, 0, -1)) + enc.heartbeat()
        originals = set(StreamDecoder(profile).feed(wire))
        nbits = 8 * len(wire)
        for flips in itertools.chain(
            ((i,) for i in range(nbits)), itertools.combinations(range(nbits), 2)
        ):
            buf = bytearray(wire)
            for b in flips:
                buf[b // 8] ^= 1 << (b % 8)
            for f in StreamDecoder(profile).feed(bytes(buf)):
                assert f in originals, (flips, f)


def test_oversized_segments_are_rejected_without_buffering_them():
    dec = StreamDecoder()
    frames = dec.feed(b'\x01' * 10_000)
    assert frames == [] and len(dec._segments._buf) <= LinkProfile().encoded_len
    frames = dec.feed(b'\x00' + FrameEncoder().step((0, 0, 0, 1)))
    assert [f.directions for f in frames] == [(0, 0, 0, 1)]
    assert dec.stats.length == 1


def test_encoder_refuses_bad_steps_without_consuming_a_seq():
    enc = FrameEncoder()
    with pytest.raises(ValueError):
        enc.step((0, 3, 0, 0))
    assert enc.seq == 0
    with pytest.raises(ValueError):
        enc.code(81)
    assert StreamDecoder().feed(enc.step((1, 1, 1, 1)))[0].seq == 0
