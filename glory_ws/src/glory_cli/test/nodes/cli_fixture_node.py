#!/usr/bin/env python3
"""A node for glory_cli's tests: something for every `ros2` verb to talk to.

Node ``cli_fixture``: publishes /chatter (std_msgs/String, 20 Hz, RELIABLE/VOLATILE) and
/latched (std_msgs/String, TRANSIENT_LOCAL, once), subscribes /cli_in (std_msgs/String,
BEST_EFFORT), serves /cli_fixture/stop (std_srvs/Trigger) and the action /fibonacci
(test_msgs/action/Fibonacci, feedback per step), and declares parameters gain (double),
label (string), count (int), enabled (bool), limits (double array), nested.depth (int).
Logs 'cli_fixture ready' once everything exists.
"""

import time

import rclpy
from rclpy.action import ActionServer
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String
from std_srvs.srv import Trigger
from test_msgs.action import Fibonacci


class Fixture(Node):
    def __init__(self) -> None:
        super().__init__('cli_fixture')
        self.declare_parameter('gain', 0.5)
        self.declare_parameter('label', 'glory')
        self.declare_parameter('count', 3)
        self.declare_parameter('enabled', True)
        self.declare_parameter('limits', [0.1, 0.2])
        self.declare_parameter('nested.depth', 2)
        self.chatter = self.create_publisher(String, '/chatter', 10)
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.latched = self.create_publisher(String, '/latched', latched)
        self.latched.publish(String(data='latched hello'))
        best_effort = QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT)
        self.create_subscription(String, '/cli_in', self.on_in, best_effort)
        self.create_service(Trigger, '/cli_fixture/stop', self.on_stop)
        ActionServer(self, Fibonacci, '/fibonacci', self.on_goal)
        self.count = 0
        self.create_timer(0.05, self.tick)
        self.get_logger().info('cli_fixture ready')

    def tick(self) -> None:
        self.count += 1
        self.chatter.publish(String(data=f'hello {self.count}'))

    def on_in(self, msg: String) -> None:
        self.get_logger().info(f'cli_in: {msg.data}')

    def on_stop(self, _req: Trigger.Request, resp: Trigger.Response) -> Trigger.Response:
        resp.success = True
        resp.message = 'stopped'
        self.get_logger().info('stop called')
        return resp

    def on_goal(self, handle):  # noqa: ANN001, ANN201
        seq = [0, 1]
        feedback = Fibonacci.Feedback()
        for i in range(1, handle.request.order):
            seq.append(seq[i] + seq[i - 1])
            feedback.sequence = seq
            handle.publish_feedback(feedback)
            time.sleep(0.05)
        handle.succeed()
        return Fibonacci.Result(sequence=seq)


def main() -> None:
    rclpy.init()
    node = Fixture()
    executor = MultiThreadedExecutor(num_threads=2)
    executor.add_node(node)
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
