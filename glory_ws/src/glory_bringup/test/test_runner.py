"""The graph runner with real processes (test/nodes/dummy_node.py, no ROS needed).

Proves: a child that dies (by exit code, or killed mid-run) makes the runner stop the others
and exit non-zero naming it; SIGINT stops everything, stubborn children included (SIGTERM,
SIGKILL), grandchildren included, and leaves no process (checked by pid); linked pty pairs
carry bytes both ways; overrides reach the child's command line.
"""

import contextlib
import os
from pathlib import Path
import re
import shutil
import signal
import subprocess
import sys
import time

from glory_testing import wait_for
import pytest

HERE = Path(__file__).parent
BRINGUP = HERE.parent / 'scripts' / 'bringup.py'
PROFILES = HERE / 'profiles_test.yaml'

pytestmark = pytest.mark.slow


def pid_alive(pid: int) -> bool:
    """True while ``pid`` exists and is not a zombie."""
    try:
        stat = Path(f'/proc/{pid}/stat').read_text()
    except (FileNotFoundError, ProcessLookupError):
        return False
    return stat.rsplit(')', 1)[1].split()[0] != 'Z'


def pids_of(log: str) -> dict[str, int]:
    """Node name -> pid from the runner's prefixed 'ready pid=N' lines (plus grandchildren)."""
    out = {}
    for name, kind, pid in re.findall(r'^\[(\w+)\]\s+(ready|grandchild) pid=(\d+)', log, re.M):
        out[name if kind == 'ready' else f'{name}/grandchild'] = int(pid)
    return out


def start(start_node, profile, *extra):
    return start_node(
        BRINGUP,
        profile,
        '--profiles',
        str(PROFILES),
        '--grace',
        '1.0',
        *extra,
        name=f'bringup-{profile}',
    )


def test_a_child_dying_stops_the_others_and_names_it(start_node):
    runner = start(start_node, 'dies')
    wait_for(lambda: len(pids_of(runner.log())) == 4, 20)
    pids = pids_of(runner.log())
    code = runner.popen.wait(20)
    log = runner.log()
    assert code == 1, log
    assert "node 'quitter'" in log and 'died: exit code 3' in log
    assert '[steady' in log and 'interrupted, exiting cleanly' in log  # stopped with SIGINT
    wait_for(lambda: not any(pid_alive(p) for p in pids.values()), 5)


def test_a_child_killed_mid_run_is_named_with_its_signal(start_node):
    runner = start(start_node, 'steady')
    wait_for(lambda: len(pids_of(runner.log())) == 5, 20)
    pids = pids_of(runner.log())
    os.kill(pids['polite'], signal.SIGKILL)
    code = runner.popen.wait(20)
    log = runner.log()
    assert code == 1, log
    assert "node 'polite'" in log and 'killed by signal SIGKILL (9)' in log
    wait_for(lambda: not any(pid_alive(p) for p in pids.values()), 5)


def test_sigint_stops_everything_stubborn_ones_and_grandchildren_too(start_node):
    runner = start(start_node, 'steady', '--term-grace', '0.5')
    wait_for(lambda: len(pids_of(runner.log())) == 5, 20)
    pids = pids_of(runner.log())
    t0 = time.monotonic()
    runner.signal(signal.SIGINT)
    code = runner.popen.wait(15)
    elapsed = time.monotonic() - t0
    log = runner.log()
    assert code == 0, log
    assert 'stopped by SIGINT' in log
    assert 'deaf: exit code' in log or 'deaf: killed by signal SIGTERM' in log
    assert 'stubborn: killed by signal SIGKILL (9) (needed SIGKILL)' in log
    assert not any(pid_alive(p) for p in pids.values()), {n: pid_alive(p) for n, p in pids.items()}
    print(f'SIGINT -> everything stopped in {elapsed:.2f} s (grace 1.0 + 0.5 s)')


def test_children_die_with_a_runner_killed_by_sigkill(start_node):
    runner = start(start_node, 'plain')
    wait_for(lambda: len(pids_of(runner.log())) == 2, 20)
    pids = pids_of(runner.log())
    os.kill(runner.pid, signal.SIGKILL)  # no chance to clean up: PR_SET_PDEATHSIG does it
    runner.popen.wait(10)
    wait_for(lambda: not any(pid_alive(p) for p in pids.values()), 10)


