"""`ros2` against a running node (cli_fixture): topic list/info/hz/type, node, service, param,
action, interface, run. Real processes on the test's DDS domain; graph queries are retried until
discovery has caught up (there is no daemon), never timed."""

from __future__ import annotations

import contextlib
from pathlib import Path
import signal
import subprocess
import sys
import time

import pytest
import yaml

pytestmark = pytest.mark.slow

DISCOVERY_S = 60.0


def until(ros2, *args: str, ok=lambda res: res.returncode == 0, timeout: float = DISCOVERY_S):
    """Run `ros2 ARGS` again until ``ok(result)``; return the last result."""
    deadline = time.monotonic() + timeout
    while True:
        res = ros2(*args, '--spin-time', '1.0') if _takes_spin_time(args) else ros2(*args)
        if ok(res) or time.monotonic() > deadline:
            return res


def _takes_spin_time(args) -> bool:
    return args[:2] not in (('service', 'call'), ('action', 'send_goal')) and args[0] != 'run'


def test_topic_list_type_and_info(fixture_node, ros2):
    res = until(ros2, 'topic', 'list', '-t', ok=lambda r: '/latched' in r.stdout)
    lines = res.stdout.splitlines()
    assert '/chatter [std_msgs/msg/String]' in lines
    assert '/cli_in [std_msgs/msg/String]' in lines
    assert not any(line.startswith('/_') for line in lines)
    res = until(ros2, 'topic', 'type', '/chatter')
    assert res.stdout == 'std_msgs/msg/String\n'
    res = until(ros2, 'topic', 'info', '/chatter', ok=lambda r: 'Publisher count: 1' in r.stdout)
    assert res.stdout.startswith('Type: std_msgs/msg/String\nPublisher count: 1\n')
    res = until(
        ros2, 'topic', 'info', '-v', '/latched', ok=lambda r: 'Node name: cli_fixture' in r.stdout
    )
    out = res.stdout
    assert out.startswith('Type: std_msgs/msg/String\n\nPublisher count: 1\n\n')
    assert 'Endpoint type: PUBLISHER' in out
    assert '  Durability: TRANSIENT_LOCAL' in out
    assert '  Reliability: RELIABLE' in out
    assert 'Topic type hash: RIHS01_' in out
    res = until(
        ros2,
        'topic',
        'info',
        '-v',
        '/cli_in',
        ok=lambda r: 'Endpoint type: SUBSCRIPTION' in r.stdout,
    )
    assert '  Reliability: BEST_EFFORT' in res.stdout
    res = ros2('topic', 'info', '/nope', '--spin-time', '0.2')
    assert res.returncode == 1 and "Unknown topic '/nope'" in res.stderr
    res = ros2('topic', 'type', '/nope', '--spin-time', '0.2')
    assert res.returncode == 1 and res.stdout == ''


def test_echo_once_of_a_published_topic_and_of_a_latched_one(fixture_node, ros2):
    res = until(
        ros2,
        'topic',
        'echo',
        '--once',
        '/chatter',
        ok=lambda r: r.stdout.startswith('data: hello'),
    )
    assert res.returncode == 0
    assert res.stdout.endswith('\n---\n')
    res = until(
        ros2, 'topic', 'echo', '--once', '/latched', ok=lambda r: 'latched hello' in r.stdout
    )
    # (a 'WARNING: topic [...] does not appear to be published yet' may come first when
    # discovery was slow: ros2cli's wait, then the message)
    out = res.stdout.split('published yet\n')[-1]
    assert out == 'data: latched hello\n---\n'  # echo adapted to TRANSIENT_LOCAL


def test_pub_reaches_the_nodes_best_effort_subscription(fixture_node, ros2):
    res = ros2('topic', 'pub', '--once', '/cli_in', 'std_msgs/msg/String', '{data: ping}')
    assert res.returncode == 0, res.stderr
    fixture_node.wait_log('cli_in: ping', timeout=30)


def test_hz_prints_the_rate_and_ctrl_c_exits_like_ros2cli(fixture_node, spawn_ros2):
    proc = spawn_ros2('topic', 'hz', '/chatter')
    lines: list[str] = []
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        lines.append(line)
        if line.startswith('average rate:'):
            break
    rate = float(lines[-1].split(':')[1])
    assert 5.0 < rate < 40.0, lines  # published at 20 Hz; loose on a loaded machine
    stats = proc.stdout.readline()
    assert stats.startswith('\tmin: ') and 'std dev:' in stats and 'window:' in stats
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 2  # ros2cli returns signal.SIGINT
    assert 'Traceback' not in err


