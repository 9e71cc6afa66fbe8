"""Node-level tests with real processes: bridge -> real pty -> emulator, port failures.

Protocol v2 (the default) unless a test says v1. Timing is never asserted, and nothing waits
on a fixed sleep: only counts and contents, and conditions (the machine is shared).
Over 500 lines because every failure of the two nodes named in the radio issues has its
process-level test here, sharing one set of helpers (probe, taps, ptys).
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path
import select
import threading
import time
import tty

from diagnostic_msgs.msg import DiagnosticArray
from glory_common.qos import COMMANDS as COMMANDS_QOS
from glory_msgs.msg import MotorCommand, StopSequence
from glory_radio.keys import ensure_key_file, load_key_file
from glory_radio.mcu_v2 import FrameOutcome, McuV2, McuV2Options
from glory_radio.protocol import StreamDecoder
from glory_radio.protocol_v2 import FrameKind, StreamDecoderV2
from glory_radio.robot_clock import SystemRtc
from glory_testing import script_path, wait_for
import numpy as np
import pytest

pytestmark = pytest.mark.slow

BRIDGE = script_path('glory_radio', 'radio_bridge_node.py')
# Where a test asserts exact contents, the drop policy (tested in the overload test and in
# test_link.py) must not act when the shared machine stalls the bridge for > max_age.
NO_DROP = {'queue_depth': 1000, 'max_age': 60.0}
# Likewise a generous watchdog: a loaded machine can stall a process for > 0.3 s, and a
# spurious (correct!) watchdog hold would break an exact comparison.
SLACK = {'watchdog_timeout': 2.0}
EMULATOR = script_path('glory_radio', 'mcu_emulator.py')
# Diagnostics often, so that conditions on them are met quickly.
FAST_DIAG = {'diagnostics_period': 0.2}


@pytest.fixture
def key(tmp_path):
    """Both ends' key: a throwaway key file (as the simulated profiles make one)."""
    path = ensure_key_file(tmp_path / 'radio.key')
    return {'key_file': str(path), **FAST_DIAG}


def planner_steps(n: int, seed: int) -> list[list[int]]:
    """Random statuses without 1 <-> -1 reversals between consecutive steps."""
    rng = np.random.default_rng(seed)
    d = rng.integers(-1, 2, size=(n, 4))
    d[1:][d[1:] * d[:-1] == -1] = 0
    return d.tolist()


def diag_values(collector, name: str) -> dict[str, str] | None:
    """Key/values of the newest DiagnosticStatus called ``name``, or None."""
    for msg in reversed(collector.messages):
        for status in msg.status:
            if status.name == name:
                return {kv.key: kv.value for kv in status.values} | {
                    '_message': status.message,
                    '_level': str(
                        status.level[0] if isinstance(status.level, bytes) else status.level
                    ),
                }
    return None


def endpoints(ros_node):
    """The test's ends of the topics, created before the nodes start (discovery time)."""
    applied = ros_node.collect(MotorCommand, '/glory/mcu/applied', COMMANDS_QOS)
    diags = ros_node.collect(DiagnosticArray, '/diagnostics')
    pub = ros_node.node.create_publisher(MotorCommand, '/glory/motor_cmd', COMMANDS_QOS)
    return applied, diags, pub


def wait_matched(pub, applied=None, diags=None) -> int:
    """Wait until the path is open end to end; returns how many applied messages to skip.

    Our reliable publisher delivers everything it publishes once it has matched the bridge's
    subscription. The emulator's publisher may match our collector later than we see it
    (discovery is per side), so with ``applied`` we send hold steps until one comes back and
    the emulator's count shows nothing else in flight.
    """
    wait_for(lambda: pub.get_subscription_count() >= 1, 15)
    if applied is None:
        return 0
    wait_for(lambda: applied.subscription.get_publisher_count() >= 1, 15)

    def probe():
        msg = MotorCommand()
        msg.seq = 0
        pub.publish(msg)
        try:
            applied.wait(1, timeout=1.0)
        except TimeoutError:
            return False
        return True

    wait_for(probe, 30, 0.0)

    def settled():
        v = diag_values(diags, 'glory_radio: mcu_emulator')
        return v and int(v['applied']) == applied.messages[-1].seq + 1

    wait_for(settled, 15)
    return len(applied.messages)


