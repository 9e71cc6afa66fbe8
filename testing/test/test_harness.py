"""The harness itself: a real node process and the test exchange glory_msgs over DDS."""

from pathlib import Path
import signal
import time

from glory_msgs.msg import MotorCommand
from glory_testing import DomainLease, wait_for
import numpy as np
import pytest

ECHO = Path(__file__).parents[1] / 'nodes' / 'echo_motor_cmd.py'


@pytest.mark.slow
def test_motor_command_round_trip_through_a_node_process(start_node, ros_node):
    proc = start_node(ECHO, params={'offset': 1000})
    proc.wait_log('echo ready')
    out = ros_node.collect(MotorCommand, '/echo/out')
    pub = ros_node.node.create_publisher(MotorCommand, '/echo/in', 10)
    wait_for(lambda: pub.get_subscription_count() > 0, 15)
    sent = []
    for seq, direction in enumerate([[1, 0, -1, 0], [0, 0, 0, 0], [-1, -1, 1, 1]]):
        msg = MotorCommand(seq=seq, direction=direction)
        sent.append(msg)
        pub.publish(msg)
    got = out.wait(3)
    assert [m.seq for m in got] == [1000, 1001, 1002]
    for a, b in zip(sent, got, strict=True):
        assert np.array_equal(a.direction, b.direction)
        assert b.direction.dtype == np.int8


@pytest.mark.slow
def test_sigint_stops_the_node_cleanly(start_node):
    proc = start_node(ECHO)
    proc.wait_log('echo ready')
    proc.signal(signal.SIGINT)
    wait_for(lambda: not proc.alive(), 10)
    assert proc.popen.returncode == 0


def test_domain_leases_are_exclusive():
    a = DomainLease()
    b = DomainLease()
    try:
        assert a.domain_id != b.domain_id
    finally:
        a.release()
        b.release()


@pytest.mark.slow
def test_domain_is_isolated(start_node, ros_node):
    """A node started on another domain is never matched from the test's domain."""
    other = DomainLease()
    try:
        proc = start_node(ECHO, env={'ROS_DOMAIN_ID': str(other.domain_id)})
        proc.wait_log('echo ready')
        pub = ros_node.node.create_publisher(MotorCommand, '/echo/in', 10)
        counts = []
        for _ in range(40):
            counts.append(pub.get_subscription_count())
            time.sleep(0.05)
        assert max(counts) == 0
    finally:
        other.release()


def test_the_spin_thread_survives_an_entity_destroyed_under_it(ros_node):
    """rclpy issue 1284: an entity destroyed by another thread while the executor builds its
    wait set raises InvalidHandle in the spin thread; the thread must go on spinning."""
    from rclpy.exceptions import InvalidHandle
    from rclpy.waitable import NumberOfEntities, Waitable
    from std_msgs.msg import Empty

    class DestroyedOnce(Waitable):
        def __init__(self, group):
            super().__init__(group)
            self.raised = 0

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            return None

        def is_ready(self, wait_set):
            return False

        def take_data(self):
            return None

        async def execute(self, taken_data):
            return None

        def get_num_entities(self):
            return NumberOfEntities()

        def add_to_wait_set(self, wait_set):
            if not self.raised:
                self.raised += 1
                ros_node.node.remove_waitable(self)
                raise InvalidHandle('cannot use Destroyable because destruction was requested')

    node = ros_node.node
    broken = DestroyedOnce(node.default_callback_group)
    node.add_waitable(broken)
    wait_for(lambda: broken.raised, 5)
    got = ros_node.collect(Empty, '/harness/after')
    pub = node.create_publisher(Empty, '/harness/after', 10)
    wait_for(lambda: pub.get_subscription_count() > 0, 10)
    pub.publish(Empty())
    got.wait(1, timeout=10)
    assert len(ros_node.spin_errors) == 1 and isinstance(ros_node.spin_errors[0], InvalidHandle)


def test_call_runs_in_the_spin_thread_and_returns_or_raises(ros_node):
    import threading

    def where():
        return threading.current_thread()

    assert ros_node.call(where) is ros_node._thread
    assert ros_node.call(lambda: 41 + 1) == 42

    def fails():
        raise ValueError('from the spin thread')

    try:
        ros_node.call(fails)
    except ValueError as exc:
        assert 'spin thread' in str(exc)
    else:
        raise AssertionError('call() swallowed the exception')
