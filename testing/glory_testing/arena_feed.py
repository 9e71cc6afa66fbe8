"""The arena's tracker and simulator played for planner nodes in an arena (issue 26 phase B;
glory_planner's test_node_arena.py and bench/bench_arena_planners.py).

``ArenaFeed`` publishes, for every robot K of ``starts``, a pose on ``/robotK/glory/pose`` and
its TrackerStatus at 30 Hz and the weights on ``/robotK/glory/weights`` at 10 Hz as the
simulator reports them (the start's steps plus every command received before the newest),
stamped on the wall clock (the planners' use_sim_time false), and collects every robot's
reservations, motor commands, PlannerStatus and /diagnostics. A ball rests at its start until
its planner publishes a FOLLOWING reservation; then it is where that reservation puts it (an
ideal follower: the ball's dynamics are the simulator's tests; here only the planners'
protocol counts). It stays where it was when its planner publishes anything else.
"""

from __future__ import annotations

from typing import Any

from geometry_msgs.msg import PoseStamped
from glory_msgs.msg import MotorCommand, PlannerStatus, TrackerStatus, WeightState
from glory_msgs.msg import Reservation as ReservationMsg
from glory_sim.model import Model, default_robot_yaml, load_params, preset_quaternion
import numpy as np
from rclpy.qos import QoSProfile, ReliabilityPolicy

COMMANDS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
FRAME_RATE = 30.0  # Hz, the poses (the camera)


def seconds(stamp: Any) -> float:
    """Seconds of a builtin_interfaces/Time."""
    return stamp.sec + stamp.nanosec * 1e-9


class ArenaFeed:
    """The tracker and simulator of an arena for its planner nodes (module docstring).
    ``ros_node``: a glory_testing.RosNode on the planners' domain; ``starts``: robot name ->
    start centre (m, map)."""

    def __init__(self, ros_node: Any, starts: dict[str, tuple[float, float]]) -> None:
        from diagnostic_msgs.msg import DiagnosticArray

        n = self.node = ros_node.node
        self.roster = tuple(starts)
        self.steps0 = np.array(Model(load_params(default_robot_yaml())).steps)
        self.quat = preset_quaternion('paper_6_1')  # the planner's default start orientation
        self.cmds, self.res, self.status, self.pub = {}, {}, {}, {}
        for r in self.roster:
            self.cmds[r] = ros_node.collect(MotorCommand, f'/{r}/glory/motor_cmd', COMMANDS)
            self.res[r] = ros_node.collect(ReservationMsg, f'/{r}/glory/reservation')
            self.status[r] = ros_node.collect(PlannerStatus, f'/{r}/glory/planner/status')
            self.pub[r] = (
                n.create_publisher(PoseStamped, f'/{r}/glory/pose', 10),
                n.create_publisher(TrackerStatus, f'/{r}/glory/tracker/status', 10),
                n.create_publisher(WeightState, f'/{r}/glory/weights', 10),
                n.create_publisher(PoseStamped, f'/{r}/goal_pose', 10),
            )
        self.diag = ros_node.collect(DiagnosticArray, '/diagnostics')
        self.frames = 0
        self.pos = dict(starts)
        ros_node.call(lambda: n.create_timer(1.0 / FRAME_RATE, self.on_frame))

    def on_frame(self) -> None:
        stamp = self.node.get_clock().now().to_msg()
        self.frames += 1
        for r in self.roster:
            pose, tracker, weights, _ = self.pub[r]
            res = self.newest(r)
            if res is not None and res.state == ReservationMsg.FOLLOWING:
                k = np.clip((seconds(stamp) - seconds(res.t0)) / res.dt, 0, len(res.x) - 1)
                i = np.arange(len(res.x))
                self.pos[r] = (float(np.interp(k, i, res.x)), float(np.interp(k, i, res.y)))
            p = PoseStamped()
            p.header.frame_id, p.header.stamp = 'map', stamp
            p.pose.position.x, p.pose.position.y = self.pos[r]
            p.pose.position.z = 0.29
            o = p.pose.orientation
            o.w, o.x, o.y, o.z = self.quat
            pose.publish(p)
            tracker.publish(
                TrackerStatus(header=p.header, confidence=1.0, orientation_confidence=0.9)
            )
            cmds = self.cmds[r].messages
            if self.frames % 3 == 0 and cmds:
                done = np.sum([c.direction for c in cmds[:-1]], axis=0) if cmds[1:] else 0
                ws = WeightState()
                ws.header.stamp = cmds[-1].header.stamp
                ws.steps = [int(s) for s in self.steps0 + done]
                weights.publish(ws)

    def matched(self) -> bool:
        """Every planner subscribes its goals and publishes reservations and commands."""
        return all(
            self.pub[r][3].get_subscription_count() > 0
            and self.res[r].subscription.get_publisher_count() > 0
            and self.cmds[r].subscription.get_publisher_count() > 0
            for r in self.roster
        )

    def send_goal(self, robot: str, x: float, y: float) -> None:
        """A goal on ``/robot/goal_pose`` (map, stamped now)."""
        msg = PoseStamped()
        msg.header.frame_id = 'map'
        msg.header.stamp = self.node.get_clock().now().to_msg()
        msg.pose.position.x, msg.pose.position.y = float(x), float(y)
        self.pub[robot][3].publish(msg)

    def diag_values(self, robot: str) -> dict[str, str]:
        """The newest /diagnostics values of ``robot``'s planner (``glory_planner: robotK``)."""
        for arr in reversed(self.diag.messages):
            for st in arr.status:
                if st.name == f'glory_planner: {robot}':
                    return {kv.key: kv.value for kv in st.values}
        return {}

    def newest(self, robot: str, state: int | None = None, first: bool = False) -> Any:
        """``robot``'s newest reservation message (in ``state``; ``first``: the first)."""
        msgs = [m for m in self.res[robot].messages if state is None or m.state == state]
        return msgs[0 if first else -1] if msgs else None

    def gaps(self, robot: str) -> np.ndarray:
        """s between two of ``robot``'s reservation messages (as its planner wrote them)."""
        return np.diff(self.res[robot].source_stamps)
