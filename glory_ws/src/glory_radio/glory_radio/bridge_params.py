"""The radio bridge node's parameter table (``radio_bridge_node.py --help`` prints it).

The rows: the serial port and its UART rate, the commander (one publisher of the motor
commands, issue 24), the protocol (``node_util.PROTOCOL_PARAMS``), the v2 frame counter's file,
reservation and clock (docs/radio_protocol.md, "Freshness"), the link profile, v1's repeats,
the transmit scheduler's options (``link.TxOptions``) and the port's reconnect rows.
"""

from __future__ import annotations

from glory_common.params import Param, params_of

from glory_radio.link import TxOptions
from glory_radio.node_util import PORT_PARAMS, PROFILE_PARAMS, PROTOCOL_PARAMS

PARAMS: list[Param] = [
    Param('port', '/dev/ttyUSB0', 'serial device of the radio, or a pyserial URL (socket://)'),
    Param(
        'commander',
        '',
        "the node whose motor commands are sent ('' = the first publisher matched alone; "
        'relative names are in this namespace); while another publishes too, nothing is sent '
        '(the robot stops on its watchdog) and /diagnostics say ERROR',
    ),
    Param(
        'baud',
        9600,
        'UART baud rate between this computer and the radio module',
        unit='bit/s',
        min=50,
        max=4_000_000,
    ),
    *PROTOCOL_PARAMS,
    Param(
        'counter_file',
        '',
        "v2: the frame counter's file ('': key_file + '.counter'); keep it with the key",
    ),
    Param(
        'counter_reserve',
        200,
        "v2: counter ticks (10 ms) reserved per counter_file write; a restarted bridge's "
        "frames lead the robot's clock by at most this (keep it below the robot's "
        'max_clock_lead)',
        unit='ticks',
        min=1,
        max=1 << 16,
    ),
    Param(
        'frame_clock',
        'system',
        "v2: the time the frame counters carry: 'system' (this computer's clock: the radio and "
        "the robot's RTC are real time, in simulation too) or 'ros' (the node clock: /clock "
        'with use_sim_time; for tests of clock steps)',
        choices=('system', 'ros'),
    ),
    *PROFILE_PARAMS,
    Param(
        'repeat',
        1,
        'v1: send every frame this many times; the receiver drops the copies',
        min=1,
        max=3,
    ),
    *params_of(TxOptions),
    Param('write_timeout', 0.5, 'serial write timeout', unit='s', min=0.001, max=60.0),
    *PORT_PARAMS,
]