def test_node_list_and_info(fixture_node, ros2):
    res = until(ros2, 'node', 'list', ok=lambda r: '/cli_fixture' in r.stdout.split())
    assert not any(n.startswith('/_') for n in res.stdout.split())
    res = until(
        ros2,
        'node',
        'info',
        '/cli_fixture',
        ok=lambda r: '/fibonacci: test_msgs/action/Fibonacci' in r.stdout,
    )
    out = res.stdout
    assert out.startswith('/cli_fixture\n  Subscribers:\n')
    assert '    /cli_in: std_msgs/msg/String' in out
    assert '  Publishers:\n' in out and '    /chatter: std_msgs/msg/String' in out
    assert '  Service Servers:\n' in out and '    /cli_fixture/stop: std_srvs/srv/Trigger' in out
    assert '  Action Servers:\n    /fibonacci: test_msgs/action/Fibonacci' in out
    res = ros2('node', 'info', '/nope', '--spin-time', '0.2')
    assert res.returncode == 1 and "Unable to find node '/nope'" in res.stderr


def test_service_list_and_call_trigger(fixture_node, ros2):
    res = until(
        ros2,
        'service',
        'list',
        '-t',
        ok=lambda r: '/cli_fixture/stop [std_srvs/srv/Trigger]' in r.stdout,
    )
    assert '/cli_fixture/get_parameters [rcl_interfaces/srv/GetParameters]' in res.stdout
    res = ros2('service', 'call', '/cli_fixture/stop', 'std_srvs/srv/Trigger')
    assert res.returncode == 0, res.stderr
    assert 'requester: making request: std_srvs.srv.Trigger_Request()' in res.stdout
    assert "response:\nstd_srvs.srv.Trigger_Response(success=True, message='stopped')\n" in (
        res.stdout
    )
    fixture_node.wait_log('stop called')


def test_param_list_get_set_dump(fixture_node, ros2):
    res = until(ros2, 'param', 'list', '/cli_fixture', ok=lambda r: '  gain' in r.stdout)
    names = [line.strip() for line in res.stdout.splitlines()]
    assert {'gain', 'label', 'count', 'enabled', 'limits', 'nested.depth', 'use_sim_time'} <= set(
        names
    )
    res = until(
        ros2,
        'param',
        'list',
        '/cli_fixture',
        '--param-type',
        ok=lambda r: '  gain (type: double)' in r.stdout,
    )
    assert '  gain (type: double)' in res.stdout
    assert ros2('param', 'get', '/cli_fixture', 'gain', '--timeout', '30').stdout == (
        'Double value is: 0.5\n'
    )
    assert ros2('param', 'get', '/cli_fixture', 'label', '--timeout', '30').stdout == (
        'String value is: glory\n'
    )
    assert ros2('param', 'get', '/cli_fixture', 'limits', '--timeout', '30').stdout == (
        'Double values are: [0.1, 0.2]\n'
    )
    assert ros2(
        'param', 'get', '/cli_fixture', 'count', '--hide-type', '--timeout', '30'
    ).stdout == ('3\n')
    res = ros2('param', 'set', '/cli_fixture', 'gain', '0.75', '--timeout', '30')
    assert res.returncode == 0 and res.stdout == 'Set parameter successful\n', res.stderr
    assert ros2('param', 'get', '/cli_fixture', 'gain', '--timeout', '30').stdout == (
        'Double value is: 0.75\n'
    )
    res = ros2('param', 'set', '/cli_fixture', 'gain', 'fast', '--timeout', '30')
    assert res.returncode == 1 and 'Setting parameter failed' in res.stderr
    res = ros2('param', 'dump', '/cli_fixture', '--timeout', '30')
    dumped = yaml.safe_load(res.stdout)['/cli_fixture']['ros__parameters']
    assert dumped['gain'] == 0.75 and dumped['label'] == 'glory' and dumped['count'] == 3
    assert dumped['limits'] == [0.1, 0.2] and dumped['nested'] == {'depth': 2}
    res = ros2('param', 'get', '/nope', 'gain', '--timeout', '0')
    assert res.returncode == 1 and res.stderr == 'Node not found\n'


def test_action_list_and_send_goal_with_feedback(fixture_node, ros2):
    res = until(
        ros2,
        'action',
        'list',
        '-t',
        ok=lambda r: '/fibonacci [test_msgs/action/Fibonacci]' in r.stdout,
    )
    res = ros2(
        'action',
        'send_goal',
        '/fibonacci',
        'test_msgs/action/Fibonacci',
        '{order: 5}',
        '--feedback',
    )
    assert res.returncode == 0, res.stderr
    out = res.stdout
    assert out.startswith('Waiting for an action server to become available...\nSending goal:\n')
    assert 'Goal accepted with ID: ' in out
    assert 'Feedback:\n    sequence:\n- 0\n- 1\n- 1\n' in out
    assert 'Result:\n    sequence:\n- 0\n- 1\n- 1\n- 2\n- 3\n- 5\n' in out
    assert out.rstrip().endswith('Goal finished with status: SUCCEEDED')