class V2Tap:
    """Reads v2 frames as the robot would (authenticated), keeps the accepted ones."""

    def __init__(self, key_file: str) -> None:
        self.decoder = StreamDecoderV2()
        key = load_key_file(key_file)
        self.mcu = McuV2(key, McuV2Options(playout_depth=1000), None, 0, SystemRtc())
        self.frames = []

    def feed(self, data: bytes) -> list:
        t = int(time.monotonic() * 1e6)
        new = []
        for f in self.decoder.feed(data):
            if self.mcu.on_frame(f, t) == FrameOutcome.ACCEPTED:
                new.append(f)
        self.frames += new
        return new

    def steps(self) -> list[list[int]]:
        from glory_radio.protocol import DIRECTIONS_OF_CODE

        return [
            list(DIRECTIONS_OF_CODE[c])
            for f in self.frames
            if f.kind == FrameKind.STEPS
            for c in f.codes
        ]


def publish_steps(pub, steps, period: float) -> None:
    for i, s in enumerate(steps):
        msg = MotorCommand()
        msg.seq = i
        msg.direction = s
        pub.publish(msg)
        time.sleep(period)


HOLD = [0, 0, 0, 0]


class Planner:
    """A live planner as the bridge sees it (a thread): one hold command every ``period``
    and, if given, the stop sequence ``stop`` again every 0.3 s, stamped with the time it was
    "computed" (``clock``'s now, the bridge judges its age by it), until the ``with`` block
    ends: then it is silent, as a killed planner."""

    def __init__(self, pub, period: float = 0.01, stop_pub=None, stop=None, clock=None) -> None:
        self.pub, self.period, self.stop_pub, self.stop = pub, period, stop_pub, stop
        self.clock = clock
        self._quit = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        seq, last_stop = 0, -1.0
        while not self._quit.is_set():
            if self.stop is not None and time.monotonic() - last_stop >= 0.3:
                msg = StopSequence()
                msg.header.stamp = self.clock.now().to_msg()
                msg.direction = [d for s in self.stop for d in s]
                self.stop_pub.publish(msg)
                last_stop = time.monotonic()
            cmd = MotorCommand()
            cmd.seq = seq
            cmd.direction = HOLD
            self.pub.publish(cmd)
            seq += 1
            self._quit.wait(self.period)

    def __enter__(self) -> Planner:
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._quit.set()
        self._thread.join(5.0)


class Pty:
    """A pseudo-terminal pair owned by the test, its slave reachable through a symlink; reads
    v2 frames authenticated with ``key_file`` (v1 frames without)."""

    def __init__(self, link: Path, key_file: str | None = None) -> None:
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        tmp = link.with_suffix('.tmp')
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        tmp.symlink_to(os.ttyname(self.slave))
        os.replace(tmp, link)
        self.decoder = V2Tap(key_file) if key_file else StreamDecoder()

    def read_frames(self, timeout: float = 0.1) -> list:
        frames = []
        end = time.monotonic() + timeout
        while (left := end - time.monotonic()) > 0:
            ready, _, _ = select.select([self.master], [], [], left)
            if ready:
                frames += self.decoder.feed(os.read(self.master, 4096))
        return frames

    def steps(self) -> list[list[int]]:
        self.read_frames(0.05)
        return self.decoder.steps()

    def close(self) -> None:
        os.close(self.slave)
        os.close(self.master)


def start_pair(start_node, link, key, emu=None, bridge=None, bridge_args=None):
    """The emulator on its own pty and the bridge writing to it (both v2 with ``key``)."""
    e = start_node(
        EMULATOR, params={'create_pty': True, 'pty_link': str(link), **SLACK, **key, **(emu or {})}
    )
    e.wait_log('pty ready')
    b = start_node(
        BRIDGE,
        ros_args=bridge_args,
        params={'port': str(link), **NO_DROP, **key, **(bridge or {})},
    )
    b.wait_log('open at')
    return e, b


