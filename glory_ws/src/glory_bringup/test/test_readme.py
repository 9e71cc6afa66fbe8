"""System test: the README's "Using it" command lines, run exactly as written (issue 12 Proof).

The lines are read from README.md here, so the README cannot drift from what works:

1. ``bringup.py sim-lockstep`` (the README's graph line says ``sim``; lockstep makes the run
   independent of CPU load) on this test's ROS_DOMAIN_ID;
2. the README's ``ros2 bag record -o out/mission -a`` as a process, until it records;
3. the README's ``ros2 topic pub --once /goal_pose ...``: the ball ends within 2 cm of that
   line's x, y (ground truth, /glory/sim/odom) and at rest;
4. the README's ``ros2 topic echo --once /glory/planner/status``: YAML with the phase;
5. Ctrl-C (SIGINT) to the recorder: a clean exit; the graph stopped;
6. the README's ``ros2 bag info out/mission``: ros2bag's layout;
7. the README's ``bringup.py tracker`` plus ``ros2 bag play out/mission --topics ...``: the
   fresh tracker's poses on the replayed (JPEG) frames match the recorded /glory/pose, matched
   by header.stamp, within 1 mm.

Commands run with ``shlex.split`` (no shell), ``.venv/bin`` first on PATH (our ros2cli-like
``ros2`` from glory_cli) and a temporary working directory, so ``out/mission`` lands there.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
import re
import shlex
import signal
import subprocess
import sys
import time

from geometry_msgs.msg import PoseStamped
from glory_bag import BagReader
from glory_msgs.msg import PlannerStatus
from glory_testing import REPO_ROOT, wait_for
from nav_msgs.msg import Odometry
import pytest
import yaml

README = REPO_ROOT / 'README.md'
BRINGUP = REPO_ROOT / 'glory_ws' / 'src' / 'glory_bringup' / 'scripts' / 'bringup.py'
VENV_BIN = Path(sys.executable).parent
PREFIXES = {
    'record': 'ros2 bag record',
    'pub': 'ros2 topic pub --once /goal_pose',
    'echo': 'ros2 topic echo --once /glory/planner/status',
    'info': 'ros2 bag info',
    'play': 'ros2 bag play',
}


def _using_it_lines() -> list[str]:
    """The command lines (indented code, comments dropped) of README's "## Using it"."""
    text = README.read_text()
    match = re.search(r'^## Using it\n(.*?)(?=^## )', text, re.M | re.S)
    assert match, f'{README}: no "## Using it" section'
    lines = []
    for raw in match.group(1).splitlines():
        if raw.startswith('    ') and not raw.strip().startswith('#'):
            lines.append(raw.strip())
    return lines


def readme_commands() -> dict[str, str]:
    """The README lines this test runs, by role; a clear failure when one is missing."""
    lines = _using_it_lines()
    found: dict[str, str] = {}
    for role, prefix in PREFIXES.items():
        hits = [line for line in lines if line.startswith(prefix)]
        assert hits, f'{README} "## Using it": no line beginning with {prefix!r}'
        found[role] = hits[0]
    trackers = [
        line for line in lines if re.search(r'bringup\.py\s+tracker(\s|$)', line) is not None
    ]
    assert trackers, f'{README} "## Using it": no `bringup.py tracker` line'
    found['tracker'] = trackers[0]
    return found


def _goal_xy(pub_line: str) -> tuple[float, float]:
    """x, y of the goal from the pub line's VALUES (ros2cli YAML)."""
    values = yaml.safe_load(shlex.split(pub_line)[-1])
    pos = values['pose']['position']
    return float(pos['x']), float(pos['y'])


def _repo_path_args(argv: list[str]) -> list[str]:
    """README paths relative to the repository root (``.venv/...``, ``glory_ws/...``)."""
    return [str(REPO_ROOT / a) if a.startswith(('.venv/', 'glory_ws/')) else a for a in argv]


