"""Issue 26: two robots swap their places through the real arena graph, goals by ros2.

`bringup.py arena-lockstep --set robots=2` (the arena simulator with one rendered camera for
both balls, the arena tracker, one planner per robot under /robotK; in lockstep, since the
real-time 2-robot graph takes both cores of this machine: ci22), then `ros2 topic pub --once
/robotK/goal_pose ...` for each robot: robot1 to robot2's start and robot2 to robot1's, the
straight paths head on. Ground truth from the simulator's
/robotK/glory/sim/odom (both stamped by the one simulator step): each ball within 2 cm of
its goal, the centres never closer than 2R + 2 cm = 0.60 m, no contact reported, and every
tracked pose (/robotK/glory/pose, the arena tracker) nearest its own robot's true centre at
the same stamp (identities never swap, issue 26) and within 2 cm of it; each robot's pose
orientation, where its tracker status says `orientation full`, within 5 deg of its true
rotation (its own stripes, the symmetry resolved by its planner's prior). Then the bad
inputs: a goal on the other robot's position (refused or delayed with the reason, nothing
moves), a goal for a robot the arena does not have (nobody takes it, nothing moves). The
whole run is one bag (`mission.py record BAG --robots 2`: every robot's mission topics),
and `mission.py report BAG --robot robot1` is robot 1's report from it: its start, the goal
sent to it, its end where the truth put it.

Three robots in lockstep (`bringup.py arena-lockstep --set robots=3`): a rotation, then a
planner killed while its robot rolls (that robot at rest, the others finish), then the camera
lost while two robots roll (every robot at rest: issue 26 "camera lost"); it replaces the
two-robot real-time test of the killed planner (the 3-robot graph needs 1.7 of this
machine's 2 cores in real time; in lockstep the run waits for every planner instead).
"""

from __future__ import annotations

import os
from pathlib import Path
import re
import shlex
import signal
import subprocess
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from glory_common.rotations import quat_xyzw_to_matrix, rotation_angle
from glory_msgs.msg import PlannerStatus, TrackerStatus
from glory_planner.arena_plan.bounds import ArenaPlanConfig, SeparationBounds
from glory_sim.model import make_params
from glory_testing import script_path, wait_for
from nav_msgs.msg import Odometry
import numpy as np
import pytest
import yaml

ROBOTS = ('robot1', 'robot2')
MISSION = Path(script_path('glory_bringup', 'mission.py'))
KEPT = 0.60  # m between centres: 2R + 2 cm (the issue)
#: a robot of the arena without a goal holds its place actively (a goal of zero length)
IDLE = (PlannerStatus.HOLDING, PlannerStatus.REACHED)


def _ros2(line: str, env: dict[str, str]) -> subprocess.CompletedProcess:
    argv = shlex.split(line)
    assert argv[0] == 'ros2'
    launcher = Path(sys.executable).parent / 'ros2'
    return subprocess.run(
        [str(launcher), *argv[1:]], env=env, capture_output=True, text=True, timeout=120
    )


def _goal_line(robot: str, x: float, y: float) -> str:
    return (
        f'ros2 topic pub --once /{robot}/goal_pose geometry_msgs/msg/PoseStamped '
        f'"{{header: {{frame_id: map}}, pose: {{position: {{x: {x:.3f}, y: {y:.3f}}}}}}}"'
    )


def _xy(msg: Odometry) -> np.ndarray:
    p = msg.pose.pose.position
    return np.array([p.x, p.y])