def test_on_exit_shutdown_ends_the_graph_with_success(start_node):
    runner = start(start_node, 'finishes')
    code = runner.popen.wait(20)
    assert code == 0, runner.log()
    assert 'job finished (exit code 0); shutting down' in runner.log()


def test_linked_pty_pair_carries_bytes_both_ways(start_node):
    runner = start(start_node, 'link')
    runner.wait_log("received 'hello from right'", 20)
    runner.wait_log("received 'hello from left'", 20)
    runner.signal(signal.SIGINT)
    assert runner.popen.wait(15) == 0, runner.log()


def test_params_and_namespace_reach_the_command_line(start_node):
    runner = start(start_node, 'steady', '--ns', 'robot1', '--param', 'polite.speed:=0.2')

    def argv_line() -> str | None:
        lines = runner.log().splitlines()
        return next((x for x in lines if x.startswith('[polite') and 'argv=' in x), None)

    line = wait_for(argv_line, 20)
    assert "'--ros-args', '-p', 'answer:=42', '-p', 'speed:=0.2', '-r', '__ns:=/robot1'" in line
    runner.signal(signal.SIGINT)
    runner.popen.wait(15)


def test_per_robot_nodes_run_once_per_robot_each_in_its_namespace(start_node):
    runner = start(start_node, 'robots', '--set', 'robots=3', '--param', 'robot2.each.speed:=0.5')

    def argv_lines() -> dict[str, str] | None:
        found = re.findall(r'^\[([\w.]+)\]\s+(argv=.*)$', runner.log(), re.M)
        return dict(found) if len(found) == 4 else None

    lines = wait_for(argv_lines, 30)
    assert sorted(lines) == ['robot1.each', 'robot2.each', 'robot3.each', 'shared']
    assert "'-p', \"arena_robots:=['robot1', 'robot2', 'robot3']\"" in lines['shared']
    assert '__ns' not in lines['shared']
    for k in (1, 2, 3):
        line = lines[f'robot{k}.each']
        assert f"'--name', 'robot{k}'" in line and f"'-r', '__ns:=/robot{k}'" in line
        speeds = re.findall(r"'speed:=([0-9.]+)'", line)  # the profile's, then --param's
        assert speeds == (['0.1', '0.5'] if k == 2 else ['0.1']), line
    runner.signal(signal.SIGINT)
    assert runner.popen.wait(15) == 0, runner.log()


def test_unknown_node_in_param_is_a_usage_error(start_node):
    runner = start(start_node, 'steady', '--param', 'nosuch.x:=1')
    assert runner.popen.wait(15) == 2
    assert "has no node 'nosuch'" in runner.log()


def test_a_node_with_respawn_is_restarted_until_its_limit(start_node):
    runner = start(start_node, 'respawns')
    code = runner.popen.wait(60)
    log = runner.log()
    assert code == 1, log
    assert 'flaky' in log and 'respawn 1 of 2 in 0.2 s' in log and 'respawn 2 of 2 in 0.3 s' in log
    assert log.count('[flaky') and 'GLORY_RESPAWN=2' in log
    assert "node 'flaky'" in log and 'after 2 respawns (the limit)' in log
    assert '[steady' in log and 'interrupted, exiting cleanly' in log


