"""Microcontroller emulator node: serial bytes -> the steps the robot executes.

Reads the radio's serial port (or creates a pseudo-terminal pair and exposes its slave end
at ``pty_link``: ``glory_radio.emulator_io``), hands the bytes to the receiver of the configured
protocol (``glory_radio.receiver``: v2 authenticated by default, v1 only on request) and
publishes every executed step on glory/mcu/applied (glory_msgs/MotorCommand, ``seq`` = count of
executed steps), holds and stop-sequence steps included, plus /diagnostics with the alarms.
The watchdog and the step clock run on the monotonic clock (the link is real time); the
robot's battery-backed RTC (``nvstore.FileRtc``, kept in ``storage_file`` with the EEPROM) on
the system clock (or the node clock with ``rtc_world: ros``). With ``backend: avr`` the
receiver is the robot's firmware in simavr, in real time (``glory_radio.avr_backend``).
"""

from __future__ import annotations

from pathlib import Path
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
from glory_common.node import DiagLevel, declare, diag_status, retime, run_node
from glory_common.params import Param, params_of
from glory_common.qos import COMMANDS
from glory_msgs.msg import MotorCommand
from rclpy.node import Node
import serial

from glory_radio.avr_backend import AvrBackend, AvrBackendError
from glory_radio.emulator_io import PtyEndpoint, SerialSource
from glory_radio.keys import KeyFileError
from glory_radio.mcu import McuOptions
from glory_radio.mcu_v2 import McuV2Options
from glory_radio.node_util import (
    PORT_PARAMS,
    PROFILE_PARAMS,
    PROTOCOL_PARAMS,
    check_port_params,
    load_link_key,
    status_name,
)
from glory_radio.nvstore import EepromCounterStore, FileRtc
from glory_radio.protocol import LinkProfile
from glory_radio.receiver import ReceiverV1, ReceiverV2
from glory_radio.serial_io import Backoff