def _stamp(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def _identities(odoms: dict, poses: dict) -> tuple[int, int, float]:
    """Every tracked pose of a robot against the truth of the same stamp: (poses compared,
    poses nearer another robot's true centre than their own = swaps, largest error m)."""
    truth = {r: {_stamp(m): _xy(m) for m in list(odoms[r].messages)} for r in ROBOTS}
    compared, swaps, worst = 0, 0, 0.0
    for r in ROBOTS:
        for msg in list(poses[r].messages):
            t = _stamp(msg)
            if not all(t in truth[q] for q in ROBOTS):
                continue
            p = msg.pose.position
            xy = np.array([p.x, p.y])
            d = {q: float(np.hypot(*(xy - truth[q][t]))) for q in ROBOTS}
            compared += 1
            swaps += min(d, key=d.get) != r
            worst = max(worst, d[r])
    return compared, swaps, worst


def _orientations(odoms: dict, poses: dict, tracker: dict) -> dict[str, dict[str, float]]:
    """Per robot its tracked poses against the truth of the same stamp, by the orientation
    its tracker status of that stamp names: ``full`` (resolved: the rotation itself, its
    angle to the truth), ``unresolved`` (up to the stripes' symmetry), ``yaw`` (yaw only) and
    ``unknown``; ``median``/``p95``/``max``: the angles of the ``full`` ones, deg (the arena
    tracker's fit of that robot's stripes, resolved by that robot's planner's prior)."""
    out = {}
    for r in ROBOTS:
        truth = {_stamp(m): m.pose.pose.orientation for m in list(odoms[r].messages)}
        text = {_stamp(m): m.text for m in list(tracker[r].messages)}
        angles, kinds = [], {'full': 0, 'unresolved': 0, 'yaw': 0, 'unknown': 0}
        for msg in list(poses[r].messages):
            t = _stamp(msg)
            q, said = truth.get(t), text.get(t)
            if q is None or said is None:
                continue
            if said.endswith('orientation full'):
                kinds['full'] += 1
                o = msg.pose.orientation
                got = quat_xyzw_to_matrix((o.x, o.y, o.z, o.w))
                want = quat_xyzw_to_matrix((q.x, q.y, q.z, q.w))
                angles.append(np.degrees(rotation_angle(got, want)))
            elif said.endswith('(stripe symmetry unresolved)'):
                kinds['unresolved'] += 1
            elif said.endswith('orientation yaw only'):
                kinds['yaw'] += 1
            else:
                kinds['unknown'] += 1
        a = np.array(angles) if angles else np.array([np.nan])
        out[r] = {
            **kinds,
            'median': round(float(np.median(a)), 2),
            'p95': round(float(np.percentile(a, 95)), 2),
            'max': round(float(a.max()), 2),
        }
    return out


def _closest(odoms: dict) -> float:
    """The smallest centre distance over the steps both robots' odometry holds (m)."""
    a = {_stamp(m): _xy(m) for m in list(odoms['robot1'].messages)}
    b = {_stamp(m): _xy(m) for m in list(odoms['robot2'].messages)}
    both = sorted(set(a) & set(b))
    assert len(both) > 100, f'only {len(both)} common stamps'
    return float(min(np.hypot(*(a[t] - b[t])) for t in both))


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_two_robots_swap_by_ros2_topic_pub_and_never_touch(
    start_node, ros_node, ros_env, tmp_path, request
):
    odoms = {r: ros_node.collect(Odometry, f'/{r}/glory/sim/odom', 100) for r in ROBOTS}
    status = {r: ros_node.collect(PlannerStatus, f'/{r}/glory/planner/status', 10) for r in ROBOTS}
    diags = ros_node.collect(DiagnosticArray, '/diagnostics', 100)
    poses = {r: ros_node.collect(PoseStamped, f'/{r}/glory/pose', 100) for r in ROBOTS}
    tracker = {
        r: ros_node.collect(TrackerStatus, f'/{r}/glory/tracker/status', 100) for r in ROBOTS
    }
    # in lockstep: in real time the 2-robot graph takes both cores of this machine, and its
    # SCHED_RR nodes then starve this test's own reader and the recorder (ci22: both robots
    # at their goals by their planners, the test's odometry never caught up in 600 s)
    graph = start_node(
        script_path('glory_bringup', 'bringup.py'),
        'arena-lockstep',
        '--set',
        'robots=2',
        name='arena',
    )

    def alive() -> None:
        assert graph.alive(), graph.log()[-4000:]

    wait_for(
        lambda: (
            not graph.alive()
            or all(odoms[r].messages and status[r].messages for r in ROBOTS)
            and all(status[r].messages[-1].phase in IDLE for r in ROBOTS)
        ),
        240,
        0.2,
    )
    alive()
    bag = tmp_path / 'arena'
    recorder = subprocess.Popen(
        [sys.executable, str(MISSION), 'record', str(bag), '--robots', '2', '--images', 'skip'],
        env=ros_env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    request.addfinalizer(lambda: recorder.poll() is None and recorder.kill())
    wait_for(lambda: (bag / 'metadata.yaml').exists() or any(bag.glob('*.mcap')), 60, 0.2)
    start = {r: _xy(odoms[r].messages[-1]) for r in ROBOTS}
    assert np.hypot(*(start['robot1'] - start['robot2'])) >= 0.8, start
    goals = {'robot1': start['robot2'], 'robot2': start['robot1']}
    for r in ROBOTS:
        res = _ros2(_goal_line(r, *goals[r]), ros_env)
        assert res.returncode == 0, res.stderr

    def there(r: str, tol: float = 0.02) -> bool:
        return bool(np.hypot(*(_xy(odoms[r].messages[-1]) - goals[r])) <= tol)

    wait_for(lambda: not graph.alive() or all(there(r) for r in ROBOTS), 600, 0.5)
    alive()
    closest = _closest(odoms)
    contacts = [
        s.message
        for a in list(diags.messages)
        for s in a.status
        if s.level == b'\x02' and 'contact' in s.message.lower()
    ]
    compared, swaps, worst = _identities(odoms, poses)
    print(
        f'identities: {compared} tracked poses, {swaps} nearer the other ball, worst {worst:.4f} m'
    )
    assert compared > 500 and swaps == 0 and worst <= 0.02, (compared, swaps, worst)
    orient = _orientations(odoms, poses, tracker)
    print(f'orientations (poses by their status; angles of the full ones, deg): {orient}')
    for r, o in orient.items():  # measured: full 531 and 675 of ~955, 0 unresolved, max 1.7
        n = o['full'] + o['unresolved'] + o['yaw'] + o['unknown']
        assert n > 500 and o['full'] >= 0.25 * n and o['unresolved'] <= 0.05 * n, (r, o)
        assert o['max'] < 5.0, (r, o)  # the rotation itself: resolved by its planner's prior
    texts = {r: status[r].messages[-1].text for r in ROBOTS}
    print(f'arena swap: closest approach {closest:.3f} m; contacts {len(contacts)}; {texts}')
    assert not contacts, contacts
    assert closest >= KEPT, f'closest approach {closest:.3f} m < {KEPT} m'
    wait_for(lambda: all(there(r) for r in ROBOTS), 60, 0.5)  # at rest there, not passing

    # bad input 1: robot1 sent onto robot2's position: not taken as a route into it
    n1 = len(odoms['robot1'].messages)
    here2 = _xy(odoms['robot2'].messages[-1])
    res = _ros2(_goal_line('robot1', *here2), ros_env)
    assert res.returncode == 0, res.stderr
    n_status = len(status['robot1'].messages)

    def after() -> list[str]:
        return [m.text for m in list(status['robot1'].messages)[n_status:]]

    def verdict() -> str:
        return next((t for t in after() if 'GOAL_TAKEN' in t or 'delayed' in t), '')

    try:
        wait_for(verdict, 60, 0.2)
    finally:
        print(f'robot1 after the goal on robot2: {sorted(set(after()))}')
    # bad input 2: a robot this arena does not have: nobody subscribes, nothing moves
    res = _ros2(_goal_line('robot7', 0.5, 0.5) + ' --max-wait-time-secs 3', ros_env)
    assert res.returncode != 0 and 'but only got 0 subscribers' in res.stderr, res
    alive()
    moved = max(
        float(np.hypot(*(_xy(m) - goals['robot1']))) for m in list(odoms['robot1'].messages)[n1:]
    )
    assert moved <= 0.05, f'robot1 moved {moved:.3f} m after the bad goals'
    assert there('robot2', 0.05)

    # the bag of the arena, and robot 1's report from it
    recorder.send_signal(signal.SIGINT)
    out, err = recorder.communicate(timeout=60)
    assert recorder.returncode == 0, (out[-2000:], err[-2000:])
    assert '/robot1/goal_pose: 1 received' in out or '/robot1/goal_pose: 2 received' in out, out
    res = subprocess.run(
        [sys.executable, str(MISSION), 'report', str(bag), '--robot', 'robot1', '--out', 'r1.png'],
        capture_output=True,
        text=True,
        timeout=300,
        env=ros_env,
        cwd=tmp_path,
    )
    assert res.returncode == 0, res.stderr[-3000:]
    figures = yaml.safe_load(
        '\n'.join(ln for ln in res.stdout.splitlines() if ln.startswith('  '))
    )
    print(f'report --robot robot1: {figures}')
    assert np.hypot(*(np.array(figures['start_m']) - start['robot1'])) <= 0.01, figures
    assert np.hypot(*(np.array(figures['final_m'][:2]) - goals['robot1'])) <= 0.02, figures
    sent = [v for k, v in figures.items() if k.startswith('goal ') and 'topic /goal_pose' in v]
    x, y = goals['robot1']
    assert any(f'goal_m [{x:.1f}, {y:.1f}]' in v for v in sent), sent  # the swap's goal


ROBOTS3 = ('robot1', 'robot2', 'robot3')


def _closest_of(odoms: dict, robots: tuple[str, ...]) -> float:
    """The smallest centre distance of any two robots over the steps all their odometry
    holds (m)."""
    xy = {r: {_stamp(m): _xy(m) for m in list(odoms[r].messages)} for r in robots}
    both = sorted(set.intersection(*(set(v) for v in xy.values())))
    assert len(both) > 100, f'only {len(both)} common stamps'
    return float(
        min(
            np.hypot(*(xy[a][t] - xy[b][t]))
            for t in both
            for i, a in enumerate(robots)
            for b in robots[i + 1 :]
        )
    )


def _sim_values(diags, robot: str) -> dict[str, str]:
    """The arena simulator's newest /diagnostics values of one robot ({} before any)."""
    for arr in reversed(list(diags.messages)):
        for s in arr.status:
            if s.name == f'glory_arena_sim: {robot}':
                return {kv.key: kv.value for kv in s.values}
    return {}


def _contacts(diags) -> list[str]:
    return [
        s.message
        for a in list(diags.messages)
        for s in a.status
        if s.level == b'\x02' and 'contact' in s.message.lower()
    ]


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_three_robots_rotate_then_a_planner_killed_then_the_camera_lost_in_lockstep(
    start_node, ros_node, ros_env
):
    """Issue 26's "planner killed in a 3-robot arena", in lockstep (`bringup.py
    arena-lockstep --set robots=3`: the simulator waits for the tracker and every planner, so
    the run does not depend on the CPU it gets; not a realtime test). 1: the three rotate
    their places by `ros2 topic pub --once /robotK/goal_pose` (each to the next one's start),
    every ball within 2 cm of its goal (truth), the centres never closer than 2R + 2 cm, no
    contact on /diagnostics. 2: three parallel moves; robot 2's planner SIGKILLed while it
    rolls: robot 2 stops by its own stop sequence (the simulator is the robot) within 0.35 m
    and stays at rest, the simulator counts one command timeout for robot 2 alone (then it
    steps on without waiting for it), robots 1 and 3 reach their goals within 2 cm. 3: the
    camera lost (the arena tracker frozen by SIGSTOP) while robots 1 and 3 roll: every
    robot at rest, each within the stop capsule of its speed at the loss, no contact; the
    simulator waits for the frozen tracker once or twice (tracker timeouts), then steps on."""
    robots = ROBOTS3
    t_wall0 = time.monotonic()
    odoms = {r: ros_node.collect(Odometry, f'/{r}/glory/sim/odom', 100) for r in robots}
    status = {r: ros_node.collect(PlannerStatus, f'/{r}/glory/planner/status', 10) for r in robots}
    diags = ros_node.collect(DiagnosticArray, '/diagnostics', 100)
    graph = start_node(
        script_path('glory_bringup', 'bringup.py'),
        'arena-lockstep',
        '--set',
        'robots=3',
        name='arena',
    )

    def alive() -> None:
        assert graph.alive(), graph.log()[-4000:]

    def there(r: str, goal, tol: float = 0.02) -> bool:
        return bool(np.hypot(*(_xy(odoms[r].messages[-1]) - goal)) <= tol)

    def speed(r: str) -> float:
        v = odoms[r].messages[-1].twist.twist.linear
        return float(np.hypot(v.x, v.y))

    wait_for(
        lambda: (
            not graph.alive()
            or all(odoms[r].messages and status[r].messages for r in robots)
            and all(status[r].messages[-1].phase in IDLE for r in robots)
        ),
        240,
        0.2,
    )
    alive()
    t_up = time.monotonic()
    start = {r: _xy(odoms[r].messages[-1]) for r in robots}
    goals = {r: start[robots[(k + 1) % 3]] for k, r in enumerate(robots)}
    for r in robots:
        res = _ros2(_goal_line(r, *goals[r]), ros_env)
        assert res.returncode == 0, res.stderr
    wait_for(lambda: not graph.alive() or all(there(r, goals[r]) for r in robots), 600, 0.5)
    alive()
    wait_for(lambda: all(there(r, goals[r]) and speed(r) < 0.005 for r in robots), 120, 0.5)
    t_rotated = time.monotonic()
    closest = _closest_of(odoms, robots)
    errors = {r: float(np.hypot(*(_xy(odoms[r].messages[-1]) - goals[r]))) for r in robots}
    print(
        f'rotation: errors {", ".join(f"{r} {e * 100:.2f} cm" for r, e in errors.items())}; '
        f'closest approach {closest:.3f} m; wall: up {t_up - t_wall0:.1f} s, rotation '
        f'{t_rotated - t_up:.1f} s'
    )
    assert not _contacts(diags), _contacts(diags)
    assert closest >= KEPT, f'closest approach {closest:.3f} m < {KEPT} m'

    # 2: parallel moves, robot 2's planner killed while it rolls
    before = {r: int(_sim_values(diags, r).get('command_timeouts', -1)) for r in robots}
    assert min(before.values()) >= 0, before
    here = {r: _xy(odoms[r].messages[-1]) for r in robots}
    moves = {'robot1': (0.0, 0.6), 'robot2': (-0.8, 0.0), 'robot3': (0.0, 0.6)}
    goals2 = {r: here[r] + moves[r] for r in robots}
    for r in robots:
        res = _ros2(_goal_line(r, *goals2[r]), ros_env)
        assert res.returncode == 0, res.stderr

    def rolling() -> bool:  # on its way, a quarter of it behind
        gone = np.hypot(*(_xy(odoms['robot2'].messages[-1]) - here['robot2']))
        return bool(gone >= 0.2 and speed('robot2') > 0.05)

    wait_for(lambda: not graph.alive() or rolling(), 300, 0.05)
    alive()
    pid = int(re.search(r'started robot2\.planner \(pid (\d+)\)', graph.log()).group(1))
    os.kill(pid, signal.SIGKILL)
    at_kill = _xy(odoms['robot2'].messages[-1])
    n_kill = len(odoms['robot2'].messages)
    wait_for(lambda: len(odoms['robot2'].messages) > n_kill + 300 and speed('robot2') < 0.005, 120)
    rest = _xy(odoms['robot2'].messages[-1])
    stop = float(np.hypot(*(rest - at_kill)))
    finished = ('robot1', 'robot3')
    wait_for(lambda: not graph.alive() or all(there(r, goals2[r]) for r in finished), 600, 0.5)
    alive()
    after = {r: int(_sim_values(diags, r).get('command_timeouts', -1)) for r in robots}
    drift = float(np.hypot(*(_xy(odoms['robot2'].messages[-1]) - rest)))
    closest2 = _closest_of(odoms, robots)
    print(
        f'planner killed: robot2 stopped {stop:.3f} m after the kill, drift after rest '
        f'{drift:.3f} m; robots 1 and 3 reached; closest approach {closest2:.3f} m; command '
        f'timeouts {before} -> {after}; wall: phase 2 {time.monotonic() - t_rotated:.1f} s, '
        f'in all {time.monotonic() - t_wall0:.1f} s'
    )
    assert stop <= 0.35, f'robot2 rolled {stop:.3f} m after its planner died'
    # at rest (its weights held where the stop sequence left them, it settles by a few cm)
    assert drift <= 0.05 and speed('robot2') < 0.005, (drift, speed('robot2'))
    assert closest2 >= KEPT and not _contacts(diags)
    assert after['robot2'] == before['robot2'] + 1, (before, after)
    assert all(after[r] == before[r] for r in finished), (before, after)
    assert _sim_values(diags, 'robot2')['absent'] == 'True'
    assert f'bringup: robot2.planner (pid {pid}) ended: killed by signal SIGKILL' in graph.log()

    # 3: the camera lost (the arena tracker frozen, SIGSTOP: no pose of any robot) while
    # robots 1 and 3 roll: both stop by their planners' camera-loss brake, each inside the stop
    # capsule L of its speed at the loss (the proof's, glory_planner.arena_plan.bounds), robot
    # 2 stays at rest, no contact; the simulator waits for the frozen tracker once, then steps
    t_phase3 = time.monotonic()
    bounds = SeparationBounds(make_params().shell_radius, ArenaPlanConfig())
    waits_before = _tracker_waits(diags)
    assert waits_before >= 0, _sim_values(diags, 'arena')
    here3 = {r: _xy(odoms[r].messages[-1]) for r in robots}
    goals3 = {r: here3[r] + (0.0, -1.2) for r in finished}  # long enough to cruise
    for r in finished:
        res = _ros2(_goal_line(r, *goals3[r]), ros_env)
        assert res.returncode == 0, res.stderr

    def both_rolling() -> bool:  # both on their way at once (their plans may start apart)
        return all(
            np.hypot(*(_xy(odoms[r].messages[-1]) - here3[r])) >= 0.3 and speed(r) > 0.08
            for r in finished
        )

    wait_for(lambda: not graph.alive() or both_rolling(), 300, 0.05)
    alive()
    tracker_pid = int(re.search(r'started arena_tracker \(pid (\d+)\)', graph.log()).group(1))
    os.kill(tracker_pid, signal.SIGSTOP)
    try:
        at_loss = {r: (_xy(odoms[r].messages[-1]), speed(r)) for r in robots}
        n_loss = {r: len(odoms[r].messages) for r in robots}
        wait_for(
            lambda: (
                not graph.alive()
                or all(
                    len(odoms[r].messages) > n_loss[r] + 300 and speed(r) < 0.005 for r in robots
                )
            ),
            300,
            0.2,
        )
        alive()
        stops = {r: float(np.hypot(*(_xy(odoms[r].messages[-1]) - at_loss[r][0]))) for r in robots}
        # the stop capsule the separation proof reserves for that speed (docs/planner.md)
        caps = {r: float(bounds.stop_length(at_loss[r][1])) for r in robots}
        closest3 = _closest_of(odoms, robots)
        wait_for(lambda: _tracker_waits(diags) > waits_before, 30, 0.2)
        timeouts = _tracker_waits(diags) - waits_before
    finally:
        os.kill(tracker_pid, signal.SIGCONT)
    print(
        'camera lost: '
        + ', '.join(
            f'{r} at {at_loss[r][1]:.3f} m/s stopped in {stops[r]:.3f} m (capsule {caps[r]:.3f} m)'
            for r in robots
        )
        + f'; closest approach {closest3:.3f} m; tracker timeouts +{timeouts}; wall: phase 3 '
        f'{time.monotonic() - t_phase3:.1f} s (speeds for bench/bench_brake_bound.py --speed)'
    )
    for r in finished:
        assert stops[r] <= caps[r], f'{r}: {stops[r]:.3f} m > capsule {caps[r]:.3f} m'
    assert stops['robot2'] <= 0.02, stops
    assert closest3 >= KEPT and not _contacts(diags)
    # one wait for the frozen tracker, two when the freeze fell between two robots' statuses
    # of one frame (the one already in is waited for at the next); then it steps on
    assert timeouts in (1, 2), timeouts
    alive()


def _tracker_waits(diags) -> int:
    """The arena simulator's count of tracker waits that timed out (-1 before any)."""
    return int(_sim_values(diags, 'arena').get('tracker_timeouts', -1))
