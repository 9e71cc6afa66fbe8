"""The stop-sequence limits have one home, glory_msgs/StopSequence: the radio codec (and the
planner's run builder, stop_runs.py) take its constants, and the C receiver's defines equal
them."""

from __future__ import annotations

from pathlib import Path
import re

from glory_msgs.msg import StopSequence
from glory_radio import protocol_v2
import pytest

FIRMWARE = Path(__file__).resolve().parents[1] / 'firmware'


def _defines(header: Path) -> dict[str, int]:
    out = {}
    for m in re.finditer(r'^#define\s+(\w+)\s+(\d+)u?\b', header.read_text(), re.M):
        out[m.group(1)] = int(m.group(2))
    return out


def test_the_firmware_defines_equal_the_message_constants():
    d = _defines(FIRMWARE / 'glory_rx2.h')
    assert d['GRX2_MAX_STOP_STEPS'] == StopSequence.MAX_STEPS
    assert d['GRX2_MAX_RUNS'] == StopSequence.MAX_RUNS
    # a run's count is one byte on the wire and in the firmware
    assert StopSequence.MAX_RUN_LENGTH == 255


def test_the_codec_refuses_past_the_message_constants():
    n, runs, run = StopSequence.MAX_STEPS, StopSequence.MAX_RUNS, StopSequence.MAX_RUN_LENGTH
    body = protocol_v2.pack_stop([3] * (run + 1))
    assert len(body) == 5  # the age, two runs: a run never exceeds MAX_RUN_LENGTH
    assert protocol_v2.unpack_stop(body) == (3,) * (run + 1)
    alternating = [3, 4] * (runs // 2)
    assert len(protocol_v2.pack_stop(alternating)) == 1 + 2 * runs
    with pytest.raises(ValueError, match='runs'):
        protocol_v2.pack_stop([*alternating, 3])
    protocol_v2.pack_stop([3] * n)
    with pytest.raises(ValueError, match='steps'):
        protocol_v2.pack_stop([3] * (n + 1))
