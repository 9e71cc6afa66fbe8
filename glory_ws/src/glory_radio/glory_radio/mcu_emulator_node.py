"""Microcontroller emulator node: serial bytes -> the steps the robot executes.

Reads the radio's serial port (or creates a pseudo-terminal pair and exposes its slave end
at ``pty_link``), hands the bytes to the receiver of the configured protocol
(``glory_radio.receiver``: v2 authenticated by default, v1 only on request) and publishes every
executed step on glory/mcu/applied (glory_msgs/MotorCommand, ``seq`` = count of executed
steps), holds and stop-sequence steps included, plus /diagnostics with the alarms.
The watchdog and the step clock run on the monotonic wall clock (the link is real time).
"""

from __future__ import annotations

import contextlib
import os
import select
import threading
import time
import tty

from diagnostic_msgs.msg import DiagnosticArray
from glory_common.node import DiagLevel, declare, diag_status, run_node
from glory_common.params import Param, params_of
from glory_common.qos import COMMANDS
from glory_msgs.msg import MotorCommand
from rclpy.node import Node
import serial

from glory_radio.keys import KeyFileError
from glory_radio.link import Backoff
from glory_radio.mcu import McuOptions
from glory_radio.mcu_v2 import McuV2Options
from glory_radio.node_util import (
    PORT_PARAMS,
    PROFILE_PARAMS,
    PROTOCOL_PARAMS,
    check_port_params,
    load_link_key,
)
from glory_radio.nvstore import EepromCounterStore
from glory_radio.protocol import LinkProfile
from glory_radio.receiver import ReceiverV1, ReceiverV2

PARAMS = [
    Param('port', '/dev/ttyUSB0', 'serial device or pyserial URL to read (not with create_pty)'),
    Param('create_pty', False, 'create a pseudo-terminal pair and read its master end'),
    Param('pty_link', '/tmp/glory_radio_pty', 'with create_pty: symlink to the slave end'),
    Param('baud', 9600, 'UART baud rate of the port', unit='bit/s', min=50, max=4_000_000),
    *PROTOCOL_PARAMS,
    Param(
        'storage_file',
        '',
        "v2: the microcontroller's EEPROM (frame counter), modelled in this file "
        "('': key_file + '.eeprom'); keep it across restarts, as the robot keeps its EEPROM",
    ),
    Param(
        'eeprom_slots', 64, 'v2: EEPROM cells of the counter ring (wear levelling)', min=1, max=256
    ),
    Param('eeprom_endurance', 100_000, 'v2: rated writes per EEPROM cell', min=1, max=10**15),
    Param(
        'alarm_burst',
        10,
        'v2: rejected frames per diagnostics period that raise ERROR',
        min=1,
        max=1_000_000,
    ),
    *PROFILE_PARAMS,
    *params_of(McuV2Options),
    Param(
        'max_gap',
        32,
        'v1: largest accepted jump in sequence numbers',
        unit='frames',
        min=0,
        max=126,
    ),
    *PORT_PARAMS,
]
DESCRIPTION = 'Glory microcontroller emulator: decodes radio frames, publishes executed steps.'
POLL = 0.01  # s: longest read wait (the watchdog and the step clock wake it sooner)