def test_bridge_pty_emulator_applies_exactly_what_was_published(
    start_node, ros_node, tmp_path, key
):
    applied, diags, pub = endpoints(ros_node)
    link = tmp_path / 'radio'
    # The shipped defaults file, with overrides after it (later arguments win).
    config = BRIDGE.parents[1] / 'config' / 'radio_bridge.yaml'
    start_pair(start_node, link, key, bridge_args=['--params-file', str(config)])
    skip = wait_matched(pub, applied, diags)
    base = applied.messages[-1].seq + 1
    steps = planner_steps(150, seed=3)
    # 50 steps/s: a fraction of the link budget, so nothing may be dropped (and steps 20 ms
    # apart are mostly sent one per frame: batch_gap is 15 ms; batching: test_link.py).
    publish_steps(pub, steps, 0.02)
    got = applied.wait(skip + len(steps), timeout=20)[skip:]
    assert [list(m.direction) for m in got] == steps
    assert [m.seq - base for m in got] == list(range(len(steps)))
    # The bridge and the emulator report consistent counts.
    b = wait_for(
        lambda: (
            (v := diag_values(diags, 'glory_radio: radio_bridge'))
            and int(v['steps_sent']) == skip + len(steps)
            and v
        ),
        10,
    )
    assert b['port_state'] == 'open' and int(b['dropped']) == 0
    assert b['protocol_version'] == '2' and b['authenticated'] == 'True'
    e = wait_for(
        lambda: (
            (v := diag_values(diags, 'glory_radio: mcu_emulator'))
            and int(v['steps']) == skip + len(steps)
            and v
        ),
        10,
    )
    assert int(e['mac_fail']) == 0 and int(e['stale_counter']) == 0
    assert int(e['refused_reversal']) == 0 and int(e['nv_writes']) >= 1
    assert e['key_id'] == b['key_id'] and e['_level'] == '0'


def test_malformed_command_is_refused_counted_and_not_sent(start_node, ros_node, tmp_path, key):
    applied, diags, pub = endpoints(ros_node)
    link = tmp_path / 'radio'
    pty = Pty(link, key['key_file'])
    try:
        bridge = start_node(
            BRIDGE, params={'port': str(link), 'heartbeat_period': 5.0, **NO_DROP, **key}
        )
        bridge.wait_log('open at')
        wait_matched(pub)
        steps = [[1, 0, 0, 0], [2, 0, 0, 0], [0, -1, 0, 0], [0, 0, -5, 1], [0, 0, 1, 1]]
        publish_steps(pub, steps, 0.02)
        msg = MotorCommand()
        msg.seq = 9  # after seq 4: the planner's numbering jumped (5..8 never arrived)
        pub.publish(msg)
        wait_for(lambda: len(pty.steps()) >= 4, 15)
        assert pty.steps() == [[1, 0, 0, 0], [0, -1, 0, 0], [0, 0, 1, 1], [0, 0, 0, 0]]
        wait_for(
            lambda: (
                (v := diag_values(diags, 'glory_radio: radio_bridge'))
                and int(v['refused_malformed']) == 2
                and int(v['cmd_seq_jumps']) == 1
            ),
            10,
        )
        bridge.wait_log('refused MotorCommand seq=1')
        assert bridge.alive()
    finally:
        pty.close()


def test_missing_port_at_start_then_lost_mid_run_and_back(start_node, ros_node, tmp_path, key):
    applied, diags, pub = endpoints(ros_node)
    link = tmp_path / 'radio'
    bridge = start_node(
        BRIDGE,
        params={'port': str(link), 'reconnect_min': 0.1, 'reconnect_max': 0.4, **NO_DROP, **key},
    )
    bridge.wait_log(f"cannot open radio port '{link}'")
    v = wait_for(lambda: diag_values(diags, 'glory_radio: radio_bridge'), 10)
    assert v['port_state'] == 'missing' and v['_level'] == '2'
    assert bridge.alive()
    wait_matched(pub)
    # The port appears: the bridge opens it and the steps flow (nothing while no command
    # comes: a silent planner gets nothing sent).
    pty = Pty(link, key['key_file'])
    try:
        bridge.wait_log('open at')
        assert pty.read_frames(0.3) == []
        publish_steps(pub, [[1, 1, 0, 0]] * 5, 0.02)
        wait_for(lambda: len(pty.steps()) >= 5, 10)
    finally:
        pty.close()
    # Unplugged mid-run: the next write fails, the bridge keeps running and retries.
    os.unlink(link)
    publish_steps(pub, [[0, 0, 0, 1]] * 3, 0.02)
    bridge.wait_log('lost')
    wait_for(
        lambda: (
            (v := diag_values(diags, 'glory_radio: radio_bridge')) and v['port_state'] != 'open'
        ),
        10,
    )
    publish_steps(pub, [[0, 0, 0, 1]] * 3, 0.02)
    assert bridge.alive()
    # Plugged back in: it reconnects (a long frame first) and resumes with fresh steps only.
    pty = Pty(link, key['key_file'])
    try:
        wait_for(
            lambda: (
                (v := diag_values(diags, 'glory_radio: radio_bridge'))
                and v['port_state'] == 'open'
                and int(v['reconnects']) >= 1
            ),
            15,
        )
        publish_steps(pub, [[-1, 0, 0, 0]] * 4, 0.02)
        wait_for(lambda: len(pty.steps()) >= 4, 10)
        assert pty.steps() == [[-1, 0, 0, 0]] * 4
    finally:
        pty.close()
    assert bridge.alive()


