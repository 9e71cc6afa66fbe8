"""Freshness (issue 25) through the real nodes: bridge -> a pty the test owns (the attacker's
relay: it forwards, or holds back and records) -> the emulator's pty. Authentic frames the
robot never heard execute no step later; a bridge restart and a base-station clock step get
through within 2 s, with the alarm.

Two tests, each a sequence of phases on one pair of nodes (starting nodes is the slow part):
real time for the recording played at power-up and the frames held 1 s and 4 s and the held
stop frame; a simulated clock (``use_sim_time`` on both, the bridge's clock remapped to its own
topic) for the frames held an hour and the base station's clock step of +5 s, and the restart.
A step "moves" when it is not a hold: the planner here only ever commands (0, 1, 0, 0).
"""

from __future__ import annotations

import threading
import time

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from glory_common.qos import COMMANDS
from glory_msgs.msg import MotorCommand, StopSequence
from glory_radio.keys import ensure_key_file, load_key_file
from glory_radio.protocol_v2 import FrameKind, StreamDecoderV2
from glory_testing import script_path, wait_for
from glory_testing.radio_nodes import HoldingRelay, PlannerThread, diag_values
import pytest
from rosgraph_msgs.msg import Clock

BRIDGE = script_path('glory_radio', 'radio_bridge_node.py')
EMULATOR = script_path('glory_radio', 'mcu_emulator.py')
EMU = 'glory_radio: mcu_emulator'
NO_DROP = {'queue_depth': 1000, 'max_age': 60.0}
STOP = [[0, -1, 0, 0]] * 3 + [[0, 0, 0, 0]] * 2
T0 = 1_767_225_600  # the simulated clock starts at 2026-01-01 UTC [s]


def said(rig, text: str) -> bool:
    """Some /diagnostics message of the emulator so far contains ``text``."""
    return any(text in st.message for m in rig.diags.messages for st in m.status if st.name == EMU)


def moving(applied) -> int:
    return sum(1 for m in applied.messages if list(m.direction) != [0, 0, 0, 0])


def long_stop_frames(data: bytes) -> list[bytes]:
    """The long stop frames in a recording (wire bytes each)."""
    dec = StreamDecoderV2()
    return [
        seg + b'\0'
        for seg in data.split(b'\0')
        if (f := dec.feed(seg + b'\0')) and f[0].kind == FrameKind.STOP and f[0].long
    ]


class Rig:
    """The test's ends: topics, the relay, the planner, and the nodes once started."""

    def __init__(self, start_node, ros_node, tmp_path, stop=None) -> None:
        self.start_node, self.tmp = start_node, tmp_path
        key = ensure_key_file(tmp_path / 'radio.key')
        self.key = load_key_file(key)
        self.params = {'key_file': str(key), 'diagnostics_period': 0.2}
        self.applied = ros_node.collect(MotorCommand, '/glory/mcu/applied', COMMANDS)
        # deep: a reader behind by seconds must not lose the one message naming a refusal
        self.diags = ros_node.collect(DiagnosticArray, '/diagnostics', 500)
        node = ros_node.node
        self.pub = node.create_publisher(MotorCommand, '/glory/motor_cmd', COMMANDS)
        stop_pub = node.create_publisher(StopSequence, '/glory/stop_sequence', 10)
        self.relay = HoldingRelay(tmp_path / 'tx')
        self.planner = PlannerThread(self.pub, stop_pub, stop)

    def bridge(self, sim: bool = False):
        args = ['-r', '/clock:=/base_clock'] if sim else None
        # long frames more often than the default 1 s, so that some stop frames are long
        params = {'port': str(self.tmp / 'tx'), 'use_sim_time': sim, 'sync_period': 0.2}
        params['frame_clock'] = 'ros' if sim else 'system'
        b = self.start_node(BRIDGE, ros_args=args, params={**params, **NO_DROP, **self.params})
        b.wait_log('open at')
        wait_for(lambda: self.pub.get_subscription_count() >= 1, 15)
        return b

    def emulator(self, sim: bool = False):
        e = self.start_node(
            EMULATOR,
            params={
                'create_pty': True,
                'pty_link': str(self.tmp / 'rx'),
                'use_sim_time': sim,
                'rtc_world': 'ros' if sim else 'system',
                **self.params,
            },
        )
        e.wait_log('pty ready')
        self.relay.connect(self.tmp / 'rx')
        # its diagnostics reach this reader before anything is delivered: a period published
        # before the match is lost (volatile), and with it the line that names a refusal
        # (CI at load ~10: the refusal counted, its message never seen)
        n = len(self.diags)
        wait_for(
            lambda: any(st.name == EMU for m in self.diags.messages[n:] for st in m.status), 60
        )
        return e

    def emu(self) -> dict[str, str]:
        return diag_values(self.diags, EMU) or {}

    def record(self, nbytes: int, until=None) -> bytes:
        """Hold the link while the planner commands until ``nbytes`` were kept (and
        ``until(bytes)`` holds); the bytes, once the bridge fell silent."""
        self.relay.hold()
        self.planner.running.set()
        done = until or (lambda data: True)
        wait_for(lambda: len(self.relay.held) >= nbytes and done(bytes(self.relay.held)), 30)
        self.planner.running.clear()
        wait_for(lambda: time.monotonic() - self.relay.last_byte > 0.3, 10)
        return bytes(self.relay.held)

    def deliver_late(self, data: bytes, late: float) -> dict[str, str]:
        """Deliver ``data`` once its last byte is ``late`` s old; the emulator's diagnostics
        once it has read them."""
        wait_for(lambda: time.monotonic() - self.relay.last_byte > late, late + 10)
        before = int(self.emu().get('bytes_in', 0))
        self.relay.release(data)
        return wait_for(
            lambda: int((v := self.emu()).get('bytes_in', 0)) >= before + len(data) and v, 15
        )

    def live(self, steps: int = 20) -> float:
        """Forward and command until ``steps`` more moving steps came back; seconds it took."""
        n, t0 = moving(self.applied), time.monotonic()
        self.relay.forward()
        self.planner.running.set()
        wait_for(lambda: moving(self.applied) >= n + steps, 20)
        return time.monotonic() - t0

    def close(self) -> None:
        self.planner.close()
        self.relay.close()


