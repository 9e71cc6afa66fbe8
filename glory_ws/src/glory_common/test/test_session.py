"""glory_common.session: the stop flag, rclpy start-up in a real process, types and names."""

import os
import signal
import subprocess
import sys

from glory_common.session import MessageTypeError, StopFlag, message_class, ns_topic
from glory_testing import wait_for
import pytest


def test_a_stop_signal_sets_the_flag_and_raises_nothing():
    saved = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        stop = StopFlag()
        assert not stop.is_set() and stop.signum is None
        os.kill(os.getpid(), signal.SIGTERM)
        wait_for(stop.is_set, 5)
        assert stop.signum == signal.SIGTERM and stop.event.is_set()
        again = StopFlag()
        os.kill(os.getpid(), signal.SIGINT)  # no KeyboardInterrupt: the flag instead
        wait_for(again.is_set, 5)
        assert again.signum == signal.SIGINT
    finally:
        for sig, handler in saved.items():
            signal.signal(sig, handler)


def test_message_class_by_name():
    from glory_msgs.msg import MotorCommand
    from sensor_msgs.msg import Image

    assert message_class('glory_msgs/msg/MotorCommand') is MotorCommand
    assert message_class('sensor_msgs/msg/Image') is Image
    with pytest.raises(MessageTypeError, match='expected .package/msg/Name.'):
        message_class('sensor_msgs/Image')
    with pytest.raises(MessageTypeError, match='no_such_pkg/msg/Thing is not installed'):
        message_class('no_such_pkg/msg/Thing')
    with pytest.raises(MessageTypeError, match='not installed'):
        message_class('sensor_msgs/msg/NoSuchMessage')


def test_namespaced_topic_names():
    assert ns_topic('', '/glory/pose') == '/glory/pose'
    assert ns_topic('robot1', '/glory/pose') == '/robot1/glory/pose'
    assert ns_topic('/robot1/', '/goal_pose') == '/robot1/goal_pose'
    assert ns_topic('robot1', 'glory/pose') == 'glory/pose'  # relative: rcl remaps it


TOOL = r"""
import signal, sys
from glory_common.session import StopFlag, init_ros
stop = StopFlag()
rclpy = init_ros(['tool', '--ros-args', '-r', '__ns:=/probe_ns'])
assert init_ros() is rclpy  # once only: a second call leaves the context alone
import os
print('profile', os.environ.get('FASTRTPS_DEFAULT_PROFILES_FILE', ''))
print('handler ours', signal.getsignal(signal.SIGTERM) == stop._on_signal)
node = rclpy.create_node('session_probe')
print('namespace', node.get_namespace(), flush=True)
while not stop.is_set():
    rclpy.spin_once(node, timeout_sec=0.05)
node.destroy_node()
rclpy.try_shutdown()
print('stopped by', stop.signum, flush=True)
"""


@pytest.mark.slow
def test_init_ros_in_a_real_tool(ros_env):
    """--ros-args applied, the Glory DDS profile set, rclpy's handlers off: SIGTERM is ours."""
    from glory_common.dds import DDS_PROFILE

    env = dict(ros_env)
    env.pop('FASTRTPS_DEFAULT_PROFILES_FILE', None)
    env.pop('GLORY_DDS_PROFILE', None)
    proc = subprocess.Popen(
        [sys.executable, '-c', TOOL],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    lines = []
    try:
        while not (lines and lines[-1].startswith('namespace')):
            line = proc.stdout.readline()
            assert line, proc.stderr.read()
            lines.append(line.strip())
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    assert lines == [f'profile {DDS_PROFILE}', 'handler ours True', 'namespace /probe_ns']
    assert out.strip() == f'stopped by {int(signal.SIGTERM)}'
    assert 'Traceback' not in err
