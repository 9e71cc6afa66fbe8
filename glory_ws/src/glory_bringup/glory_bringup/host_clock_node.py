"""``glory_host_clock`` node: this host's own clock in a simulated graph of two hosts.

Subscribes the simulator's ``world_topic`` (``/clock``, over the link) and publishes this
host's time on ``topic`` (rosgraph_msgs/Clock) at ``rate`` Hz and on every world sample
(glory_bringup.host_clock: it runs on by itself while the link is cut, never goes back). The
nodes of the host take it as their ``/clock`` by a remap (``-r /clock:=/glory/host_clock``;
profile ``sim-base-host``). Runs on the wall clock itself. Logs when it starts and stops
following the world.
"""

from __future__ import annotations

from collections.abc import Sequence
import time

from glory_common.node import declare, run_node
from glory_common.params import Param
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from rosgraph_msgs.msg import Clock

from .host_clock import HostClock

DESCRIPTION = "glory_host_clock: this host's own clock, kept in step with the simulator's /clock"

PARAMS: list[Param] = [
    Param('world_topic', '/clock', "the world's clock (the simulator's, over the link)"),
    Param('topic', '/glory/host_clock', "this host's clock (the host's nodes remap /clock here)"),
    Param('rate', 100.0, 'publish rate while the world is silent', unit='Hz', min=1.0, max=1000.0),
    Param(
        'window', 2.0, "wall time the world's rate is measured over", unit='s', min=0.25, max=60.0
    ),
]


def _stamp(seconds: float) -> Clock:
    msg = Clock()
    msg.clock.sec = int(seconds)
    msg.clock.nanosec = int(round((seconds - int(seconds)) * 1e9)) % 1_000_000_000
    return msg


class HostClockNode(Node):
    def __init__(self) -> None:
        super().__init__('glory_host_clock')
        values = declare(self, PARAMS)
        self.clock = HostClock(window=values['window'])
        self.pub = self.create_publisher(Clock, values['topic'], 10)
        self.create_subscription(
            Clock, values['world_topic'], self.on_world, qos_profile_sensor_data
        )
        self.create_timer(1.0 / values['rate'], self.publish)
        self.following = False
        self.get_logger().info(f'host clock ready: {values["world_topic"]} -> {values["topic"]}')

    def on_world(self, msg: Clock) -> None:
        self.clock.on_world(msg.clock.sec + msg.clock.nanosec * 1e-9, time.monotonic())
        self.publish()

    def publish(self) -> None:
        reading = self.clock.now(time.monotonic())
        if reading is None:
            return
        if reading.following != self.following:
            self.following = reading.following
            if reading.following:
                self.get_logger().info(f'following the world at {reading.time:.2f} s')
            else:
                self.get_logger().warning(
                    f'no world clock: running on by itself from {reading.time:.2f} s at rate '
                    f'{self.clock.rate:.3f}'
                )
        self.pub.publish(_stamp(reading.time))


def main(args: Sequence[str] | None = None) -> int:
    return run_node(HostClockNode, DESCRIPTION, PARAMS, args)