@pytest.mark.slow
def test_recorded_and_held_frames_and_a_held_stop_frame_execute_nothing(
    start_node, ros_node, tmp_path
):
    rig = Rig(start_node, ros_node, tmp_path, STOP)
    try:
        rig.bridge()
        # 1. Recorded while the robot is off, played into it at power-up (>= 1 s old).
        recording = rig.record(1500)
        rig.emulator()
        v = rig.deliver_late(recording, 1.0)
        assert moving(rig.applied) == 0 and int(v['stale_time']) >= 1, v
        wait_for(lambda: said(rig, "older than the robot's clock allows (held back"), 15)
        rig.live()  # the live bridge is followed at once
        # 2. Frames held back by the relay, delivered 1 s and 4 s late.
        for late in (1.0, 4.0):
            held = rig.record(700)  # about 2 s of traffic
            n, old = moving(rig.applied), int(rig.emu()['stale_time'])
            v = rig.deliver_late(held, late)
            assert moving(rig.applied) == n and int(v['stale_time']) > old, (late, v)
            rig.live()
        # 3. A held stop frame (long, so that an unsynced robot would take it) delivered 2 s
        # late, the link silent after it: the robot ran the live sequence once on its watchdog
        # when the jam began, and runs no other.
        held = rig.record(700, until=long_stop_frames)
        runs = wait_for(lambda: int((v := rig.emu())['stop_runs']) >= 1 and v, 10)['stop_runs']
        stops = long_stop_frames(held)
        old = int(rig.emu()['stale_time'])
        v = rig.deliver_late(stops[0], 2.0)
        v = wait_for(lambda: int((v := rig.emu())['stale_time']) > old and v, 10)
        assert v['stop_runs'] == runs and v['mcu_state'] == 'HOLDING'
    finally:
        rig.close()


class SimClocks:
    """Publishes /clock (the robot's world) and /base_clock (the bridge's) at the real rate;
    ``jump`` moves both, ``step_base`` the base station's alone."""

    def __init__(self, node) -> None:
        self.world = node.create_publisher(Clock, '/clock', 10)
        self.base = node.create_publisher(Clock, '/base_clock', 10)
        self.t0, self.offset, self.base_offset = time.monotonic(), float(T0), 0.0
        self._quit = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    @staticmethod
    def _msg(t: float) -> Clock:
        sec = int(t)
        return Clock(clock=Time(sec=sec, nanosec=int((t - sec) * 1e9)))

    def _run(self) -> None:
        while not self._quit.wait(0.005):
            t = time.monotonic() - self.t0 + self.offset
            self.world.publish(self._msg(t))
            self.base.publish(self._msg(t + self.base_offset))

    def close(self) -> None:
        self._quit.set()
        self._thread.join(2.0)


@pytest.mark.slow
def test_an_hour_late_refused_and_a_restart_and_a_clock_step_get_through_in_2_s(
    start_node, ros_node, tmp_path
):
    clocks = SimClocks(ros_node.node)
    rig = Rig(start_node, ros_node, tmp_path)
    try:
        bridge = rig.bridge(sim=True)
        rig.emulator(sim=True)
        rig.live()
        # 1. Held back, then an hour passes (the simulated clock, for everyone): refused.
        held = rig.record(700)
        n, old = moving(rig.applied), int(rig.emu()['stale_time'])
        clocks.offset += 3600.0
        v = rig.deliver_late(held, 0.5)
        assert moving(rig.applied) == n and int(v['stale_time']) > old, v
        assert rig.live() < 5.0  # the bridge, an hour later too, is followed
        # 2. The base station's clock steps +5 s: through within 2 s, and said.
        jumps = int(rig.emu()['clock_jumps'])
        clocks.base_offset += 5.0
        t = rig.live(5)
        assert t < 2.0, t
        v = wait_for(lambda: int((v := rig.emu())['clock_jumps']) > jumps and v, 5)
        assert 4.9e6 < int(v['last_jump_us']) < 5.1e6
        wait_for(lambda: said(rig, "the robot's clock followed the base station's forward"), 15)
        # 3. The bridge restarts (killed, started again: its counter file kept).
        rig.planner.running.set()
        bridge.signal(9)
        bridge.popen.wait(10)
        rig.bridge(sim=True)
        first = rig.relay.last_byte
        wait_for(lambda: rig.relay.last_byte > first, 15)  # its first frames
        t0, n = rig.relay.last_byte, moving(rig.applied)
        wait_for(lambda: moving(rig.applied) > n, 5)
        assert time.monotonic() - t0 < 2.0
        assert rig.emu()['ahead_time'] == '0'  # nothing was refused for its time
    finally:
        rig.close()
        clocks.close()
