"""One loss at cruise in a real graph and its figures on ground truth (issue 24 §1).

Shared by ``glory_bringup/test/test_stop_sequence_graph.py`` and ``bench/series_stops.py``:
the Sec. 6.2 mission in a profile started by ``bringup.py`` (the victim's ``on_exit`` set to
``ignore`` and the viewer off, in a copy of the shipped profiles), killed with SIGKILL
``cruise_after`` s of simulated time after the planner reports CRUISING (at first the ball
still accelerates with the COM far ahead), then watched on /glory/sim/odom for ``watch_s``
of simulated time. The kinds: ``tracker`` (the camera lost: the planner's dead-reckoning
brake), ``planner`` and ``radio_bridge`` (the robot's own stop sequence).

"At rest" is the first ground-truth speed below 1 cm/s more than 0.5 s after the kill (a
pendulum's turning point counts: the swing back shows as the roll after rest).
"""

from __future__ import annotations

from collections.abc import Callable
import contextlib
from dataclasses import dataclass
import math
import os
from pathlib import Path
import re
import signal
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from glory_bringup.mission_cli.goal import send_goal
from glory_bringup.profiles import default_profiles
from glory_msgs.msg import PlannerStatus, StopSequence
from nav_msgs.msg import Odometry
import yaml

from glory_testing import SRC, wait_for

BRINGUP = SRC / 'glory_bringup' / 'scripts' / 'bringup.py'
GOAL = (1.6, 2.4)
CRUISE_AFTER = 1.5  # s of simulated time after the planner reports CRUISING
WATCH_S = 9.0  # s of simulated time watched after the kill
REST_SPEED = 0.01  # m/s
#: per victim: the /diagnostics status and the counter that says the robot ran its sequence
STOP_COUNTER = {
    ('sim', 'planner'): ('glory_sim: simulator', 'stop_sequence_runs'),
    ('sim-radio', 'planner'): ('glory_radio: mcu_emulator', 'stop_runs'),
    ('sim-radio', 'radio_bridge'): ('glory_radio: mcu_emulator', 'stop_runs'),
}


@dataclass(frozen=True)
class LossRun:
    """Figures of one loss (ground truth; SI units): the speed at the kill, the time and
    distance from the kill to the first rest, the largest displacement after it (the roll
    after rest), the largest distance from the kill point, the speed ``watch_s`` after the
    kill; ``ran_sequence``: the robot's counter of stop-sequence runs moved (None: not a
    stop-sequence kind); ``steps``: the last stop sequence's length before the kill."""

    profile: str
    victim: str
    speed_at_kill: float
    time_to_rest: float
    distance_to_rest: float
    moved_after_rest: float
    largest: float
    final_speed: float
    ran_sequence: bool | None
    steps: int
    sequence_age: float  # s from the last sequence's stamp (its snapshot) to the kill
    onboard: str  # the robot's stop-sequence counters at the end (runs, stale, holds)
    bridge_silences: int | None  # sim-radio: the bridge's planner_silences at the end


def _t(stamp: Any) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def _speed(msg: Odometry) -> float:
    v = msg.twist.twist.linear
    return math.sqrt(v.x * v.x + v.y * v.y + v.z * v.z)


def runner_pid(log: str, node: str) -> int | None:
    """The pid of ``node`` as the runner's log last named it (started or respawned)."""
    found = re.findall(rf'bringup: (?:started|respawned) {node} \(pid (\d+)', log)
    return int(found[-1]) if found else None


def profiles_ignoring(tmp_path: Path, profile: str, node: str) -> Path:
    """A copy of the shipped profiles with ``node``'s on_exit ``ignore`` (the runner would
    stop the graph), no respawn, and the viewer off."""
    data = yaml.safe_load(default_profiles().read_text())
    for n in data['profiles'][profile]['nodes']:
        if n['name'] == node:
            n['on_exit'] = 'ignore'
            n['respawn'] = False
        if n['name'] == 'viewer':
            n['enabled'] = 'off'
    out = tmp_path / f'profiles-{profile}-{node}.yaml'
    out.write_text(yaml.safe_dump(data))
    return out


def counter(diags: Any, name: str, key: str) -> int:
    """The newest value of ``key`` in the /diagnostics status ``name`` (0 if none yet)."""
    for arr in reversed(diags.messages):
        for st in arr.status:
            if st.name == name:
                for kv in st.values:
                    if kv.key == key:
                        return int(kv.value)
    return 0


