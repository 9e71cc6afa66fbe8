#!/usr/bin/env python3
"""Harness self-test node: echoes glory_msgs/MotorCommand from /echo/in to /echo/out.

The output's seq is the input's seq + ``offset`` (a parameter), so a test can tell that the
message really went through this process and its parameters.
"""

from glory_common.dds import apply_dds_profile
from glory_msgs.msg import MotorCommand
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node


class Echo(Node):
    def __init__(self) -> None:
        super().__init__('echo_motor_cmd')
        self.offset = self.declare_parameter('offset', 0).value
        self.pub = self.create_publisher(MotorCommand, '/echo/out', 10)
        self.create_subscription(MotorCommand, '/echo/in', self.on_cmd, 10)
        self.get_logger().info('echo ready')

    def on_cmd(self, msg: MotorCommand) -> None:
        msg.seq = msg.seq + self.offset
        self.pub.publish(msg)


def main(args=None) -> None:
    apply_dds_profile()  # a Glory process of the tests: the graph's transports
    rclpy.init(args=args)
    node = None
    try:
        node = Echo()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