def test_interface_show_and_list(ros2):
    res = ros2('interface', 'show', 'glory_msgs/msg/PlannerStatus')
    assert res.returncode == 0
    lines = res.stdout.splitlines()
    assert lines[0].startswith('# Planner phase')
    assert 'uint8 REJECTED=6' in lines
    i = lines.index('std_msgs/Header header')
    assert lines[i + 1 : i + 5] == [
        '\tbuiltin_interfaces/Time stamp',
        '\t\tint32 sec',
        '\t\tuint32 nanosec',
        '\tstring frame_id',
    ]
    assert lines[-3:] == [
        'builtin_interfaces/Time request_stamp',
        '\tint32 sec',
        '\tuint32 nanosec',
    ]
    assert 'builtin_interfaces/Time goal_stamp' in lines
    res = ros2('interface', 'show', 'std_srvs/srv/Trigger')
    assert res.stdout.splitlines()[:1] == ['---'] or '---' in res.stdout.splitlines()
    res = ros2('interface', 'list')
    lines = res.stdout.splitlines()
    for entry in (
        '    glory_msgs/msg/PlannerStatus',
        '    std_srvs/srv/Trigger',
        '    test_msgs/action/Fibonacci',
        '    geometry_msgs/msg/PoseStamped',
    ):
        assert entry in lines
    assert lines.index('Messages:') < lines.index('Services:') < lines.index('Actions:')


def test_run_finds_a_source_layout_entry_script(ros2):
    res = ros2('run', 'glory_bringup', 'mission.py', '--help')
    assert res.returncode == 0, res.stderr
    assert 'usage: mission.py' in res.stdout


def _read_until(proc: subprocess.Popen, text: str, timeout: float = 90.0) -> str:
    seen = ''
    deadline = time.monotonic() + timeout
    while text not in seen and time.monotonic() < deadline and proc.poll() is None:
        seen += proc.stdout.readline()
    assert text in seen, seen
    return seen


def test_ctrl_c_while_waiting_exits_2_without_a_traceback(spawn_ros2):
    waiting = [
        (
            ['topic', 'pub', '--once', '/nobody', 'std_msgs/msg/String', '{data: x}'],
            'Waiting for at least 1 matching subscription(s)...',
        ),
        (['topic', 'echo', '/not_published_yet'], 'does not appear to be published yet'),
        (
            ['service', 'call', '/no_service', 'std_srvs/srv/Trigger'],
            'waiting for service to become available...',
        ),
        (
            ['action', 'send_goal', '/no_action', 'test_msgs/action/Fibonacci', '{order: 1}'],
            'Waiting for an action server to become available...',
        ),
    ]
    procs = [(spawn_ros2(*argv), text) for argv, text in waiting]
    for proc, text in procs:
        _read_until(proc, text)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=30)
        assert proc.returncode == 2, (text, err)
        assert 'Traceback' not in err, err


def test_ctrl_c_at_any_moment_of_startup_gives_no_traceback(ros_env):
    """Through the launcher (.venv/bin/ros2), as a user runs it: it starts Python with SIGINT
    ignored until glory_cli's handler is in place, so even a Ctrl-C during interpreter start-up
    gives no traceback. A Ctrl-C in that window (about 0.1 s; seconds on a machine at load 10)
    is ignored, so the user presses again: so does the test, every 2 s."""
    launcher = Path(sys.executable).parent / 'ros2'
    assert launcher.is_file(), 'run `make setup` (it writes .venv/bin/ros2)'
    for delay in (0.05, 0.3, 1.0, 2.0):
        proc = subprocess.Popen(
            [str(launcher), 'topic', 'echo', '/nothing_here'],
            env=ros_env,
            text=True,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            stdin=subprocess.DEVNULL,
        )
        time.sleep(delay)  # the moment of the Ctrl-C is the variable under test, not a wait
        for _press in range(15):
            proc.send_signal(signal.SIGINT)
            with contextlib.suppress(subprocess.TimeoutExpired):
                proc.wait(2.0)
            if proc.poll() is not None:
                break
        _, err = proc.communicate(timeout=30)
        assert proc.returncode in (2, -signal.SIGINT), (delay, proc.returncode, err)
        assert 'Traceback' not in err, (delay, err)


def test_bag_record_info_play_through_the_front_end(fixture_node, spawn_ros2, ros2, tmp_path):
    out = tmp_path / 'bag'
    rec = spawn_ros2('bag', 'record', '-o', str(out), '/chatter')
    # the recorder is subscribed when /chatter has a subscription (cli_fixture has none)
    until(ros2, 'topic', 'info', '/chatter', ok=lambda r: 'Subscription count: 1' in r.stdout)
    assert rec.poll() is None, rec.communicate()
    time.sleep(1.0)  # record a second of /chatter (20 Hz): the amount recorded, not a wait
    rec.send_signal(signal.SIGINT)
    _, err = rec.communicate(timeout=60)
    assert rec.returncode == 0, err
    assert 'Traceback' not in err
    res = ros2('bag', 'info', str(out))
    assert res.returncode == 0, res.stderr
    assert '/chatter' in res.stdout and 'std_msgs/msg/String' in res.stdout
    res = ros2('bag', 'play', str(out), '-r', '4')
    assert res.returncode == 0, res.stderr