def figures(
    at_kill: Odometry, after: list[Odometry], profile: str, victim: str, **extra: Any
) -> LossRun:
    """`LossRun` from the odometry at the kill and after it (``extra``: the other fields)."""
    t_kill = _t(at_kill.header.stamp)
    p0 = at_kill.pose.pose.position

    def dist(m: Odometry, p=p0) -> float:
        q = m.pose.pose.position
        return math.hypot(q.x - p.x, q.y - p.y)

    slow = [m for m in after if _t(m.header.stamp) > t_kill + 0.5 and _speed(m) < REST_SPEED]
    if slow:
        r = slow[0]
        t_rest = _t(r.header.stamp)
        later = [m for m in after if _t(m.header.stamp) >= t_rest]
        moved = max(dist(m, r.pose.pose.position) for m in later)
        time_to_rest, to_rest = t_rest - t_kill, dist(r)
    else:
        time_to_rest = to_rest = moved = math.inf
    return LossRun(
        profile=profile,
        victim=victim,
        speed_at_kill=_speed(at_kill),
        time_to_rest=time_to_rest,
        distance_to_rest=to_rest,
        moved_after_rest=moved,
        largest=max(dist(m) for m in after),
        final_speed=_speed(after[-1]),
        **extra,
    )


def loss_at_cruise(
    start: Callable[..., Any],
    ros: Any,
    tmp_path: Path,
    profile: str,
    victim: str,
    cruise_after: float = CRUISE_AFTER,
    watch_s: float = WATCH_S,
) -> LossRun:
    """One run (module docstring). ``start(script, *args, name=...)`` starts a process and
    returns an object with ``log()``, ``signal(sig)`` and ``popen`` (glory_testing's
    NodeProcess: the ``start_node`` fixture, or `series_stops.py`'s own); ``ros``: a
    `glory_testing.RosNode` on the same domain. The runner is stopped (SIGINT) at the end."""
    status = ros.collect(PlannerStatus, '/glory/planner/status', 10)
    odom = ros.collect(Odometry, '/glory/sim/odom', 100)
    diags = ros.collect(DiagnosticArray, '/diagnostics', 50)
    seqs = ros.collect(StopSequence, '/glory/stop_sequence', 10)
    profiles = profiles_ignoring(tmp_path, profile, victim)
    runner = start(BRINGUP, profile, '--profiles', str(profiles), name='bringup')
    try:
        wait_for(lambda: len(status) > 0 and len(odom) > 0, 180)
        ok, text = send_goal(ros.node, *GOAL, subscribers=2, timeout=60.0)
        if not ok:
            raise RuntimeError(f'goal not delivered: {text}')
        wait_for(lambda: status.messages[-1].phase == PlannerStatus.CRUISING, 120, 0.05)
        t_cruise = _t(odom.messages[-1].header.stamp)
        wait_for(
            lambda: (
                any(len(m.direction) > 0 for m in seqs.messages)
                and _t(odom.messages[-1].header.stamp) > t_cruise + cruise_after
                and _speed(odom.messages[-1]) > 0.18
            ),
            60,
            0.01,
        )
        done = [m for m in seqs.messages if len(m.direction) > 0]
        at_kill = odom.messages[-1]
        os.kill(runner_pid(runner.log(), victim), signal.SIGKILL)
        t_kill = _t(at_kill.header.stamp)
        wait_for(lambda: _t(odom.messages[-1].header.stamp) > t_kill + watch_s, 120)
        key = STOP_COUNTER.get((profile, victim))
        ran, onboard = None, ''
        if key is not None:  # the robot's counters are on /diagnostics once a second
            with contextlib.suppress(TimeoutError):
                wait_for(lambda: counter(diags, *key) >= 1, 5)
            ran = counter(diags, *key) >= 1
            prefix = key[1][: -len('runs')]  # stop_sequence_ / stop_
            names = ('runs', 'stale', 'holds') if profile == 'sim' else ('runs', 'frames')
            onboard = ', '.join(f'{n} {counter(diags, key[0], prefix + n)}' for n in names)
        silences = None
        if profile == 'sim-radio':
            silences = counter(diags, 'glory_radio: radio_bridge', 'planner_silences')
        after = [m for m in odom.messages if _t(m.header.stamp) >= t_kill]
        return figures(
            at_kill,
            after,
            profile,
            victim,
            ran_sequence=ran,
            steps=len(done[-1].direction) // 4,
            sequence_age=t_kill - _t(done[-1].header.stamp),
            onboard=onboard,
            bridge_silences=silences,
        )
    finally:
        runner.signal(signal.SIGINT)
        runner.popen.wait(60)
        for c in (status, odom, diags, seqs):
            ros.node.destroy_subscription(c.subscription)