def test_a_respawned_node_killed_with_sigkill_comes_back(start_node):
    runner = start(start_node, 'steady', '--respawn', 'polite')
    wait_for(lambda: len(pids_of(runner.log())) == 5, 20)
    first = pids_of(runner.log())['polite']
    os.kill(first, signal.SIGKILL)

    def new_pid():
        found = re.findall(r'^\[polite\]\s+ready pid=(\d+)', runner.log(), re.M)
        return int(found[-1]) if found and int(found[-1]) != first else None

    second = wait_for(new_pid, 30)
    assert runner.alive(), runner.log()
    log = runner.log()
    assert 'killed by signal SIGKILL (9); respawn 1 of 5 in 0.2 s' in log
    # The spare started with the graph (imports done, waiting) became the new node.
    spares = [int(p) for p in re.findall(r'spare of polite started \(pid (\d+)\)', log)]
    assert spares[0] == second, log
    assert f'respawned polite (pid {second}, restart 1, standby)' in log
    third = wait_for(
        lambda: (
            len(s := re.findall(r'spare of polite started \(pid (\d+)', runner.log())) > 1
            and int(s[1])
        ),
        30,
    )
    assert pid_alive(second) and not pid_alive(first) and pid_alive(third)
    runner.signal(signal.SIGINT)
    assert runner.popen.wait(20) == 0, runner.log()
    assert not pid_alive(second)
    assert not pid_alive(third), 'the unused spare must end with the graph'


def test_a_node_that_ran_long_enough_is_respawned_as_if_for_the_first_time(start_node):
    runner = start(start_node, 'resets')
    wait_for(lambda: runner.log().count('respawned flaky') >= 4, 60)
    log = runner.log()
    assert runner.alive(), log
    # Each run (0.8 s) outlasted respawn_reset (0.5 s): no backoff, no limit reached.
    assert log.count('respawn 1 of 2 in 0.2 s') >= 4 and 'respawn 2 of 2' not in log, log
    runner.signal(signal.SIGINT)
    assert runner.popen.wait(20) == 0, runner.log()


def test_children_are_named_and_check_message_fields(start_node):
    runner = start(start_node, 'plain')
    wait_for(lambda: len(pids_of(runner.log())) == 2, 20)
    pid = pids_of(runner.log())['one']
    assert Path(f'/proc/{pid}/comm').read_text().strip() == 'glory_one'  # ps -e, top, pgrep
    assert b'glory_one' in Path(f'/proc/{pid}/cmdline').read_bytes()  # ps aux
    assert 'env ROS_PYTHON_CHECK_FIELDS=1 ' in runner.log()
    runner.signal(signal.SIGINT)
    assert runner.popen.wait(20) == 0


def test_the_users_check_fields_setting_is_kept(start_node):
    runner = start_node(
        BRINGUP, 'plain', '--profiles', str(PROFILES), env={'ROS_PYTHON_CHECK_FIELDS': '0'}
    )
    wait_for(lambda: len(pids_of(runner.log())) == 2, 20)
    assert 'env ROS_PYTHON_CHECK_FIELDS=0 ' in runner.log()
    runner.signal(signal.SIGINT)
    assert runner.popen.wait(20) == 0


def _usage_error(start_node, *args) -> str:
    runner = start_node(BRINGUP, *args, name='bringup-usage')
    assert runner.popen.wait(30) == 2, runner.log()
    lines = runner.log().strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('bringup: '), lines  # nothing started
    return lines[0]


def test_an_unknown_set_name_is_a_usage_error(start_node):
    line = _usage_error(start_node, 'plain', '--profiles', str(PROFILES), '--set', 'bagg=x')
    assert "has no variable 'bagg'" in line


def test_a_profile_without_its_required_path_is_a_usage_error(start_node, tmp_path):
    line = _usage_error(start_node, 'needs', '--profiles', str(PROFILES))
    assert 'needs --set bag=' in line
    line = _usage_error(
        start_node, 'needs', '--profiles', str(PROFILES), '--set', f'bag={tmp_path / "nothing"}'
    )
    assert 'does not exist' in line


def test_replay_without_a_bag_is_a_usage_error(start_node):
    line = _usage_error(start_node, 'replay')
    assert "profile 'replay' needs --set bag=" in line


