"""Planner loss with the bridge alive (issue 13 §1), pure and with injected time.

The real transmitter (TxScheduler + V2Framer), the air at the link's byte rate, and the real
receiver (StreamDecoderV2 + McuV2): the planner commands at 100 steps/s and renews its stop
sequence at the times given, then dies; the bridge lives on. Asserted: the robot runs the
last sequence within the watchdog time and then holds; with a stale or no sequence it holds;
once the planner is silent nothing at all goes on the air (the robot's watchdog decides).

The defect this pins (it failed before the fix): the planner's last renewal came 0.85 s
before it died (renewals are 0.5 s of simulated time plus the computation, later under load).
The bridge went on with heartbeats and, at the next stop frame more than ``stop_timeout``
after that renewal, sent a clear; the clear reached the robot before its step watchdog fired
(0.3 s after the last step), so the watchdog found no sequence and the ball kept rolling on a
plain hold.
"""

from __future__ import annotations

from glory_radio.framers import V2Framer
from glory_radio.keys import LinkKey
from glory_radio.link import TxOptions, TxScheduler
from glory_radio.mcu_v2 import McuState, McuV2, McuV2Options, Reason
from glory_radio.nvstore import TxCounter
from glory_radio.protocol_v2 import FrameKind, StreamDecoderV2
import pytest

KEY = LinkKey(bytes(range(16)))
CRUISE = (0, 1, 0, 0)
HOLD = (0, 0, 0, 0)
STEP = 0.01  # s: the planner's step period (100 steps/s)


def stop_sequence(n_brake: int) -> list[tuple[int, int, int, int]]:
    """A stop sequence of the planner's shape: braking steps, then rest."""
    return [(0, -1, 0, 0)] * n_brake + [HOLD] * 10


class Graph:
    """Planner -> bridge scheduler -> air (byte rate) -> receiver, on one injected clock."""

    def __init__(self, **tx) -> None:
        self.opts = TxOptions(**tx)
        self.ms = 0  # the clock, in 1 ms ticks (the counters: its 10 ms ticks)
        self.tx = TxScheduler(
            self.opts,
            0.0,
            V2Framer(KEY, TxCounter(None, wall_us=lambda: self.ms * 1000), self.opts.sync_period),
        )
        self.tx.set_connected(True, 0.0)
        self.mcu = McuV2(KEY, McuV2Options(), None, 0)
        self.dec = StreamDecoderV2()
        self.air: list[tuple[float, bytes]] = []  # (time its last byte arrives, bytes)
        self.air_free = 0.0
        self.written: list[tuple[float, bytes]] = []
        self.received = []  # (time, frame)
        self.applied = []

    def run(
        self,
        until: float,
        commands: tuple[float, float] = (0.0, 0.0),
        renewals: dict[float, list] | None = None,
        status=CRUISE,
    ) -> None:
        """Advance to ``until`` [s]: a command every STEP in ``commands`` = (from, to) (the
        planner dies at ``to``), the stop sequences of ``renewals`` at their times."""
        pending = sorted((renewals or {}).items())
        k = 0
        while self.ms <= round(until * 1000):
            t = self.ms / 1000
            while commands[0] + k * STEP <= t + 1e-9 and commands[0] + k * STEP < commands[1]:
                self.tx.offer(status, t)
                k += 1
            while pending and pending[0][0] <= t:
                self.tx.set_stop(pending.pop(0)[1], t)
            while (data := self.tx.poll(t)[0]) is not None:
                self.written.append((t, data))
                self.air_free = max(self.air_free, t) + len(data) / self.opts.bytes_per_s
                self.air.append((self.air_free, data))
            t_us = round(t * 1e6)
            while self.air and self.air[0][0] <= t:
                for f in self.dec.feed(self.air.pop(0)[1]):
                    self.mcu.on_frame(f, t_us)
                    self.received.append((t, f))
            self.applied += self.mcu.tick(t_us)
            self.ms += 1

    def after(self, t: float, reason: Reason | None = None):
        return [
            a for a in self.applied if a.t_us >= t * 1e6 and (reason is None or a.reason == reason)
        ]


KILL = 1.75  # s: the planner dies (SIGKILL): no command, no renewal after it