@pytest.mark.parametrize(
    'script', [BRIDGE, EMULATOR, script_path('glory_radio', 'radio_channel.py')]
)
def test_help_exits_zero(script):
    import subprocess
    import sys

    out = subprocess.run(
        [sys.executable, str(script), '--help'], capture_output=True, text=True, timeout=60
    )
    assert out.returncode == 0
    assert 'usage' in out.stdout and ('port' in out.stdout or '--in' in out.stdout)


def is_subsequence(sub: list, seq: list) -> bool:
    it = iter(seq)
    return all(any(x == y for y in it) for x in sub)


def test_overload_drops_oldest_and_accounts_for_every_step(start_node, ros_node, tmp_path, key):
    """Commands far above a slow link's budget: the bridge sends at most the budget, drops
    (counted) the rest, and what the emulator executes is an in-order subsequence of what was
    sent. The link is made slow (620 bit/s, ~41 steps/s) so that the overload does not depend
    on how fast this machine publishes."""
    applied, diags, pub = endpoints(ros_node)
    link = tmp_path / 'radio'
    start_pair(
        start_node, link, key, bridge={'link_bitrate': 620.0, 'queue_depth': 8, 'max_age': 0.1}
    )
    skip = wait_matched(pub, applied, diags)
    # The bridge's counts before the bursts, once its queue is empty: a probe of wait_matched
    # that the slow link dropped as too old is offered and dropped, but never applied
    base = wait_for(
        lambda: (
            (v := diag_values(diags, 'glory_radio: radio_bridge'))
            and int(v['queued']) == 0
            and int(v['offered']) >= skip
            and v
        ),
        60,
    )
    b_offered, b_sent, b_dropped = (int(base[k]) for k in ('offered', 'steps_sent', 'dropped'))
    b_overflow, b_refused = int(base['dropped_overflow']), int(base['refused_malformed'])
    # Steps with a unique pattern per index (no reversals: 0 -> +-1 -> 0 ...).
    steps = [[(i % 3) - 1 if i % 2 else 0, 0, 1 if i % 2 else 0, 0] for i in range(600)]
    t0 = time.monotonic()
    for i in range(0, len(steps), 100):
        for s in steps[i : i + 100]:
            msg = MotorCommand()
            msg.direction = s
            pub.publish(msg)
        # Next burst once the bridge has taken this one (a condition, not a sleep).
        wait_for(
            lambda i=i: (
                (v := diag_values(diags, 'glory_radio: radio_bridge'))
                and int(v['offered']) >= b_offered + i + 100
            ),
            20,
        )
    elapsed = time.monotonic() - t0

    def settled():
        v = diag_values(diags, 'glory_radio: radio_bridge')
        return (
            v
            if v and int(v['offered']) == b_offered + len(steps) and int(v['queued']) == 0
            else None
        )

    v = wait_for(settled, 60)  # the 1 Hz diagnostics of a loaded machine
    sent, dropped = int(v['steps_sent']) - b_sent, int(v['dropped']) - b_dropped
    assert sent + dropped + int(v['refused_malformed']) - b_refused == len(steps)
    assert dropped > 0 and int(v['dropped_overflow']) > b_overflow
    wait_for(
        lambda: (
            (e := diag_values(diags, 'glory_radio: mcu_emulator'))
            and int(e['steps']) == skip + sent
            and len(applied) == skip + sent
        ),
        20,
    )
    got = [list(m.direction) for m in applied.messages[skip:]]
    assert is_subsequence(got, steps)
    # Pacing: the link never carries more than its budget (an upper bound holds on any load).
    budget = float(v['max_step_rate'])
    print(f'offered {len(steps)} in {elapsed:.2f} s, sent {sent}, dropped {dropped}, {budget=}')
    assert sent <= budget * (elapsed + 1.0) + 10


def bridge_noticed_silence(bridge, diags) -> dict[str, str]:
    """The bridge logged the planner's silence and reports it (WARN); its diagnostics."""
    bridge.wait_log('no command from the planner')
    b = wait_for(
        lambda: (
            (b := diag_values(diags, 'glory_radio: radio_bridge'))
            and b['planner_silent'] == 'True'
            and b
        ),
        10,
    )
    assert b['_level'] == '1' and 'planner silent' in b['_message']
    return b


