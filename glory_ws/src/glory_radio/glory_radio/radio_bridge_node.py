"""Radio bridge node: /glory/motor_cmd -> framed bytes on the serial radio (paced, one-way).

Wiring only: the frame formats are ``glory_radio.protocol_v2`` (authenticated, the default)
and ``glory_radio.protocol`` (v1), the queue/batching/pacing/heartbeat/stop-sequence policy
``glory_radio.link.TxScheduler`` (see docs/radio_protocol.md), the serial writer thread
``glory_radio.bridge_io.RadioWriter``, the /diagnostics judgement ``glory_radio.bridge_status``.
The stop sequence comes from glory/stop_sequence (glory_msgs/StopSequence); its age counts
from its stamp (when the planner computed it, on the node clock) and goes into every stop
frame (issue 24); one stamped ahead of the node clock is refused. Pacing uses the
monotonic clock (the radio is real time); the frame counters are the base station's time
(docs/radio_protocol.md, "Freshness"): the system clock, or the node clock (``frame_clock:
ros``, /clock with ``use_sim_time``); message stamps use the node clock.

Planner silence (issue 13): when no command came for ``command_timeout`` the scheduler sends
nothing at all, so the robot's watchdog runs its stop sequence or holds; the bridge logs it
once per silence and reports it on /diagnostics (WARN) until commands come back.

One commander (issue 24): commands are taken from one publisher (``commander``, or the first
matched); while another publishes on glory/motor_cmd nothing is sent (the robot's watchdog
stops it), the refusal is logged (ERROR) and /diagnostics say ERROR (the planner then holds).
"""

from __future__ import annotations

import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
from glory_common.graph import GatedInput
from glory_common.node import DiagLevel, declare, diag_status, retime, run_node
from glory_common.params import ParamError
from glory_common.qos import COMMANDS
from glory_msgs.msg import MotorCommand, StopSequence
from rclpy.node import Node
from rclpy.time import Time

from glory_radio import bridge_status
from glory_radio.bridge_io import RadioWriter
from glory_radio.bridge_params import PARAMS
from glory_radio.framers import V1Framer, V2Framer
from glory_radio.keys import KeyFileError
from glory_radio.link import STAMP_LEAD, OfferOutcome, TxOptions, TxScheduler
from glory_radio.node_util import (
    check_port_params,
    load_link_key,
    status_name,
)
from glory_radio.nvstore import TxCounter
from glory_radio.protocol import LinkProfile
from glory_radio.serial_io import Backoff

DESCRIPTION = 'Glory radio bridge: writes /glory/motor_cmd as protocol frames to a serial radio.'