def _sched_of(pid: int) -> tuple[int, int, int]:
    """(nice, policy, real-time priority) of a process, from /proc/PID/stat."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return int(fields[16]), int(fields[38]), int(fields[37])


@pytest.mark.slow
def test_each_node_gets_the_scheduling_class_of_the_profile(start_node):
    """Issue 24 Sec. 2: nice (relative to the runner's) and a real-time policy where the
    system permits it (here: root), said in each node's log line."""
    runner = start(start_node, 'classes')
    wait_for(lambda: len(pids_of(runner.log())) == 3, 20)
    pids, base = pids_of(runner.log()), os.nice(0)
    assert _sched_of(pids['quick']) == (max(-20, base - 3), os.SCHED_RR, 7), runner.log()
    assert _sched_of(pids['idle'])[:2] == (min(19, base + 5), os.SCHED_OTHER)
    assert _sched_of(pids['plain'])[:2] == (base, os.SCHED_OTHER)
    log = runner.log()
    assert f'glory_quick: scheduling class fast: nice {base - 3} (-3), SCHED_RR priority 7' in log
    assert f'glory_idle: scheduling class lazy: nice {min(19, base + 5)} (+5)' in log
    assert 'REFUSED' not in log
    runner.signal(signal.SIGINT)
    assert runner.popen.wait(20) == 0


@pytest.mark.slow
def test_a_scheduling_class_the_system_does_not_permit_is_reported_refused(ros_env, tmp_path):
    """The same profile run without CAP_SYS_NICE (root without it, as a container without
    the capability: no negative nice, no real-time policy): each refusal is in the node's log
    line and the node runs (time-sharing)."""
    setpriv = shutil.which('setpriv')
    if setpriv is None or os.geteuid() != 0:
        pytest.skip('needs root and setpriv (util-linux) to drop CAP_SYS_NICE')
    drop = [setpriv, '--bounding-set=-sys_nice', '--inh-caps=-sys_nice']
    cmd = [*drop, sys.executable, str(BRINGUP), 'classes', '--profiles', str(PROFILES)]
    log_path = tmp_path / 'bringup-unprivileged.log'
    with open(log_path, 'wb') as out:
        runner = subprocess.Popen(
            cmd, env=ros_env, stdout=out, stderr=subprocess.STDOUT, start_new_session=True
        )
    try:
        wait_for(lambda: len(pids_of(log_path.read_text())) == 3, 30)
        pids, log = pids_of(log_path.read_text()), log_path.read_text()
        nice_quick, policy, _ = _sched_of(pids['quick'])
        assert policy == os.SCHED_OTHER and nice_quick == os.nice(0), log
        line = next(ln for ln in log.splitlines() if 'glory_quick: scheduling class fast' in ln)
        assert 'fast: unchanged; REFUSED: nice -3' in line, line
        assert 'real-time SCHED_RR priority 7' in line, line
        assert 'time-sharing instead' in line, line
        runner.send_signal(signal.SIGINT)
        assert runner.wait(20) == 0, log_path.read_text()
    finally:
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(runner.pid, signal.SIGKILL)
        runner.wait(5)


def test_the_closing_line_names_every_node_that_failed_and_why(start_node):
    """Issue 27: the runner's last line names each node that failed, not only the first:
    one died by itself (exit 3), one failed while being stopped (exit 4), with their last
    output line; the one that stopped cleanly is not named."""
    runner = start(start_node, 'twofail')
    assert runner.popen.wait(30) == 1, runner.log()
    last = runner.log().strip().splitlines()[-1]
    assert last.startswith("bringup: node 'first'") and '2 nodes failed' in last, last
    assert 'first: exit code 3 (dying with exit code 3)' in last, last
    assert 'second: exit code 4 (cannot stop cleanly: failing)' in last, last
    assert 'fine' not in last.split('failed:')[1], last


def test_a_node_still_building_when_the_graph_stops_is_waited_for_not_escalated(start_node):
    # the builder takes 4 s to build, 4x the SIGINT grace: SIGINT stays blocked while it builds
    # (run_node), the runner reads that as still starting, and the node ends cleanly once built
    runner = start(start_node, 'slowbuild')
    code = runner.popen.wait(40)
    log = runner.log()
    assert code == 1, log
    assert "node 'quitter'" in log, log
    assert 'ignored SIGINT' not in log, log
    assert 'builder: exit code 0' in log, log
    lines = [ln for ln in log.splitlines() if ln.startswith('[builder')]
    said = [ln.split(']', 1)[1].strip() for ln in lines]
    assert 'built' in said and 'stopped cleanly' in said, log
    assert said.index('built') < said.index('stopped cleanly'), log