def test_emulator_holds_when_the_bridge_dies_and_follows_a_restarted_one(
    start_node, ros_node, tmp_path, key
):
    applied, diags, pub = endpoints(ros_node)
    link = tmp_path / 'radio'
    emu, bridge = start_pair(start_node, link, key, emu={'watchdog_timeout': 1.0})
    skip = wait_matched(pub, applied, diags)
    publish_steps(pub, [[0, 1, 0, 0]] * 5, 0.02)
    applied.wait(skip + 5)
    # The commands stopped (the planner is silent): the bridge sends nothing, so the
    # emulator's watchdog holds (once) although the bridge lives; it says so on /diagnostics.
    got = applied.wait(skip + 6, timeout=10)[skip:]
    assert [list(m.direction) for m in got] == [[0, 1, 0, 0]] * 5 + [HOLD]
    v = wait_for(
        lambda: (
            (v := diag_values(diags, 'glory_radio: mcu_emulator'))
            and int(v['watchdog_trips']) == 1
            and v
        ),
        10,
    )
    assert v['mcu_state'] == 'HOLDING'
    bridge_noticed_silence(bridge, diags)
    bridge.stop()  # the bridge dies too: nothing more (the robot holds already)
    assert len(applied) == skip + 6
    # A new bridge: its counter resumes above the old one (counter file), a long frame first.
    bridge2 = start_node(BRIDGE, params={'port': str(link), **NO_DROP, **key})
    bridge2.wait_log('open at')
    wait_matched(pub)
    publish_steps(pub, [[0, 0, 1, 0]] * 3, 0.02)
    got = applied.wait(skip + 9, timeout=10)[skip:]
    assert [list(m.direction) for m in got[6:]] == [[0, 0, 1, 0]] * 3
    assert int(diag_values(diags, 'glory_radio: mcu_emulator')['stale_counter']) == 0


def ran_stop(diags) -> dict[str, str]:
    """Wait until the emulator ran the 5-step stop sequence once and holds (one watchdog trip:
    the link went silent); its diagnostics."""
    e = wait_for(
        lambda: (
            (v := diag_values(diags, 'glory_radio: mcu_emulator'))
            and int(v['stop_runs']) >= 1
            and int(v['stop_steps']) >= 5
            and v['mcu_state'] == 'HOLDING'
            and v
        ),
        15,
    )
    assert int(e['stop_runs']) == 1 and int(e['stop_steps']) == 5
    assert int(e['watchdog_trips']) == 1
    return e


@pytest.mark.parametrize('victim', ['bridge', 'planner'])
def test_stop_sequence_runs_on_the_robot_when_the_bridge_or_the_planner_dies(
    start_node, ros_node, tmp_path, key, victim
):
    """A synthetic stop sequence sent ahead by a live planner (holds at the step rate, the
    sequence renewed); then the bridge is killed, or the planner falls silent with the bridge
    alive (issue 13: the bridge notices, sends nothing more, no heartbeat, no clear). Either
    way the robot runs the sequence, then holds."""
    applied, diags, pub = endpoints(ros_node)
    stop_pub = ros_node.node.create_publisher(StopSequence, '/glory/stop_sequence', 10)
    link = tmp_path / 'radio'
    emu, bridge = start_pair(start_node, link, key, emu={'watchdog_timeout': 1.0})
    wait_matched(pub, applied, diags)
    wait_for(lambda: stop_pub.get_subscription_count() >= 1, 15)
    stop = [[0, -1, 0, 0]] * 3 + [HOLD] * 2
    with Planner(pub, 0.01, stop_pub, stop, ros_node.node.get_clock()):
        wait_for(
            lambda: int(diag_values(diags, 'glory_radio: mcu_emulator')['stop_frames']) >= 1, 15
        )
        applied.wait(len(applied) + 10)  # its holds reach the robot
        if victim == 'bridge':
            bridge.signal(9)  # killed: no clean shutdown, the link just goes silent
            ran_stop(diags)
    ran_stop(diags)  # (planner: it is silent from here on, the bridge lives)
    got = [list(m.direction) for m in applied.messages]
    i = max(k for k, d in enumerate(got) if d == stop[0]) - 2
    # the sequence, its hold, and (a 1 s watchdog outlasts this short sequence) maybe the
    # link watchdog's hold once the bridge fell silent
    assert got[i : i + 6] == stop + [HOLD] and set(map(tuple, got[i + 6 :])) <= {tuple(HOLD)}
    if victim == 'planner':
        b = bridge_noticed_silence(bridge, diags)
        assert int(b['stop_clears_sent']) == 0 and bridge.alive()