class RadioBridge(Node):
    """Subscribes glory/motor_cmd (and glory/stop_sequence), writes frames to the radio."""

    def __init__(self) -> None:
        super().__init__('radio_bridge')
        p = self.p = declare(self, PARAMS, self._on_params)
        check_port_params(p)
        profile = LinkProfile(crc=p['crc'], history=p['history'], repeat=p['repeat'])
        tx = {k: p[k] for k in TxOptions.__dataclass_fields__ if k != 'profile'}
        # The bridge paces to the lower of the air rate and the UART rate.
        tx['link_bitrate'] = min(float(p['link_bitrate']), float(p['baud']))
        self.options = TxOptions(**tx, profile=profile)
        if p['baud'] < p['link_bitrate']:
            self.get_logger().warning(
                f'baud {p["baud"]} is below link_bitrate {p["link_bitrate"]}: pacing to the baud'
            )
        self.key_id = ''
        self.counter: TxCounter | None = None
        framer, what = self._framer(profile) if p['protocol'] == 'v2' else self._v1(profile)
        self._cond = threading.Condition()
        self._sched = TxScheduler(self.options, time.monotonic(), framer)
        backoff = Backoff(p['reconnect_min'], p['reconnect_max'])
        self.writer = RadioWriter(
            self._sched,
            self._cond,
            self.get_logger(),
            p['port'],
            p['baud'],
            p['write_timeout'],
            backoff,
        )
        self._last_diag = (time.monotonic(), 0)
        self._last_bad = 0
        self._refused_logged = 0.0
        self._last_cmd_seq: int | None = None
        self.cmd_seq_jumps = 0
        self._steps_back_logged = 0
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        sub = self.create_subscription(MotorCommand, 'glory/motor_cmd', self._on_cmd, COMMANDS)
        self.commander = GatedInput(self, sub.topic_name, p['commander'], self.get_logger().error)
        self.create_subscription(StopSequence, 'glory/stop_sequence', self._on_stop, 10)
        self.diag_timer = self.create_timer(p['diagnostics_period'], self._publish_diagnostics)
        self.writer.start()
        self.get_logger().info(
            f'radio bridge: port {p["port"]}, {what}, link {self.options.link_bitrate:g} bit/s'
        )

    def _v1(self, profile: LinkProfile) -> tuple[V1Framer, str]:
        self.get_logger().warning(
            'protocol v1: UNAUTHENTICATED link: the robot executes frames from any '
            'transmitter and replays of recorded traffic; use only with firmware that '
            'cannot be updated'
        )
        return V1Framer(profile), (
            f'protocol v1 (UNAUTHENTICATED) {profile.crc} history={profile.history} '
            f'repeat={profile.repeat}, {profile.bytes_per_step} B/step, at most '
            f'{self.options.max_step_rate:.1f} steps/s'
        )

    def _framer(self, profile: LinkProfile) -> tuple[V2Framer, str]:
        key, counter_file = load_link_key(self, self.p, '.counter', 'counter_file')
        try:
            self.counter = TxCounter(counter_file, self.p['counter_reserve'], self._clock_us)
        except ValueError as err:
            raise ParamError(f"parameter 'counter_file': {err}") from None
        if self.counter.created:
            self.get_logger().warning(
                f"counter_file '{counter_file}' is new: counters start from the clock. If this "
                'key was used before with a clock ahead of this one, the robot refuses these '
                'frames (counted, motors held): restore the counter file or provision a new key'
            )
        self.key_id = key.fingerprint
        return V2Framer(key, self.counter, self.options.sync_period), (
            f'protocol v2 (authenticated, key id {key.fingerprint}), up to '
            f'{self.options.batch_steps} steps per frame, frame times from the '
            f'{self.p["frame_clock"]} clock'
        )

    def _clock_us(self) -> int:
        """The base station's time for the frame counters [us since 1970]."""
        if self.p['frame_clock'] == 'system':
            return time.time_ns() // 1000
        return self.get_clock().now().nanoseconds // 1000

    # -- commands ---------------------------------------------------------------------------
    def _on_cmd(self, msg: MotorCommand, info: dict) -> None:
        if not self.commander.admit(info):
            return  # another publisher: nothing sent, reported (one commander, issue 24)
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
        # its age counts from its stamp (when the planner computed it; the node clock)
        stamp = Time.from_msg(msg.header.stamp, clock_type=self.get_clock().clock_type)
        age = (self.get_clock().now() - stamp).nanoseconds * 1e-9
        if age < -STAMP_LEAD:
            self._log_refused(
                f'refused StopSequence stamped {-age:.3f} s ahead of this node clock (another '
                'clock: use_sim_time?); the robot keeps its previous one'
            )
            return
        if flat and age > self._sched.options.stop_timeout:
            self._log_refused(
                f'StopSequence computed {age:.2f} s ago (its stamp), over stop_timeout: the '
                'robot is told to clear its stop sequence (is the planner on this clock?)'
            )
        with self._cond:
            now = time.monotonic()
            result = self._sched.set_stop(steps, now, now - max(age, 0.0))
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

    # -- diagnostics -------------------------------------------------------------------------
    def _on_params(self, changes: dict) -> None:
        """``ros2 param set diagnostics_period`` (the only dynamic row): the timer's period."""
        retime(self.diag_timer, changes['diagnostics_period'])

    def _publish_diagnostics(self) -> None:
        now = time.monotonic()
        clock = self.counter.clock if self.counter else None
        if clock and clock.steps_back != self._steps_back_logged:
            self._steps_back_logged = clock.steps_back
            self.get_logger().warning(
                f'the clock stepped back {clock.last_step_back_us / 1e6:.3f} s: frame times '
                'continue from the last one (never back), ahead of the clock'
            )
        t0, b0 = self._last_diag
        with self._cond:
            snap = bridge_status.snapshot(
                self._sched,
                now,
                port_state=self.writer.port_state,
                port_error=self.writer.port_error,
                bytes_per_s=(self._sched.stats.bytes_sent - b0) / max(now - t0, 1e-6),
                clock_steps_back=clock.steps_back if clock else 0,
                clock_offset_s=clock.offset_us / 1e6 if clock else 0.0,
            )
        self._last_diag = (now, snap.stats['bytes_sent'])
        v1 = self._sched.framer.version == 1
        level, message = bridge_status.judge(snap, v1, self._last_bad)
        intruder = self.commander.alarm()
        if intruder:
            level, message = DiagLevel.ERROR, f'{intruder}; nothing sent'
        self._last_bad = snap.stats['dropped'] + snap.stats['refused_malformed']
        o = self.options
        values = {
            'port': self.p['port'],
            'protocol_version': self._sched.framer.version,
            'authenticated': not v1,
            'key_id': self.key_id,
            'crc': o.profile.crc,
            'history': o.profile.history,
            'repeat': o.profile.repeat,
            'batch_steps': self._sched.batch_steps,
            'link_budget_bytes_per_s': f'{o.bytes_per_s:.1f}',
            'max_step_rate': f'{self._sched.max_step_rate:.2f}',
            **bridge_status.values(snap, o.bytes_per_s),
            'cmd_seq_jumps': self.cmd_seq_jumps,
            'reconnects': self.writer.reconnects,
            'write_errors': self.writer.write_errors,
            **self.commander.values('commander'),
        }
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [
            diag_status(
                status_name(self, 'glory_radio: radio_bridge'),
                self.p['port'],
                level,
                message,
                values,
            )
        ]
        self.diag_pub.publish(msg)

    def destroy_node(self) -> None:
        self.writer.stop()
        super().destroy_node()


def main(args=None) -> int:
    return run_node(
        RadioBridge, DESCRIPTION, PARAMS, args, errors=(KeyFileError,), name='radio_bridge'
    )
