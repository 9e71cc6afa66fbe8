"""Bad input to `ros2`: ros2cli's kind of message and exit code, never a traceback.

Every case runs the real command as a process; none of them needs another node (each is refused
before the command touches DDS, except the bag paths, refused before the bag is opened).
"""

from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

POSE = 'geometry_msgs/msg/PoseStamped'

# (argv, exit code, text that must be in stderr)
CASES = [
    # unknown or malformed type names
    (['topic', 'pub', '/x', 'std_msgs/msg/Nope', '{}'], 1, "Unknown message 'Nope'"),
    (['topic', 'pub', '/x', 'nope_msgs/msg/String', '{}'], 1, "Unknown package 'nope_msgs'"),
    (['topic', 'pub', '/x', 'std_msgs/msg/String/extra', '{}'], 1, 'Invalid name'),
    (['topic', 'pub', '/x', 'std_msgs', '{}'], 1, 'Invalid name'),
    (['topic', 'pub', '/x', 'std_msgs/srv/String', '{}'], 1, 'is not a message name'),
    (['topic', 'echo', '/x', 'std_msgs/msg/Nope', '--once'], 1, "Unknown message 'Nope'"),
    (['service', 'call', '/s', 'std_srvs/srv/Nope'], 1, "Unknown service 'Nope'"),
    (['action', 'send_goal', '/a', 'test_msgs/action/Nope', '{}'], 1, "Unknown action 'Nope'"),
    (['interface', 'show', 'std_msgs/msg/Nope'], 1, 'Could not find the interface'),
    (['interface', 'show', 'std_msgs/Nope'], 1, 'Invalid name'),
    # YAML that does not parse / is not a mapping
    (['topic', 'pub', '/x', 'std_msgs/msg/String', '{data: [1, 2'], 1, 'not valid YAML'),
    (['topic', 'pub', '/x', 'std_msgs/msg/String', '[1, 2]'], 1, 'needs to be a dictionary'),
    (['service', 'call', '/s', 'std_srvs/srv/SetBool', '{data: tru'], 1, 'not valid YAML'),
    # a field that does not exist (named, with its path)
    (['topic', 'pub', '/x', 'std_msgs/msg/String', '{dat: hi}'], 1, "has no field 'dat'"),
    (['topic', 'pub', '/x', POSE, '{pose: {positon: {x: 1.0}}}'], 1, "(in 'pose.positon')"),
    (['service', 'call', '/s', 'std_srvs/srv/SetBool', '{dta: true}'], 1, "no field 'dta'"),
    # wrong-typed or out-of-range values
    (['topic', 'pub', '/x', 'std_msgs/msg/Int8', '{data: 300}'], 1, '[-128, 127]'),
    (['topic', 'pub', '/x', 'std_msgs/msg/Int8', '{data: hello}'], 1, 'expected an integer'),
    (['topic', 'pub', '/x', 'std_msgs/msg/UInt8', '{data: -1}'], 1, "field 'data'"),
    (['topic', 'pub', '/x', 'std_msgs/msg/Float64', '{data: abc}'], 1, 'expected a number'),
    (['topic', 'pub', '/x', POSE, '{pose: {position: 5}}'], 1, "field 'pose.position'"),
    (['topic', 'pub', '/x', 'std_msgs/msg/Bool', '{data: 2}'], 1, 'expected true or false'),
    (
        ['topic', 'pub', '/x', 'glory_msgs/msg/MotorCommand', '{direction: [1, 0]}'],
        1,
        'expected exactly 4 values',
    ),
    (
        [
            'topic',
            'pub',
            '/x',
            'test_msgs/msg/Strings',
            "{bounded_string_value: '" + 'x' * 30 + "'}",
        ],
        1,
        'bounded_string_value',
    ),
    (
        ['topic', 'pub', '/x', 'test_msgs/msg/BoundedSequences', '{int8_values: [1, 2, 3, 4]}'],
        1,
        'at most 3 values',
    ),
    # unknown command / verb / option, bad option values
    (['nope'], 2, 'invalid choice'),
    (['topic', 'nope'], 2, 'invalid choice'),
    (['topic', 'pub', '--nope', '/x', 'std_msgs/msg/String'], 2, 'unrecognized arguments'),
    (['topic', 'pub', '/x', 'std_msgs/msg/String', '-r', '0'], 2, 'Value must be positive'),
    (
        ['topic', 'pub', '/x', 'std_msgs/msg/String', '--qos-reliability', 'sometimes'],
        2,
        'invalid choice',
    ),
    (['topic', 'echo'], 2, 'the following arguments are required'),
    (['bag', 'play', '/x', '-r', '-1'], 2, 'Value must be positive'),
    (['bag', 'record', '-s', 'rosbag1', '-a'], 2, 'invalid choice'),
    # bag paths
    (['bag', 'info', '/nonexistent/bag'], 1, 'does not exist'),
    (['bag', 'play', '/nonexistent/bag'], 1, 'does not exist'),
    (['bag', 'record'], 1, 'Must specify topic(s)'),
    # run
    (['run', 'nope_pkg', 'x.py'], 1, "Package 'nope_pkg' not found"),
    (['run', 'glory_bringup', 'nope.py'], 1, 'No executable found'),
]


@pytest.mark.parametrize(('argv', 'code', 'text'), CASES, ids=[' '.join(c[0])[:60] for c in CASES])
def test_bad_input_is_refused_with_a_message(ros2, argv, code, text):
    res = ros2(*argv)
    assert res.returncode == code, (res.stdout, res.stderr)
    assert text in res.stderr, res.stderr
    assert 'Traceback' not in res.stderr + res.stdout


def test_out_of_range_names_the_field_and_the_range(ros2):
    res = ros2('topic', 'pub', '--once', '/x', 'std_msgs/msg/Int8', '{data: 300}')
    assert res.returncode == 1
    assert "field 'data'" in res.stderr and '300' in res.stderr, res.stderr
    assert 'publisher: beginning loop' not in res.stdout  # nothing was sent


def test_record_refuses_an_existing_path(ros2, tmp_path: Path):
    res = ros2('bag', 'record', '-o', str(tmp_path), '-a')
    assert res.returncode == 1
    assert 'already exists' in res.stderr
    assert 'Traceback' not in res.stderr


def test_play_and_info_refuse_a_directory_that_is_not_a_bag(ros2, tmp_path: Path):
    (tmp_path / 'notes.txt').write_text('not a bag')
    for verb in ('info', 'play'):
        res = ros2('bag', verb, str(tmp_path))
        assert res.returncode != 0, (verb, res.stdout, res.stderr)
        assert 'Traceback' not in res.stderr + res.stdout
        assert str(tmp_path) in res.stderr + res.stdout