def test_emulator_with_missing_port_stays_up_and_reports(start_node, ros_node, tmp_path, key):
    applied, diags, pub = endpoints(ros_node)
    missing = tmp_path / 'no_such_tty'
    emu = start_node(EMULATOR, params={'port': str(missing), 'reconnect_max': 0.5, **key})
    emu.wait_log(f"cannot open port '{missing}'")
    v = wait_for(lambda: diag_values(diags, 'glory_radio: mcu_emulator'), 10)
    assert v['port_state'] == 'missing' and 'No such file' in v['_message']
    assert emu.alive()


@pytest.mark.parametrize(
    ('script', 'params', 'names'),
    [
        (BRIDGE, {'crc': 'md5'}, "'crc'"),
        (BRIDGE, {'diagnostics_period': 0.0}, "'diagnostics_period'"),
        (EMULATOR, {'diagnostics_period': 0}, "'diagnostics_period'"),
        (BRIDGE, {'baud': 0}, "'baud'"),
        (BRIDGE, {'batch_steps': 11}, "'batch_steps'"),
        (EMULATOR, {'watchdog_timeout': 'soon'}, "'watchdog_timeout'"),
        (BRIDGE, {'key_file': '/nonexistent/radio.key'}, 'key_file'),
        (EMULATOR, {'key_file': '/nonexistent/radio.key'}, 'key_file'),
        (BRIDGE, {'no_such_parameter': 1}, "'no_such_parameter'"),
    ],
)
def test_invalid_parameter_exits_2_with_one_line_naming_it(
    start_node, tmp_path, script, params, names
):
    key_file = ensure_key_file(tmp_path / 'k')
    node = start_node(script, params={'key_file': str(key_file), **params})
    node.popen.wait(60)
    assert node.popen.returncode == 2, node.log()
    lines = [ln for ln in node.log().splitlines() if names in ln]
    assert lines and 'Traceback' not in node.log(), node.log()


@pytest.mark.parametrize(
    ('setup', 'reason'),
    [
        ('short', '32 hexadecimal digits'),
        ('0644', 'readable or writable by group or others (mode 0644)'),
        ('0622', 'readable or writable by group or others (mode 0622)'),
        ('symlink', 'symbolic link'),
        ('open dir', 'which group or others may write'),
    ],
)
def test_unsafe_or_bad_key_files_are_refused_with_the_reason(start_node, tmp_path, setup, reason):
    d = tmp_path / 'keys'
    d.mkdir(mode=0o700)
    key = ensure_key_file(d / 'radio.key')
    if setup == 'short':
        key.write_text('0123456789abcdef\n')  # 64 bits: too short
    elif setup in ('0644', '0622'):
        key.chmod(int(setup, 8))
    elif setup == 'symlink':
        (d / 'link.key').symlink_to(key)
        key = d / 'link.key'
    else:
        d.chmod(0o777)
    node = start_node(BRIDGE, params={'key_file': str(key)})
    node.popen.wait(60)
    assert node.popen.returncode == 2 and reason in node.log(), node.log()
    assert len(node.log().strip().splitlines()) == 1 and '0123456789abcdef' not in node.log()


def test_an_unsafe_key_file_is_accepted_only_by_the_explicit_parameter_and_logged(
    start_node, tmp_path
):
    loose = ensure_key_file(tmp_path / 'loose.key')
    loose.chmod(0o644)
    params = {'key_file': str(loose), 'port': str(tmp_path / 'none')}
    node = start_node(BRIDGE, params={**params, 'allow_insecure_key_file': True})
    node.wait_log('accepted because allow_insecure_key_file is set')
    assert node.alive()


def test_the_key_never_appears_in_logs_parameters_or_diagnostics(
    start_node, ros_node, tmp_path, key
):

    applied, diags, pub = endpoints(ros_node)
    link = tmp_path / 'radio'
    emu, bridge = start_pair(start_node, link, key)
    wait_for(lambda: diag_values(diags, 'glory_radio: mcu_emulator'), 10)
    wait_for(lambda: diag_values(diags, 'glory_radio: radio_bridge'), 10)
    secret = Path(key['key_file']).read_text().strip()
    text = emu.log() + bridge.log()
    for msg in diags.messages:
        for st in msg.status:
            text += st.message + ' '.join(kv.key + kv.value for kv in st.values)
    # What a parameter dump would show: every declared parameter's value.
    from rcl_interfaces.srv import GetParameters, ListParameters

    for node in ('/radio_bridge', '/mcu_emulator'):
        lst = ros_node.node.create_client(ListParameters, f'{node}/list_parameters')
        get = ros_node.node.create_client(GetParameters, f'{node}/get_parameters')
        assert lst.wait_for_service(10) and get.wait_for_service(10)
        names = lst.call_async(ListParameters.Request())
        wait_for(names.done, 10)
        req = GetParameters.Request(names=list(names.result().result.names))
        values = get.call_async(req)
        wait_for(values.done, 10)
        text += repr(values.result().values)
    assert 'radio.key' in text  # the path is public, ...
    assert secret.lower() not in text.lower()  # ... the key is not


