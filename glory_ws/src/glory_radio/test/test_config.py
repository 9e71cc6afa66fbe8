"""The shipped params files agree with the nodes' parameter tables and the cores' defaults."""

from __future__ import annotations

from pathlib import Path

from glory_common.params import dataclass_disagreements, table_disagreements
from glory_radio import mcu_emulator_node, radio_bridge_node
from glory_radio.link import TxOptions
from glory_radio.mcu_v2 import McuV2Options
import pytest

CONFIG = Path(__file__).resolve().parents[1] / 'config'


@pytest.mark.parametrize(
    ('file', 'node', 'params', 'core'),
    [
        ('radio_bridge.yaml', 'radio_bridge', radio_bridge_node.PARAMS, TxOptions),
        ('mcu_emulator.yaml', 'mcu_emulator', mcu_emulator_node.PARAMS, McuV2Options),
    ],
)
def test_params_file_and_core_agree_with_the_table(file, node, params, core):
    assert table_disagreements(params, CONFIG / file, node) == []
    assert dataclass_disagreements(params, core) == []


def test_both_ends_share_the_protocol_rows_and_the_heartbeat_beats_the_watchdog():
    b = {p.name: p for p in radio_bridge_node.PARAMS}
    e = {p.name: p for p in mcu_emulator_node.PARAMS}
    for name in ('protocol', 'key_file', 'create_key', 'crc', 'history'):
        assert b[name] == e[name], name
    assert 2 * b['heartbeat_period'].default <= e['watchdog_timeout'].default
    # The stop sequence is renewed well within the age the receiver accepts.
    assert 2 * b['stop_period'].default <= e['stop_max_age'].default


@pytest.mark.parametrize('table', [radio_bridge_node.PARAMS, mcu_emulator_node.PARAMS])
def test_every_number_has_a_range_and_periods_cannot_be_zero(table):
    from glory_common.params import ParamError, validate

    for p in table:
        if p.kind in ('int', 'float'):
            assert p.min is not None and p.max is not None, p.name
    for p in table:
        if p.name.endswith('period') or p.name in ('watchdog_timeout', 'step_rate'):
            with pytest.raises(ParamError, match=p.name):
                validate(p, 0)
