"""Respawn in a real graph (issue 13 Sec. 2): ``bringup.py sim-radio --respawn tracker``.

The Sec. 6.2 mission runs through the radio path in real time; mid-mission the tracker is
killed with SIGKILL. The runner restarts it (from its spare process; the rest of the graph
keeps running), its poses come back, the planner holds while the poses are missing (when they
are missing longer than its ``pose_timeout``) and then resumes, and the mission ends within
2 cm of the goal (ground truth). The time from the kill to the first pose of the new tracker
(told apart by its DDS source timestamp, timed by its DDS reception timestamp) and how far the
ball rolled meanwhile are printed, not asserted (a loaded 2-core machine decides them;
bench/bench_respawn.py measures them). So is the planner's
camera-loss brake on ground truth (issue 13 Sec. 1: speed at the kill, time and distance to
rest, drift after rest until the poses return; asserted in-process, docs/planner.md).

Also: a respawned planner starts idle and holding (it never resumes an old goal by itself).
"""

from __future__ import annotations

import math
import os
from pathlib import Path
import re
import signal
import threading
import time

from geometry_msgs.msg import PoseStamped
from glory_bringup.mission_cli.goal import send_goal
from glory_msgs.msg import MotorCommand, PlannerStatus
from glory_testing import wait_for
from nav_msgs.msg import Odometry
import numpy as np
import pytest

BRINGUP = Path(__file__).parents[1] / 'scripts' / 'bringup.py'
GOAL = (1.6, 2.4)
POSE_TIMEOUT_S = 0.5  # the planner's pose_timeout (glory_planner/config/planner.yaml)