@pytest.mark.parametrize(('bridge_v', 'emu_v'), [('v1', 'v2'), ('v2', 'v1')])
def test_protocol_mismatch_holds_the_motors_and_says_why(
    start_node, ros_node, tmp_path, key, bridge_v, emu_v
):
    applied, diags, pub = endpoints(ros_node)
    link = tmp_path / 'radio'
    start_pair(start_node, link, key, emu={'protocol': emu_v}, bridge={'protocol': bridge_v})
    wait_matched(pub)
    publish_steps(pub, [[1, 0, 0, 0]] * 60, 0.02)
    v = wait_for(
        lambda: (
            (v := diag_values(diags, 'glory_radio: mcu_emulator'))
            and int(v['bytes_in']) > 200
            and v['_level'] == '2'
            and v
        ),
        15,
    )
    if emu_v == 'v2':
        assert (
            'receiving protocol v1 frames' in v['_message'] and 'set protocol:=v2' in v['_message']
        )
        assert int(v['v1_frames_seen']) > 0
    else:
        assert 'protocol v2' in v['_message'] and 'motors held' in v['_message']
    assert int(v['frames_ok']) == 0 and len(applied) == 0


def test_v1_profile_runs_and_is_reported_unauthenticated(start_node, ros_node, tmp_path, key):
    applied, diags, pub = endpoints(ros_node)
    link = tmp_path / 'radio'
    v1 = {'protocol': 'v1'}
    emu, bridge = start_pair(start_node, link, key, emu=v1, bridge=v1)
    skip = wait_matched(pub, applied, diags)
    publish_steps(pub, [[0, 0, 0, 1]] * 10, 0.02)
    got = applied.wait(skip + 10)[skip:]
    assert [list(m.direction) for m in got] == [[0, 0, 0, 1]] * 10
    for node in (emu, bridge):
        assert 'UNAUTHENTICATED' in node.log()
    b = diag_values(diags, 'glory_radio: radio_bridge')
    assert b['authenticated'] == 'False' and 'UNAUTHENTICATED' in b['_message']


def test_wrong_key_executes_nothing_and_raises_an_error(start_node, ros_node, tmp_path, key):
    applied, diags, pub = endpoints(ros_node)
    link = tmp_path / 'radio'
    other = ensure_key_file(tmp_path / 'other.key')
    start_pair(start_node, link, key, emu={'key_file': str(other)})
    wait_matched(pub)
    publish_steps(pub, [[1, 0, 0, 0]] * 30, 0.02)
    v = wait_for(
        lambda: (
            (v := diag_values(diags, 'glory_radio: mcu_emulator'))
            and int(v['mac_fail']) > 0
            and v['_level'] == '2'
            and v
        ),
        15,
    )
    assert 'wrong key_file' in v['_message'] and len(applied) == 0


def test_bridge_writes_to_a_pyserial_url(start_node, ros_node, key):
    """port:=socket://host:port (pyserial URL handler) instead of a device."""
    applied, diags, pub = endpoints(ros_node)
    import socket

    server = socket.socket()
    server.bind(('127.0.0.1', 0))
    server.listen(1)
    server.settimeout(20)
    url = f'socket://127.0.0.1:{server.getsockname()[1]}'
    bridge = start_node(BRIDGE, params={'port': url, **NO_DROP, **key})
    conn, _ = server.accept()
    try:
        bridge.wait_log('open at')
        wait_matched(pub)
        publish_steps(pub, [[0, 0, -1, 1], [0, 0, 0, 1]], 0.02)
        tap = V2Tap(key['key_file'])
        conn.settimeout(0.2)

        def more():
            with contextlib.suppress(TimeoutError):
                tap.feed(conn.recv(4096))
            return tap.steps()

        wait_for(lambda: len(more()) >= 2, 10)
        assert more() == [[0, 0, -1, 1], [0, 0, 0, 1]]
    finally:
        conn.close()
        server.close()