def _t(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def _key(stamp) -> tuple[int, int]:
    return int(stamp.sec), int(stamp.nanosec)


class Commands:
    """Runs README lines as processes: PATH with .venv/bin first, cwd the work directory."""

    def __init__(self, env: dict[str, str], cwd: Path) -> None:
        self.env = dict(env)
        self.env['PATH'] = f'{VENV_BIN}{os.pathsep}{env.get("PATH", "")}'
        self.env['VIRTUAL_ENV'] = str(VENV_BIN.parent)
        self.cwd = cwd
        self.procs: list[tuple[subprocess.Popen, Path]] = []

    def argv(self, line: str) -> list[str]:
        return _repo_path_args(shlex.split(line))

    def run(self, line: str, timeout: float = 120.0) -> subprocess.CompletedProcess:
        return subprocess.run(
            self.argv(line),
            cwd=self.cwd,
            env=self.env,
            stdin=subprocess.DEVNULL,
            capture_output=True,
            text=True,
            timeout=timeout,
        )

    def start(self, line: str, label: str) -> tuple[subprocess.Popen, Path]:
        log = self.cwd / f'{label}.log'
        with open(log, 'wb') as f:
            popen = subprocess.Popen(
                self.argv(line),
                cwd=self.cwd,
                env=self.env,
                stdin=subprocess.DEVNULL,
                stdout=f,
                stderr=subprocess.STDOUT,
                start_new_session=True,
            )
        self.procs.append((popen, log))
        return popen, log

    def stop_all(self) -> None:
        for popen, _ in reversed(self.procs):
            if popen.poll() is None:
                popen.send_signal(signal.SIGINT)
                try:
                    popen.wait(10)
                except subprocess.TimeoutExpired:
                    os.killpg(popen.pid, signal.SIGKILL)
                    popen.wait(5)


def _log(path: Path) -> str:
    try:
        return path.read_text(errors='replace')
    except FileNotFoundError:
        return ''


def _recorder_subscribed(node, topic: str) -> bool:
    """The recorder (node glory_bag_recorder) has a subscription matched on ``topic``."""
    infos = node.get_subscriptions_info_by_topic(topic)
    return any('recorder' in i.node_name for i in infos)


def _text(result: subprocess.CompletedProcess) -> str:
    return f'exit {result.returncode}\nstdout:\n{result.stdout}\nstderr:\n{result.stderr}'


def test_readme_has_every_line_this_test_runs():
    lines = readme_commands()
    assert shlex.split(lines['record'])[:5] == ['ros2', 'bag', 'record', '-o', 'out/mission']
    assert _goal_xy(lines['pub']) == (0.6, -0.4)


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_readme_mission_record_info_play(start_node, ros_node, ros_env, tmp_path):
    lines = readme_commands()
    goal = _goal_xy(lines['pub'])
    work = tmp_path / 'work'
    work.mkdir()
    cmds = Commands(ros_env, work)
    try:
        _mission(start_node, ros_node, cmds, lines, goal, work)
    except BaseException:
        for popen, log in cmds.procs:
            print(f'----- {" ".join(popen.args)} (exit {popen.poll()}) -----')
            print(_log(log)[-4000:])
        raise
    finally:
        cmds.stop_all()


def _mission(start_node, ros_node, cmds, lines, goal, work) -> None:
    t0 = time.monotonic()
    poses = ros_node.collect(PoseStamped, '/glory/pose', 100)
    odom = ros_node.collect(Odometry, '/glory/sim/odom', 100)
    graph = start_node(BRINGUP, 'sim-lockstep', name='bringup')
    wait_for(lambda: len(poses) > 0 or not graph.alive(), 180)
    assert graph.alive(), graph.log()[-3000:]

    # terminal 2: the recorder, until it records (its log, and its /glory/pose subscription)
    recorder, rec_log = cmds.start(lines['record'], 'record')
    wait_for(lambda: 'ready' in _log(rec_log) or recorder.poll() is not None, 60)
    assert recorder.poll() is None, _log(rec_log)
    wait_for(lambda: _recorder_subscribed(ros_node.node, '/glory/pose'), 60)

    # terminal 3: the goal, as written
    result = cmds.run(lines['pub'])
    assert result.returncode == 0, _text(result)

    def arrived() -> bool:
        msgs = odom.messages
        if not msgs:
            return False
        p, v = msgs[-1].pose.pose.position, msgs[-1].twist.twist.linear
        return math.hypot(p.x - goal[0], p.y - goal[1]) < 0.02 and math.hypot(v.x, v.y) < 0.01

    wait_for(arrived, 300, 0.1)
    p = odom.messages[-1].pose.pose.position
    error = math.hypot(p.x - goal[0], p.y - goal[1])

    result = cmds.run(lines['echo'])
    assert result.returncode == 0, _text(result)
    status = yaml.safe_load(result.stdout.split('\n---')[0])
    assert isinstance(status, dict) and 'phase' in status, _text(result)
    assert status['phase'] == PlannerStatus.REACHED, _text(result)

    # Ctrl-C in terminal 2: the bag closes cleanly; then the graph stops
    recorder.send_signal(signal.SIGINT)
    assert recorder.wait(60) == 0, _log(rec_log)
    assert 'closed out/mission' in _log(rec_log), _log(rec_log)
    graph.signal(signal.SIGINT)
    assert graph.popen.wait(60) == 0, graph.log()[-3000:]
    t_mission = time.monotonic() - t0

    # after the mission: inspect it
    bag = work / 'out' / 'mission'
    result = cmds.run(lines['info'])
    assert result.returncode == 0, _text(result)
    info = result.stdout
    for label in ('Files:', 'Bag size:', 'Storage id:', 'Duration:', 'Start:', 'End:'):
        assert re.search(rf'^{label}', info, re.M), info
    n_messages = int(re.search(r'^Messages:\s+(\d+)', info, re.M).group(1))
    assert n_messages > 0, info
    row = re.search(
        r'Topic: /glory/pose \| Type: geometry_msgs/msg/PoseStamped \| Count: (\d+)', info
    )
    assert row and int(row.group(1)) > 0, info

    recorded: dict[tuple[int, int], PoseStamped] = {}
    frames: set[tuple[int, int]] = set()
    with BagReader(bag) as reader:
        for topic, _, msg in reader.decoded(
            ['/glory/pose', '/camera/image_raw/compressed', '/camera/image_raw']
        ):
            if topic == '/glory/pose':
                recorded[_key(msg.header.stamp)] = msg
            else:
                frames.add(_key(msg.header.stamp))
    assert recorded and frames, f'{len(recorded)} poses, {len(frames)} frames in {bag}'
    # Poses of frames the bag kept (the recorder keeps every image_every-th frame).
    replayable = {k: v for k, v in recorded.items() if k in frames}

    # ... and replay its camera into a fresh tracker
    poses.clear()
    tracker_argv = cmds.argv(lines['tracker'])
    assert Path(tracker_argv[0]).name.startswith('python'), lines['tracker']
    tracker = start_node(tracker_argv[1], *tracker_argv[2:], name='tracker-profile')
    wait_for(lambda: ros_node.node.count_publishers('/glory/pose') > 0, 120)
    wait_for(lambda: ros_node.node.count_subscribers('/camera/image_raw') >= 1, 120)
    t_play = time.monotonic()
    result = cmds.run(lines['play'], timeout=600)
    assert result.returncode == 0, _text(result)
    # The tracker may still be on the last frames: wait until no new pose for 2 s.
    wait_for(lambda: poses._stamps and time.monotonic() - poses._stamps[-1] > 2.0, 60, 0.1)
    assert tracker.alive(), tracker.log()[-3000:]
    replayed = {_key(m.header.stamp): m for m in poses.messages}
    matched = [k for k in replayed if k in recorded]
    assert matched, f'no replayed pose has a recorded stamp ({len(replayed)} replayed)'

    def dist(a: PoseStamped, b: PoseStamped) -> float:
        pa, pb = a.pose.position, b.pose.position
        return math.sqrt((pa.x - pb.x) ** 2 + (pa.y - pb.y) ** 2 + (pa.z - pb.z) ** 2)

    worst = max(dist(replayed[k], recorded[k]) for k in matched)
    share = len([k for k in replayable if k in replayed]) / len(replayable)
    print(
        f'README mission: goal {goal}, final error {error * 100:.2f} cm, phase '
        f'{status["phase"]}; mission {t_mission:.0f} s wall; bag {n_messages} messages, '
        f'{len(recorded)} poses, {len(frames)} frames; replay {time.monotonic() - t_play:.0f} s: '
        f'{len(replayed)} poses, {len(matched)} matched, {share:.1%} of the poses of kept '
        f'frames reproduced, worst {worst * 1000:.3f} mm'
    )
    assert worst <= 0.001, f'replayed pose {worst * 1000:.3f} mm from the recorded one'
    assert share >= 0.8, f'only {share:.1%} of {len(replayable)} recorded poses reproduced'
    tracker.signal(signal.SIGINT)
    assert tracker.popen.wait(60) == 0, tracker.log()[-3000:]
