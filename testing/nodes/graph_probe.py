#!/usr/bin/env python3
"""The test's eyes inside another host's namespace: what it sees, as JSON lines (tests only).

A Glory process (the graph's DDS profile, ``glory_common.dds``), so it joins the graph the way
any tool on that host does. One line per message: ``odom`` (/glory/sim/odom: stamp t [s],
x, y [m], speed [m/s]), ``status`` (/glory/planner/status: t, phase, text), ``pose``
(/glory/pose: t), ``diag`` (/diagnostics: name, level, message, values), and every second
``nodes`` (the node names on the graph). Runs until SIGINT.
"""

import json
import math
import sys

from glory_common.dds import apply_dds_profile


def _t(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def main() -> None:
    apply_dds_profile()
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseStamped
    from glory_msgs.msg import PlannerStatus
    from nav_msgs.msg import Odometry
    import rclpy
    from rclpy.qos import qos_profile_sensor_data

    rclpy.init()
    node = rclpy.create_node('glory_graph_probe')

    def emit(record: dict) -> None:
        sys.stdout.write(json.dumps(record) + '\n')
        sys.stdout.flush()

    def on_odom(m: Odometry) -> None:
        p, v = m.pose.pose.position, m.twist.twist.linear
        speed = math.hypot(v.x, v.y)
        emit({'k': 'odom', 't': _t(m.header.stamp), 'x': p.x, 'y': p.y, 'speed': speed})

    def on_status(m: PlannerStatus) -> None:
        emit({'k': 'status', 't': _t(m.header.stamp), 'phase': m.phase, 'text': m.text})

    def on_pose(m: PoseStamped) -> None:
        emit({'k': 'pose', 't': _t(m.header.stamp)})

    def on_diag(m: DiagnosticArray) -> None:
        for st in m.status:
            values = {kv.key: kv.value for kv in st.values}
            emit(
                {
                    'k': 'diag',
                    'name': st.name,
                    'level': st.level[0],
                    'message': st.message,
                    'values': values,
                }
            )

    node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 50)
    node.create_subscription(Odometry, '/glory/sim/odom', on_odom, 100)
    node.create_subscription(PlannerStatus, '/glory/planner/status', on_status, 10)
    node.create_subscription(PoseStamped, '/glory/pose', on_pose, qos_profile_sensor_data)
    node.create_timer(1.0, lambda: emit({'k': 'nodes', 'names': sorted(node.get_node_names())}))
    try:
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