def test_whole_ros_path_over_a_noisy_radio_executes_nothing_wrong(
    start_node, ros_node, tmp_path, key
):
    """bridge -> pty -> noisy channel -> pty -> emulator reading it as a serial port."""
    applied, diags, pub = endpoints(ros_node)
    from glory_radio.channel import ChannelOptions
    from glory_radio.relay import NoisyPtyRelay

    noise = ChannelOptions(ber=2e-3, p_drop=2e-3, p_insert=2e-3, p_burst=2e-3, seed=4)
    with NoisyPtyRelay(tmp_path / 'tx', tmp_path / 'rx', noise) as relay:
        # This much noise damages about one frame in six, a burst a quarter of a window's
        # frames: the loss-rate watchdog (max_loss 0.25; its own tests in test_freshness.py) then
        # trips now and then (1 run in 12 at load 8: loss 268 permille, the robot held for a
        # window, 138 of 300 steps). Not what this test measures: here it never trips.
        robot = {'port': str(tmp_path / 'rx'), 'max_loss': 1.0, **SLACK, **key}
        emu = start_node(EMULATOR, params=robot)
        emu.wait_log('reading port')
        bridge = start_node(BRIDGE, params={'port': str(tmp_path / 'tx'), **NO_DROP, **key})
        bridge.wait_log('open at')
        wait_matched(pub)
        # Directions in {0, 1} only: no reversal is possible, so every executed step must
        # be a sent one (a hold would have to come from the watchdog, which SLACK rules out).
        rng = np.random.default_rng(8)
        steps = rng.integers(0, 2, size=(300, 4)).tolist()
        publish_steps(pub, steps, 0.015)
        v = wait_for(
            lambda: (
                (v := diag_values(diags, 'glory_radio: mcu_emulator'))
                and int(v['bytes_in']) >= relay.bytes_out - 64
                and int(v['applied']) == len(applied)
                and v
            ),
            60,  # generous: a loaded 2-core machine delays the relay and the diagnostics
        )
        got = [list(m.direction) for m in applied.messages]
        assert relay.channel.stats.bit_flips > 0
        assert int(v['mac_fail']) + int(v['rejected_length']) + int(v['rejected_cobs']) > 0
        # How many get through depends on where the noise falls: short frames refused while
        # unsynced (two long frames damaged in a row) cost up to 2 s of steps (179 of 300 at
        # load 8; 217 in a cold CI run: 83 got through, 97 frames unsynced). Some of them (the
        # noise lets a sixth through at least), and never one that was not sent:
        assert len(steps) / 6 < len(got) < len(steps), str(v)
        assert is_subsequence(got, steps)
        assert int(v['watchdog_trips']) == 0 and int(v['refused_reversal']) == 0
        assert int(v['loss_trips']) == 0


def test_both_ends_survive_the_radio_vanishing_and_resume(start_node, ros_node, tmp_path, key):
    applied, diags, pub = endpoints(ros_node)
    from glory_radio.relay import NoisyPtyRelay

    tx, rx = tmp_path / 'tx', tmp_path / 'rx'
    relay = NoisyPtyRelay(tx, rx)
    fast = {'reconnect_min': 0.1, 'reconnect_max': 0.3}
    emu = start_node(EMULATOR, params={'port': str(rx), **SLACK, **fast, **key})
    bridge = start_node(BRIDGE, params={'port': str(tx), **NO_DROP, **fast, **key})
    try:
        emu.wait_log('reading port')
        bridge.wait_log('open at')
        skip = wait_matched(pub, applied, diags)
        publish_steps(pub, [[1, 0, 0, 0]] * 3, 0.02)
        applied.wait(skip + 3)
        relay.close()  # the radio link is gone at both ends
        emu.wait_log('port lost')
        bridge.wait_log('lost')
        relay = NoisyPtyRelay(tx, rx)
        wait_for(lambda: emu.log().count('reading port') >= 2, 15)
        wait_for(lambda: bridge.log().count('open at') >= 2, 15)
        # The bridge's first frames after reconnecting are long: the emulator resyncs on
        # the first step frame (nothing is sent before: no command came meanwhile).
        before = len(applied)
        publish_steps(pub, [[0, 0, 0, -1]] * 3, 0.02)
        # (A watchdog hold during the outage may come first; then the three new steps.)
        wait_for(
            lambda: (
                [list(m.direction) for m in applied.messages[before:]][-3:] == [[0, 0, 0, -1]] * 3
            ),
            15,
        )
        new = [list(m.direction) for m in applied.messages[before:]]
        assert [d for d in new if d != [0, 0, 0, 0]] == [[0, 0, 0, -1]] * 3
        assert emu.alive() and bridge.alive()
    finally:
        relay.close()