PARAMS = [
    Param('port', '/dev/ttyUSB0', 'serial device or pyserial URL to read (not with create_pty)'),
    Param('create_pty', False, 'create a pseudo-terminal pair and read its master end'),
    Param('pty_link', '/tmp/glory_radio_pty', 'with create_pty: symlink to the slave end'),
    Param('baud', 9600, 'UART baud rate of the port', unit='bit/s', min=50, max=4_000_000),
    *PROTOCOL_PARAMS,
    Param(
        'storage_file',
        '',
        "v2: the microcontroller's EEPROM (frame counter) and its RTC, modelled in this file "
        "('': key_file + '.eeprom'); keep it across restarts, as the robot keeps both",
    ),
    Param(
        'rtc_world',
        'system',
        "v2: the world's time the modelled RTC keeps: 'system' (this computer's clock: the "
        "robot's RTC is real time, in simulation too) or 'ros' (the node clock: /clock with "
        'use_sim_time; for tests of clock steps)',
        choices=('system', 'ros'),
    ),
    Param(
        'rtc_drift_ppm',
        2.0,
        'v2: the modelled RTC runs this fast (a DS3231: within +-2 ppm; kept in storage_file '
        'once set)',
        unit='ppm',
        min=-100.0,
        max=100.0,
    ),
    Param(
        'backend',
        'python',
        "v2: the receiver: 'python' (glory_radio.mcu_v2) or 'avr' (the robot's firmware on a "
        'simulated ATmega328P, in real time, glory_radio.avr_backend: `make firmware` first; '
        'it publishes the steps its STEP pins make, holds aside)',
        choices=('python', 'avr'),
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
        p = self.p = declare(self, PARAMS, self._on_params)
        check_port_params(p)
        now = time.monotonic()
        self.rx, what = self._v1(now) if p['protocol'] == 'v1' else self._v2(now)
        self._lock = threading.Lock()
        self._quit = threading.Event()
        self.applied_count = 0
        self.pub = self.create_publisher(MotorCommand, 'glory/mcu/applied', COMMANDS)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.diag_timer = self.create_timer(p['diagnostics_period'], self._publish_diagnostics)
        if p['create_pty']:
            self.source: PtyEndpoint | SerialSource = PtyEndpoint(p['pty_link'])
            self.get_logger().info(f'pty ready: write to {p["pty_link"]} -> {self.source.name}')
        else:
            self.source = SerialSource(p['port'], p['baud'], self.get_logger(), POLL)
        self._thread = threading.Thread(target=self._rx_loop, name='mcu_rx', daemon=True)
        self._thread.start()
        self.get_logger().info(f'mcu emulator: {what}, watchdog {p["watchdog_timeout"]} s')

    def _v1(self, now: float) -> tuple[ReceiverV1, str]:
        profile = LinkProfile(crc=self.p['crc'], history=self.p['history'])
        opts = McuOptions(watchdog_timeout=self.p['watchdog_timeout'], max_gap=self.p['max_gap'])
        self.get_logger().warning(
            'protocol v1: UNAUTHENTICATED link: any transmitter on the channel can move '
            'the robot and recorded traffic replays; use only with firmware that cannot '
            'be updated'
        )
        return ReceiverV1(profile, opts, now), f'protocol v1 {profile.crc} h={profile.history}'

    def _v2(self, now: float) -> tuple[ReceiverV2, str]:
        p = self.p
        key, storage = load_link_key(self, p, '.eeprom', 'storage_file')
        store = EepromCounterStore(storage, p['eeprom_slots'], p['eeprom_endurance'])
        rtc = FileRtc(store, self._clock_us, p['rtc_drift_ppm'])
        opts = McuV2Options(**{k: p[k] for k in McuV2Options.__dataclass_fields__})
        rx = ReceiverV2(key, opts, store, now, p['alarm_burst'], rtc)
        if rx.mcu.clock.boot_raise_us:
            self.get_logger().warning(
                f'the RTC was {rx.mcu.clock.boot_raise_us / 1e6:.3f} s behind the last accepted '
                "frame's time (reset, or a simulation restarted its clock): moved up to it"
            )
        rtc_state = 'ok' if rtc.read_us() is not None else 'no time yet, or LOST'
        if p['backend'] == 'avr':
            rx = AvrBackend(rx, key, Path(storage), opts.step_rate)
            self.get_logger().info(
                f"backend 'avr': the robot's firmware in simavr, EEPROM {rx.eeprom} (the Python "
                'receiver beside it for the diagnostics)'
            )
        return rx, (
            f'protocol v2 (authenticated, key id {key.fingerprint}), step clock '
            f'{opts.step_rate:g} steps/s, storage {storage} (counters from '
            f'{rx.mcu.last_counter + 1} on; RTC {rtc_state})'
        )

    def _clock_us(self) -> int:
        """The world's time for the modelled RTC [us since 1970]."""
        if self.p['rtc_world'] == 'system':
            return time.time_ns() // 1000
        return self.get_clock().now().nanoseconds // 1000

    # -- reader thread -----------------------------------------------------------------------
    def _rx_loop(self) -> None:
        backoff = Backoff(self.p['reconnect_min'], self.p['reconnect_max'])
        while not self._quit.is_set():
            with self._lock:
                due = self.rx.next_event(time.monotonic()) - time.monotonic()
            try:
                data = self.source.read(min(POLL, max(0.0, due)))
                backoff.reset()
            except (serial.SerialException, OSError) as err:
                self.source.lost(err)
                data = b''
                self._quit.wait(backoff.next_delay())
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
    def _on_params(self, changes: dict) -> None:
        """``ros2 param set diagnostics_period`` (the only dynamic row): the timer's period."""
        retime(self.diag_timer, changes['diagnostics_period'])

    def _publish_diagnostics(self) -> None:
        with self._lock:
            values = self.rx.values()
            state = self.rx.state
            health = self.rx.health()
        src = self.source
        values.update(
            port=self.p['pty_link'] if isinstance(src, PtyEndpoint) else self.p['port'],
            port_state=src.port_state,
            mcu_state=state,
            applied=self.applied_count,
            protocol_version=self.rx.version,
        )
        if src.port_state != 'open':
            level, message = DiagLevel.ERROR, f'port {src.port_state}: {src.port_error}'
        else:
            level, message = health.level, health.message
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [
            diag_status(
                status_name(self, 'glory_radio: mcu_emulator'),
                str(values['port']),
                level,
                message,
                values,
            )
        ]
        self.diag_pub.publish(msg)

    def destroy_node(self) -> None:
        self._quit.set()
        self._thread.join(2.0)
        self.source.close()
        if isinstance(self.rx, AvrBackend):
            self.rx.close()
        super().destroy_node()


def main(args=None) -> int:
    return run_node(
        McuEmulator,
        DESCRIPTION,
        PARAMS,
        args,
        errors=(KeyFileError, AvrBackendError),
        name='mcu_emulator',
    )