@pytest.mark.parametrize(
    ('previous', 'last_renewal'), [(0.5, 1.7), (0.5, 1.45), (0.5, 0.9), (0.75, 0.8)]
)
def test_the_robot_runs_the_last_stop_sequence_when_the_planner_dies(previous, last_renewal):
    """The planner dies 0.05 s, 0.3 s, 0.85 s (a late renewal: the defect as seen) and 0.95 s
    after its last renewal; in the last case the renewal before it came 50 ms earlier, so
    the stop frames run 75 ms behind the renewal (at most one per stop_period / 4) and one is
    due just after stop_timeout, before the bridge's own silence: it must not clear."""
    g = Graph()
    last = stop_sequence(40)
    g.run(
        4.0, (0.0, KILL), {0.0: stop_sequence(20), previous: stop_sequence(30), last_renewal: last}
    )
    stop = g.after(KILL, Reason.STOP)
    assert g.mcu.stats.stop_runs == 1, 'the watchdog found no sequence: a plain hold'
    assert [a.directions for a in stop] == last  # the last one, whole, once
    # within the watchdog time: the last step reaches the robot about 30 ms after the death
    # (batching and air time), the step watchdog fires watchdog_timeout later
    assert stop[0].t_us <= (KILL + 0.03 + 0.3 + 0.02) * 1e6
    rest = g.after(stop[-1].t_us * 1e-6 + 1e-6)
    assert [(a.directions, a.reason) for a in rest] == [(HOLD, Reason.WATCHDOG)]
    assert g.mcu.state == McuState.HOLDING


def test_once_the_planner_is_silent_the_bridge_sends_nothing_and_the_robot_trips():
    g = Graph()
    g.run(4.0, (0.0, KILL), {0.0: stop_sequence(20), 0.9: stop_sequence(40)})
    last_write = g.written[-1][0]
    assert last_write <= KILL + g.opts.command_timeout  # no heartbeat, no stop frame, no clear
    assert not [f for _, f in g.received if f.kind == FrameKind.STOP and not f.codes]
    assert g.tx.stats.planner_silences == 1 and g.tx.stats.stop_clears_sent == 0
    assert g.mcu.stats.watchdog_trips == 1  # the robot decided on its own
    assert g.tx.poll(10.0) == (None, float('inf'))


def test_a_stale_sequence_is_cleared_while_the_planner_commands_and_the_robot_holds():
    """The planner commands on but stopped renewing 1.5 s before it died: stale."""
    g = Graph()
    g.run(4.0, (0.0, KILL), {0.0: stop_sequence(20), 0.25: stop_sequence(30)})
    assert g.tx.stats.stop_clears_sent == 1
    assert g.mcu.stats.stop_runs == 0 and g.after(KILL, Reason.STOP) == []
    assert [(a.directions, a.reason) for a in g.after(KILL + 0.05)] == [(HOLD, Reason.WATCHDOG)]


def test_without_a_sequence_the_robot_holds_when_the_planner_dies():
    g = Graph()
    g.run(3.0, (0.0, KILL))
    assert g.mcu.stats.stop_runs == 0
    assert [(a.directions, a.reason) for a in g.after(KILL + 0.05)] == [(HOLD, Reason.WATCHDOG)]
    assert g.mcu.state == McuState.HOLDING


def test_a_planner_that_comes_back_is_followed_at_once_with_a_long_frame():
    g = Graph()
    g.run(3.0, (0.0, KILL), {0.0: stop_sequence(20)})
    assert g.mcu.state == McuState.HOLDING  # its watchdog fired: unsynced
    n = len(g.received)
    g.run(3.5, (3.2, 3.5), status=(0, 0, 1, 0))
    first = g.received[n][1]
    assert first.counter is not None  # a long frame: the robot resynchronises on it
    back = g.after(3.2, Reason.STEP)
    assert back and back[0].t_us <= 3.25e6 and {a.directions for a in back} == {(0, 0, 1, 0)}
    assert g.mcu.stats.unsynced == 0 and g.mcu.state == McuState.RUNNING


def test_a_new_sequence_reaches_the_robot_at_the_next_gap_between_batches():
    """Not up to a stop_period after the previous stop frame: the robot's copy is fresh."""
    g = Graph()
    g.run(2.0, (0.0, 2.0), {0.0: stop_sequence(20), 0.62: stop_sequence(30)})
    got = [t for t, f in g.received if f.kind == FrameKind.STOP and len(f.codes) == 40]
    assert got and got[0] - 0.62 < 0.15
