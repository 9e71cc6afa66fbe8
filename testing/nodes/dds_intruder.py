#!/usr/bin/env python3
"""A DDS participant on another host that knows the base station's address (tests only).

Stock rclpy and Fast DDS, none of the graph's configuration: the caller gives it
``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET`` and ``ROS_STATIC_PEERS=<base station>`` and no
profile file (this script never imports a Glory module but the message types, so nothing
applies ``glory_common.dds``). For ``--seconds`` it listens to the graph's pose and status,
sends goals on ``/goal_pose`` (2 Hz) and motor steps on ``/glory/motor_cmd`` (50 Hz), then
prints one JSON line: the node names it discovered, what it received, the most subscribers
its two writers ever matched.

    dds_intruder.py --seconds 12 --goal 1.0 0.5
"""

import argparse
import json
import time

from geometry_msgs.msg import PoseStamped
from glory_msgs.msg import MotorCommand, PlannerStatus
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument('--seconds', type=float, default=10.0)
    p.add_argument('--goal', type=float, nargs=2, default=(1.0, 0.5))
    args = p.parse_args()
    rclpy.init()
    node = rclpy.create_node('glory_intruder')
    got = {'poses': 0, 'statuses': 0}
    seen: set[str] = set()

    def count(key: str):
        def cb(_msg) -> None:
            got[key] += 1

        return cb

    node.create_subscription(PoseStamped, '/glory/pose', count('poses'), qos_profile_sensor_data)
    node.create_subscription(
        PlannerStatus, '/glory/planner/status', count('statuses'), qos_profile_sensor_data
    )
    reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    goal_pub = node.create_publisher(PoseStamped, '/goal_pose', reliable)
    cmd_pub = node.create_publisher(MotorCommand, '/glory/motor_cmd', reliable)
    goal = PoseStamped()
    goal.header.frame_id = 'map'
    goal.pose.position.x, goal.pose.position.y = args.goal
    goal.pose.orientation.w = 1.0
    cmd = MotorCommand()
    cmd.direction = [1, 1, -1, -1]
    most = {'goal_subscribers': 0, 'motor_subscribers': 0}
    end = time.monotonic() + args.seconds
    next_goal = next_cmd = time.monotonic()
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.01)
        now = time.monotonic()
        if now >= next_cmd:
            cmd.seq += 1
            cmd.header.stamp = node.get_clock().now().to_msg()
            cmd_pub.publish(cmd)
            next_cmd = now + 0.02
        if now >= next_goal:
            goal.header.stamp = node.get_clock().now().to_msg()
            goal_pub.publish(goal)
            next_goal = now + 0.5
            seen.update(n for n in node.get_node_names() if n != node.get_name())
            most['goal_subscribers'] = max(
                most['goal_subscribers'], goal_pub.get_subscription_count()
            )
            most['motor_subscribers'] = max(
                most['motor_subscribers'], cmd_pub.get_subscription_count()
            )
    print(json.dumps({'nodes': sorted(seen), **got, **most}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == '__main__':
    main()
