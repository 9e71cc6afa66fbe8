"""The demo's mission clock: when the planner accepted the goal, when the ground truth got there.

`Watcher` (rclpy, spun in its own thread) follows ``/glory/planner/status``, ``/glory/pose``
and ``/glory/sim/odom`` (robot K's of an arena, ``/robotK/glory/...``: one watcher each).
Its clock starts at the goal's acceptance, ``PlannerStatus.goal_stamp`` of the first status
naming the goal (a planner that leaves it zero: that status's own stamp,
within one status period of the acceptance, and `goal_start_source` says which), never at the
first status it happens to receive. `bag_truth_mission_time` computes the same mission time
from a recorded bag alone, to check the printed figure.
"""

from __future__ import annotations

import math
import threading
from typing import Any

# Deep queues: a watcher may be starved for seconds on a loaded machine; DDS keeps receiving
# meanwhile, and the clock start (the first status naming the goal) and the ground truth's
# entry into the tolerance must not be among the samples dropped.
QUEUE_DEPTH = 2000  # status (10 Hz) and ground truth (100 Hz) samples kept


def stamp_s(msg: Any) -> float:
    """A message's header stamp [s]."""
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


class Watcher:
    """Planner status, tracked pose and ground truth (subscriptions spun in a thread).

    Keeps every ground-truth sample after ``record_truth()`` (for the mission time) and the
    start of the mission clock (``goal_started``, from the planner's statuses).
    """

    def __init__(self, rclpy: Any, robot: str = '') -> None:
        from geometry_msgs.msg import PoseStamped
        from glory_msgs.msg import PlannerStatus
        from nav_msgs.msg import Odometry
        from rclpy.executors import SingleThreadedExecutor

        self.robot = robot
        ns = f'/{robot}' if robot else ''
        self.node = rclpy.create_node(f'glory_demo_{robot}' if robot else 'glory_demo')
        self.status = None
        self.status_count = 0
        self.pose = None
        self.odom = None
        self.odom_first = None
        self.goal: tuple[float, float] | None = None
        self.goal_start: float | None = None  # mission clock start [s, simulated]
        self.goal_start_source = ''
        self.truth: list[tuple[float, float, float]] = []  # (stamp, x, y) after the goal
        self.lock = threading.Lock()
        self.sub_status = self.node.create_subscription(
            PlannerStatus, f'{ns}/glory/planner/status', self.on_status, QUEUE_DEPTH
        )
        self.node.create_subscription(PoseStamped, f'{ns}/glory/pose', self._on_pose, 10)
        self.sub_odom = self.node.create_subscription(
            Odometry, f'{ns}/glory/sim/odom', self._on_odom, QUEUE_DEPTH
        )
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop.is_set():
            self.executor.spin_once(timeout_sec=0.05)

    def status_matched(self) -> bool:
        """This watcher's status subscription matched the planner and heard from it."""
        return self.sub_status.get_publisher_count() > 0 and self.status_count > 0

    def expect_goal(self, goal: tuple[float, float]) -> None:
        """Start watching for the planner's acceptance of ``goal`` (before sending it)."""
        with self.lock:
            self.goal = (float(goal[0]), float(goal[1]))
            self.goal_start = None
            self.truth.clear()

    def on_status(self, msg: Any) -> None:
        """A planner status: kept, and the mission clock's start when it names the goal."""
        with self.lock:
            self.status = msg
            self.status_count += 1
            if self.goal is None or self.goal_start is not None:
                return
            names_goal = (
                math.isfinite(msg.goal.x)
                and abs(msg.goal.x - self.goal[0]) < 1e-6
                and abs(msg.goal.y - self.goal[1]) < 1e-6
            )
            if not names_goal:
                return
            accepted = msg.goal_stamp.sec + msg.goal_stamp.nanosec * 1e-9
            if accepted > 0.0:
                self.goal_start = accepted
                self.goal_start_source = "PlannerStatus.goal_stamp (the goal's acceptance)"
            else:
                self.goal_start = stamp_s(msg)
                self.goal_start_source = (
                    'the first status naming the goal (this planner leaves '
                    'PlannerStatus.goal_stamp zero; within one status period of the acceptance)'
                )

    def _on_pose(self, msg: Any) -> None:
        self.pose = msg

    def _on_odom(self, msg: Any) -> None:
        if self.odom_first is None:
            self.odom_first = msg
        self.odom = msg
        if self.goal is not None:
            p = msg.pose.pose.position
            with self.lock:
                self.truth.append((stamp_s(msg), p.x, p.y))

    def truth_xy(self) -> tuple[float, float] | None:
        o = self.odom
        return None if o is None else (o.pose.pose.position.x, o.pose.pose.position.y)

    def truth_speed(self) -> float:
        o = self.odom
        if o is None:
            return 0.0
        v = o.twist.twist.linear  # norm: frame-invariant (map or base_link twist)
        return math.sqrt(v.x * v.x + v.y * v.y + v.z * v.z)

    def truth_reached(self, tol: float) -> float | None:
        """Simulated time the ground truth first came within ``tol`` of the goal (after the
        clock start), or None."""
        with self.lock:
            if self.goal is None or self.goal_start is None:
                return None
            gx, gy = self.goal
            for t, x, y in self.truth:
                if t >= self.goal_start - 1e-9 and math.hypot(x - gx, y - gy) < tol:
                    return t
        return None

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2)
        self.executor.shutdown(timeout_sec=1)
        self.node.destroy_node()


def bag_truth_mission_time(data: Any, goal: Any, tol: float) -> float | None:
    """From the bag alone: simulated seconds from the goal's arrival (the recorder's log time
    of /goal_pose, mapped onto the simulated clock through the odometry) to the ground truth's
    first sample within ``tol`` of the goal; None without one."""
    import numpy as np

    if not len(data.odom) or not len(data.goal):
        return None
    t = data.t(data.odom)
    err = np.hypot(data.odom.values[:, 0] - goal[0], data.odom.values[:, 1] - goal[1])
    inside = np.nonzero((err < tol) & (t >= 0.0))[0]
    return float(t[inside[0]]) if len(inside) else None
