"""Radio bridge node: /glory/motor_cmd -> framed bytes on the serial radio (paced, one-way).

Wiring only: the frame formats are ``glory_radio.protocol_v2`` (authenticated, the default)
and ``glory_radio.protocol`` (v1), the queue/batching/pacing/heartbeat/stop-sequence policy
``glory_radio.link.TxScheduler`` (see docs/radio_protocol.md). The stop sequence comes from
glory/stop_sequence (glory_msgs/StopSequence). A writer thread owns
the serial port: it opens it (retrying with backoff while it is missing), writes what the
scheduler releases at the link's byte rate, and on a write error closes the port, drops
what is queued and reconnects. Pacing uses the monotonic wall clock (the radio is real
time); message stamps use the node clock, so ``use_sim_time`` is honoured.

Planner silence (issue 13): when no command came for ``command_timeout`` the scheduler sends
nothing at all, so the robot's watchdog runs its stop sequence or holds; the bridge logs it
once per silence and reports it on /diagnostics (WARN) until commands come back.
"""

from __future__ import annotations

import math
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
from glory_common.node import DiagLevel, declare, diag_status, run_node
from glory_common.params import Param, ParamError, params_of
from glory_common.qos import COMMANDS
from glory_msgs.msg import MotorCommand, StopSequence
from rclpy.node import Node
import serial

from glory_radio.keys import KeyFileError
from glory_radio.link import Backoff, OfferOutcome, TxOptions, TxScheduler, V1Framer, V2Framer
from glory_radio.node_util import (
    PORT_PARAMS,
    PROFILE_PARAMS,
    PROTOCOL_PARAMS,
    check_port_params,
    load_link_key,
)
from glory_radio.nvstore import TxCounter
from glory_radio.protocol import LinkProfile