def _t(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def _brake_figures(odom, t_kill: float, t_back: float) -> str:
    """Ground truth between the kill and the first new pose (monotonic receipt times):
    speed at the kill, time (sim) and distance to rest (< 1 cm/s), drift after rest."""
    with odom._lock:
        pairs = list(zip(odom._stamps, odom._messages, strict=True))
    win = [m for t, m in pairs if t_kill <= t <= t_back]
    if not win:
        return 'no ground truth between the kill and the new poses'
    xy = np.array([(m.pose.pose.position.x, m.pose.pose.position.y) for m in win])
    ts = np.array([_t(m.header.stamp) for m in win])
    lin = [m.twist.twist.linear for m in win]  # in base_link: the norm is the speed
    sp = np.array([math.hypot(v.x, v.y, v.z) for v in lin])
    rest = np.nonzero(sp < 0.01)[0]
    text = f'speed at the kill {sp[0]:.3f} m/s'
    if not len(rest):
        moved = float(np.hypot(*(xy[-1] - xy[0])))
        return text + (
            f'; not at rest when the poses returned {ts[-1] - ts[0]:.2f} s (sim) later '
            f'({sp[-1]:.3f} m/s, {moved:.3f} m)'
        )
    j = rest[0]
    dist = float(np.max(np.hypot(*(xy[: j + 1] - xy[0]).T)))
    drift = float(np.max(np.hypot(*(xy[j:] - xy[j]).T)))
    return (
        text + f'; at rest {ts[j] - ts[0]:.2f} s (sim) and {dist:.3f} m after it; '
        f'{drift * 100:.1f} cm of drift after rest until the poses returned'
    )


def _stamp_s(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def _pid(log: str, node: str) -> int | None:
    found = re.findall(rf'bringup: (?:started|respawned) {node} \(pid (\d+)', log)
    return int(found[-1]) if found else None


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_killed_tracker_is_respawned_and_the_mission_completes(start_node, ros_node):
    # DDS (source, reception) timestamps [ns, wall] and the header stamp [s, sim] of each pose
    pose_times: list[tuple[int, int, float]] = []
    lock = threading.Lock()

    def on_pose(msg, info) -> None:
        with lock:
            pose_times.append(
                (info['source_timestamp'], info['received_timestamp'], _t(msg.header.stamp))
            )

    ros_node.node.create_subscription(PoseStamped, '/glory/pose', on_pose, 50)
    status = ros_node.collect(PlannerStatus, '/glory/planner/status', 10)
    odom = ros_node.collect(Odometry, '/glory/sim/odom', 100)
    runner = start_node(BRINGUP, 'sim-radio', '--respawn', 'tracker', name='bringup')
    wait_for(lambda: len(pose_times) > 0 and len(status) > 0 and len(odom) > 0, 180)
    ok, text = send_goal(ros_node.node, *GOAL, subscribers=2, timeout=60.0)
    assert ok, text
    wait_for(lambda: status.messages[-1].phase == PlannerStatus.CRUISING, 120, 0.05)
    old = _pid(runner.log(), 'tracker')
    truth_at_kill = odom.messages[-1]
    statuses_before = len(status)
    t_kill = time.time_ns()
    t_kill_mono = time.monotonic()
    os.kill(old, signal.SIGKILL)
    new = wait_for(lambda: (p := _pid(runner.log(), 'tracker')) != old and p, 60)
    restarted = (time.time_ns() - t_kill) * 1e-9
    log = runner.log()
    assert 'respawn 1 of 5' in log and f'respawned tracker (pid {new}, restart 1, standby)' in log

    def first_new_pose():  # published after the kill: by the new tracker
        with lock:
            return next((i for i, (src, _, _) in enumerate(pose_times) if src > t_kill), None)

    i = wait_for(first_new_pose, 120)
    back = (pose_times[i][1] - t_kill) * 1e-9
    gap_sim = pose_times[i][2] - pose_times[i - 1][2]  # simulated time without a pose
    brake = _brake_figures(odom, t_kill_mono, t_kill_mono + back)
    truth_back = odom.messages[-1]
    p0, p1 = truth_at_kill.pose.pose.position, truth_back.pose.pose.position
    rolled = math.hypot(p1.x - p0.x, p1.y - p0.y)
    assert runner.alive(), runner.log()[-3000:]
    held = [m for m in status.messages[statuses_before:] if m.phase == PlannerStatus.HOLDING]
    if gap_sim > POSE_TIMEOUT_S + 0.2:
        assert held, f'no HOLDING status while the poses were missing for {gap_sim:.2f} s'
    wait_for(
        lambda: (
            status.messages[-1].phase == PlannerStatus.REACHED
            and math.hypot(
                odom.messages[-1].pose.pose.position.x - GOAL[0],
                odom.messages[-1].pose.pose.position.y - GOAL[1],
            )
            < 0.02
        ),
        300,
        0.1,
    )
    p = odom.messages[-1].pose.pose.position
    error = math.hypot(p.x - GOAL[0], p.y - GOAL[1])
    assert error < 0.02
    assert runner.alive(), runner.log()[-3000:]
    print(
        f'tracker pid {old} killed with SIGKILL; respawned as pid {new} {restarted:.2f} s '
        f'after the kill; first pose of the new tracker {back:.2f} s after the kill (wall), '
        f'{gap_sim:.2f} s of simulated time without a pose; '
        f'planner {"held (" + held[0].text + ")" if held else "did not hold"}; '
        f'the ball rolled {rolled:.3f} m meanwhile; final error {error * 100:.2f} cm; '
        f'camera-loss brake (ground truth): {brake}'
    )
    runner.signal(signal.SIGINT)
    assert runner.popen.wait(60) == 0, runner.log()[-3000:]


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_a_respawned_planner_starts_idle_and_holding(start_node, ros_node):
    status = ros_node.collect(PlannerStatus, '/glory/planner/status', 10)
    commands = ros_node.collect(MotorCommand, '/glory/motor_cmd', 100)
    runner = start_node(BRINGUP, 'sim', '--respawn', 'planner', name='bringup')
    wait_for(lambda: len(status) > 0, 180)
    ok, text = send_goal(ros_node.node, *GOAL, subscribers=2, timeout=60.0)
    assert ok, text
    wait_for(lambda: status.messages[-1].phase == PlannerStatus.CRUISING, 120, 0.05)
    old = _pid(runner.log(), 'planner')
    os.kill(old, signal.SIGKILL)
    wait_for(lambda: (p := _pid(runner.log(), 'planner')) != old and p, 60)
    status.clear()
    commands.clear()

    def new_commands() -> list:
        # the respawned planner's: stamped from its first status on (the killed one's last
        # commands can still arrive after the clear on a loaded machine: CI, stamped before)
        t0 = _stamp_s(status.messages[0])
        return [m for m in list(commands.messages) if _stamp_s(m) >= t0]

    wait_for(lambda: len(status) >= 5 and len(new_commands()) >= 50, 120)
    for msg in status.messages:
        assert msg.phase in (PlannerStatus.IDLE, PlannerStatus.HOLDING), msg
        assert math.isnan(msg.goal.x), 'a respawned planner must not resume the old goal'
    moving = [m for m in new_commands() if np.any(np.asarray(m.direction) != 0)]
    assert not moving, f'{len(moving)} moving commands from a respawned, goal-less planner'
    assert runner.alive(), runner.log()[-3000:]
    runner.signal(signal.SIGINT)
    assert runner.popen.wait(60) == 0, runner.log()[-3000:]