class McuEmulator(Node):
    """Reads the serial link, applies the microcontroller rules, publishes glory/mcu/applied."""

    def __init__(self) -> None:
        super().__init__('mcu_emulator')
        p = declare(self, PARAMS)
        self.p = p
        check_port_params(p)
        now = time.monotonic()
        if p['protocol'] == 'v1':
            self.profile = LinkProfile(crc=p['crc'], history=p['history'])
            self.rx = ReceiverV1(
                self.profile,
                McuOptions(watchdog_timeout=p['watchdog_timeout'], max_gap=p['max_gap']),
                now,
            )
            self.get_logger().warn(
                'protocol v1: UNAUTHENTICATED link: any transmitter on the channel can move '
                'the robot and recorded traffic replays; use only with firmware that cannot '
                'be updated'
            )
            what = f'protocol v1 {self.profile.crc} history={self.profile.history}'
        else:
            key, storage = load_link_key(self, p, '.eeprom', 'storage_file')
            store = EepromCounterStore(storage, p['eeprom_slots'], p['eeprom_endurance'])
            opts = McuV2Options(**{k: p[k] for k in McuV2Options.__dataclass_fields__})
            self.rx = ReceiverV2(key, opts, store, now, p['alarm_burst'])
            what = (
                f'protocol v2 (authenticated, key id {key.fingerprint}), step clock '
                f'{opts.step_rate:g} steps/s, counter storage {storage} '
                f'(accepts counters from {self.rx.mcu.last_counter + 1} on)'
            )
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self.applied_count = 0
        self.port_state = 'closed'
        self.port_error = ''
        self._master: int | None = None
        self._slave: int | None = None
        self._serial: serial.SerialBase | None = None
        self.pub = self.create_publisher(MotorCommand, 'glory/mcu/applied', COMMANDS)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_timer(p['diagnostics_period'], self._publish_diagnostics)
        if p['create_pty']:
            self._make_pty(p['pty_link'])
        self._thread = threading.Thread(target=self._rx_loop, name='mcu_rx', daemon=True)
        self._thread.start()
        self.get_logger().info(f'mcu emulator: {what}, watchdog {p["watchdog_timeout"]} s')

    def _make_pty(self, link: str) -> None:
        master, slave = os.openpty()
        tty.setraw(slave)
        name = os.ttyname(slave)
        tmp = f'{link}.{os.getpid()}.tmp'
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        os.symlink(name, tmp)
        os.replace(tmp, link)
        self._master, self._slave = master, slave
        self.port_state = 'open'
        self.get_logger().info(f'pty ready: write to {link} -> {name}')

    # -- reader thread -----------------------------------------------------------------------
    def _read(self) -> bytes:
        with self._lock:
            wait = min(POLL, max(0.0, self.rx.next_event(time.monotonic()) - time.monotonic()))
        if self._master is not None:
            ready, _, _ = select.select([self._master], [], [], wait)
            return os.read(self._master, 4096) if ready else b''
        if self._serial is None:
            try:
                self._serial = serial.serial_for_url(
                    self.p['port'], baudrate=self.p['baud'], timeout=POLL
                )
            except (serial.SerialException, OSError, ValueError) as err:
                if self.port_error != str(err):
                    self.get_logger().error(
                        f"cannot open port '{self.p['port']}': {err}; retrying with backoff"
                    )
                self.port_state, self.port_error = 'missing', str(err)
                raise
            self.port_state, self.port_error = 'open', ''
            self.get_logger().info(f"reading port '{self.p['port']}'")
        fd = getattr(self._serial, 'fd', None)  # a POSIX serial port: wait with select
        if fd is not None and not select.select([fd], [], [], wait)[0]:
            return b''
        return self._serial.read(max(1, self._serial.in_waiting))

    def _rx_loop(self) -> None:
        backoff = Backoff(self.p['reconnect_min'], self.p['reconnect_max'])
        while not self._stop.is_set():
            try:
                data = self._read()
                backoff.reset()
            except (serial.SerialException, OSError) as err:
                if self._serial is not None:
                    self.get_logger().error(f'port lost: {err}; reconnecting')
                    with contextlib.suppress(serial.SerialException, OSError):
                        self._serial.close()
                    self._serial = None
                    self.port_state, self.port_error = 'lost', str(err)
                data = b''
                self._stop.wait(backoff.next_delay())
            now = time.monotonic()
            with self._lock:
                applied = self.rx.feed(data, now) if data else []
                applied += self.rx.tick(now)
            try:
                for directions in applied:
                    self._publish(directions)
            except Exception:
                if self.context.ok():
                    raise
                return  # shutting down: the context went away under this thread

    def _publish(self, directions: tuple[int, int, int, int]) -> None:
        msg = MotorCommand()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.seq = self.applied_count % (1 << 32)
        msg.direction = list(directions)
        self.applied_count += 1
        self.pub.publish(msg)

    # -- diagnostics -------------------------------------------------------------------------
    def _publish_diagnostics(self) -> None:
        with self._lock:
            values = self.rx.values()
            state = self.rx.state
            health = self.rx.health()
        values.update(
            port=self.p['pty_link'] if self._master is not None else self.p['port'],
            port_state=self.port_state,
            mcu_state=state,
            applied=self.applied_count,
            protocol_version=self.rx.version,
        )
        if self.port_state != 'open':
            level, message = DiagLevel.ERROR, f'port {self.port_state}: {self.port_error}'
        else:
            level, message = health.level, health.message
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [
            diag_status('glory_radio: mcu_emulator', str(values['port']), level, message, values)
        ]
        self.diag_pub.publish(msg)

    def destroy_node(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        if self._serial is not None:
            with contextlib.suppress(serial.SerialException, OSError):
                self._serial.close()
        if self._master is not None:
            link = self.p['pty_link']
            with contextlib.suppress(OSError):
                if os.readlink(link) == os.ttyname(self._slave):
                    os.unlink(link)
            os.close(self._master)
            os.close(self._slave)
        super().destroy_node()


def main(args=None) -> int:
    return run_node(McuEmulator, DESCRIPTION, PARAMS, args, errors=(KeyFileError,))