PARAMS = [
    Param('port', '/dev/ttyUSB0', 'serial device of the radio, or a pyserial URL (socket://)'),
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
        1024,
        'v2: counters reserved per counter_file write',
        unit='frames',
        min=1,
        max=1 << 20,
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
DESCRIPTION = 'Glory radio bridge: writes /glory/motor_cmd as protocol frames to a serial radio.'


class RadioBridge(Node):
    """Subscribes glory/motor_cmd (and glory/stop_sequence), writes frames to the radio."""

    def __init__(self) -> None:
        super().__init__('radio_bridge')
        p = declare(self, PARAMS)
        self.p = p
        check_port_params(p)
        profile = LinkProfile(crc=p['crc'], history=p['history'], repeat=p['repeat'])
        tx = {k: p[k] for k in TxOptions.__dataclass_fields__ if k != 'profile'}
        # The bridge paces to the lower of the air rate and the UART rate.
        tx['link_bitrate'] = min(float(p['link_bitrate']), float(p['baud']))
        self.options = TxOptions(**tx, profile=profile)
        if p['baud'] < p['link_bitrate']:
            self.get_logger().warn(
                f'baud {p["baud"]} is below link_bitrate {p["link_bitrate"]}: pacing to the baud'
            )
        now = time.monotonic()
        self.key_id = ''
        if p['protocol'] == 'v1':
            framer = V1Framer(profile)
            self.get_logger().warn(
                'protocol v1: UNAUTHENTICATED link: the robot executes frames from any '
                'transmitter and replays of recorded traffic; use only with firmware that '
                'cannot be updated'
            )
            what = (
                f'protocol v1 (UNAUTHENTICATED) {profile.crc} history={profile.history} '
                f'repeat={profile.repeat}, {profile.bytes_per_step} B/step, at most '
                f'{self.options.max_step_rate:.1f} steps/s'
            )
        else:
            key, counter_file = load_link_key(self, p, '.counter', 'counter_file')
            try:
                counter = TxCounter(counter_file, p['counter_reserve'])
            except ValueError as err:
                raise ParamError(f"parameter 'counter_file': {err}") from None
            if counter.created:
                self.get_logger().warn(
                    f"counter_file '{counter_file}' is new: counters start at 1. If this key "
                    'was used before, the robot rejects these frames as replays (counted, '
                    'motors held): restore the counter file or provision a new key'
                )
            framer = V2Framer(key, counter, self.options.sync_period)
            self.key_id = key.fingerprint
            what = (
                f'protocol v2 (authenticated, key id {key.fingerprint}), up to '
                f'{self.options.batch_steps} steps per frame, counter from {counter.value}'
            )
        self._cond = threading.Condition()
        self._sched = TxScheduler(self.options, now, framer)
        self._stop = threading.Event()
        self._serial: serial.SerialBase | None = None
        self.port_state = 'closed'
        self.port_error = ''
        self.reconnects = 0
        self.write_errors = 0
        self._opened_once = False
        self._last_diag = (time.monotonic(), 0)
        self._last_bad = 0
        self._refused_logged = 0.0
        self._last_cmd_seq: int | None = None
        self.cmd_seq_jumps = 0
        self._silences_logged = 0
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_subscription(MotorCommand, 'glory/motor_cmd', self._on_cmd, COMMANDS)
        self.create_subscription(StopSequence, 'glory/stop_sequence', self._on_stop, 10)
        self.create_timer(p['diagnostics_period'], self._publish_diagnostics)
        self._thread = threading.Thread(target=self._tx_loop, name='radio_tx', daemon=True)
        self._thread.start()
        self.get_logger().info(
            f'radio bridge: port {p["port"]}, {what}, link {self.options.link_bitrate:g} bit/s'
        )

    # -- commands ---------------------------------------------------------------------------
    def _on_cmd(self, msg: MotorCommand) -> None:
        # The planner numbers its commands consecutively: a jump means commands lost
        # before they reached the bridge (counted, reported; nothing to recover).
        if self._last_cmd_seq is not None and msg.seq != (self._last_cmd_seq + 1) % (1 << 32):
            self.cmd_seq_jumps += 1
        self._last_cmd_seq = msg.seq
        directions = [int(d) for d in msg.direction]
        with self._cond:
            result = self._sched.offer(directions, time.monotonic())
            self._cond.notify()
            refused = self._sched.stats.refused_malformed
        if result == OfferOutcome.REFUSED:
            self._log_refused(
                f'refused MotorCommand seq={msg.seq}: direction {directions} is not four '
                f'values in {{-1, 0, 1}}; not sent ({refused} refused so far)'
            )

    def _on_stop(self, msg: StopSequence) -> None:
        flat = [int(d) for d in msg.direction]
        steps = [flat[i : i + 4] for i in range(0, len(flat), 4)]
        if len(flat) % 4:
            steps.append(flat[len(flat) - len(flat) % 4 :])  # refused below: not 4 per step
        with self._cond:
            result = self._sched.set_stop(steps, time.monotonic())
            self._cond.notify()
            refused = self._sched.stats.stop_refused
        if result == OfferOutcome.REFUSED:
            self._log_refused(
                f'refused StopSequence of {len(flat)} values: not 4 directions in {{-1, 0, 1}} '
                'per step, more than 500 steps or 8 runs, or protocol v1; the robot keeps its '
                f'previous one ({refused} refused so far)'
            )

    def _log_refused(self, text: str) -> None:
        now = time.monotonic()
        if now - self._refused_logged > 1.0:
            self._refused_logged = now
            self.get_logger().error(text)

    # -- serial writer thread ----------------------------------------------------------------
    def _open(self) -> bool:
        port = self.p['port']
        try:
            ser = serial.serial_for_url(
                port,
                baudrate=self.p['baud'],
                timeout=0,
                write_timeout=self.p['write_timeout'],
            )
        except (serial.SerialException, OSError, ValueError) as err:
            state = 'missing' if not self._opened_once else 'lost'
            if self.port_state != state or self.port_error != str(err):
                self.get_logger().error(
                    f"cannot open radio port '{port}': {err}. Check that the radio is plugged "
                    f"in and the 'port' parameter; retrying with backoff up to "
                    f'{self.p["reconnect_max"]} s'
                )
            self.port_state, self.port_error = state, str(err)
            return False
        self._serial = ser
        with self._cond:
            self._sched.set_connected(True, time.monotonic())
        if self._opened_once:
            self.reconnects += 1
        self._opened_once = True
        self.port_state, self.port_error = 'open', ''
        self.get_logger().info(f"radio port '{port}' open at {self.p['baud']} baud")
        return True

    def _close(self, reason: str) -> None:
        ser, self._serial = self._serial, None
        with self._cond:
            self._sched.set_connected(False, time.monotonic())
        if ser is not None:
            try:
                ser.close()
            except (serial.SerialException, OSError):
                pass
        self.port_state, self.port_error = 'lost', reason

    def _tx_loop(self) -> None:
        backoff = Backoff(self.p['reconnect_min'], self.p['reconnect_max'])
        timeouts = 0
        while not self._stop.is_set():
            if self._serial is None:
                if self._open():
                    backoff.reset()
                else:
                    self._stop.wait(backoff.next_delay())
                continue
            with self._cond:
                data, wait = self._sched.poll(time.monotonic())
                silences = self._sched.stats.planner_silences
                if data is None:
                    self._cond.wait(min(wait, 0.05))
            if silences != self._silences_logged:
                self._silences_logged = silences
                self.get_logger().warn(
                    f'no command from the planner for {self.options.command_timeout:g} s: '
                    'nothing is sent any more (no heartbeat, no stop frame), so the robot '
                    'stops on its own watchdog (its stop sequence if fresh, else a hold)'
                )
            if data is None:
                continue
            try:
                self._serial.write(data)
                timeouts = 0
            except serial.SerialTimeoutException:
                self.write_errors += 1
                timeouts += 1
                if timeouts >= 3:
                    self.get_logger().warn('radio port write timed out 3 times: reopening it')
                    self._close('write timeouts')
            except (serial.SerialException, OSError) as err:
                self.write_errors += 1
                self.get_logger().error(
                    f"radio port '{self.p['port']}' lost: {err}; reconnecting (queued steps "
                    'dropped)'
                )
                self._close(str(err))
        if self._serial is not None:
            self._close('shutdown')

    # -- diagnostics -------------------------------------------------------------------------
    def _publish_diagnostics(self) -> None:
        now = time.monotonic()
        with self._cond:
            stats = self._sched.stats.as_dict()
            queued = self._sched.queued
            silent = self._sched.planner_silent(now)
            silent_for = self._sched.silent_for(now)
        t0, b0 = self._last_diag
        self._last_diag = (now, stats['bytes_sent'])
        rate = (stats['bytes_sent'] - b0) / max(now - t0, 1e-6)
        v1 = self._sched.framer.version == 1
        if self.port_state != 'open':
            level, message = DiagLevel.ERROR, f'port {self.port_state}: {self.port_error}'
        elif silent and silent_for < math.inf:
            level = DiagLevel.WARN
            message = (
                f'planner silent: no command for {silent_for:.1f} s; nothing sent, the robot '
                'stops on its watchdog'
            )
        elif stats['dropped'] + stats['refused_malformed'] > self._last_bad:
            level = DiagLevel.WARN
            message = 'connected; steps dropped or refused since the last report'
        elif v1:
            level, message = DiagLevel.WARN, 'connected; UNAUTHENTICATED link (protocol v1)'
        else:
            level, message = DiagLevel.OK, 'connected (authenticated, protocol v2)'
        if silent and silent_for == math.inf and self.port_state == 'open':
            message += '; no command yet (nothing sent)'
        values = {
            'port': self.p['port'],
            'port_state': self.port_state,
            'protocol_version': self._sched.framer.version,
            'authenticated': not v1,
            'key_id': self.key_id,
            'crc': self.options.profile.crc,
            'history': self.options.profile.history,
            'repeat': self.options.profile.repeat,
            'batch_steps': self._sched.batch_steps,
            'link_budget_bytes_per_s': f'{self.options.bytes_per_s:.1f}',
            'max_step_rate': f'{self._sched.max_step_rate:.2f}',
            'bytes_per_s': f'{rate:.1f}',
            'link_load': f'{rate / self.options.bytes_per_s:.3f}',
            **stats,
            'queued': queued,
            'planner_silent': silent,
            'command_age_s': f'{silent_for:.2f}' if silent_for < math.inf else 'none',
            'cmd_seq_jumps': self.cmd_seq_jumps,
            'reconnects': self.reconnects,
            'write_errors': self.write_errors,
        }
        self._last_bad = stats['dropped'] + stats['refused_malformed']
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [
            diag_status('glory_radio: radio_bridge', self.p['port'], level, message, values)
        ]
        self.diag_pub.publish(msg)

    def destroy_node(self) -> None:
        self._stop.set()
        with self._cond:
            self._cond.notify_all()
        self._thread.join(2.0)
        super().destroy_node()


def main(args=None) -> int:
    return run_node(RadioBridge, DESCRIPTION, PARAMS, args, errors=(KeyFileError,))
