"""``glory_markers`` node: /glory/markers (visualization_msgs/MarkerArray) for RViz/Foxglove.

Subscribes ``glory/pose`` (geometry_msgs/PoseStamped), ``glory/weights`` (WeightState) and
``goal_pose`` (PoseStamped, RELIABLE+VOLATILE); publishes ``glory/markers`` at ``rate`` Hz:
the ball (translucent sphere), its two stripes (oriented by the pose), the four spokes and
weights, the goal, the straight line from where the ball was when the goal came to the goal,
and the travelled path. Names are relative, so ``-r __ns:=/robot1`` moves them all.
"""

from __future__ import annotations

import math

from builtin_interfaces.msg import Duration as DurationMsg
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, PoseStamped
from glory_msgs.msg import WeightState
from rcl_interfaces.msg import ParameterDescriptor
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from .markers import MarkerOptions, PathTrace, ball_geometry


def _colour(r: float, g: float, b: float, a: float = 1.0) -> ColorRGBA:
    return ColorRGBA(r=float(r), g=float(g), b=float(b), a=float(a))


def _pt(p) -> Point:
    return Point(x=float(p[0]), y=float(p[1]), z=float(p[2]))


class MarkersNode(Node):
    def __init__(self) -> None:
        super().__init__('glory_markers')

        def d(name, default, text):
            return self.declare_parameter(
                name, default, ParameterDescriptor(description=text)
            ).value

        self.frame_id = d('frame_id', 'map', 'frame of every marker')
        rate = d('rate', 10.0, 'publish rate [Hz]')
        self.options = MarkerOptions(
            shell_radius=d('shell_radius', 0.29, 'shell radius R [m] (Table 1)'),
            spoke_length=d('spoke_length', 0.21, 'drawn spoke length from the centre [m]'),
            path_min_step=d('path_min_step', 0.005, 'path point spacing [m]'),
            path_max_points=d('path_max_points', 5000, 'path points kept (then thinned)'),
        )
        self.stripe_width = d('stripe_width', 0.03, 'stripe line width [m]')
        self.pose: PoseStamped | None = None
        self.weights: list[float] | None = None
        self.goal: PoseStamped | None = None
        self.line_start = None
        self.path = PathTrace(self.options)
        self.rejected = 0
        self.pub = self.create_publisher(MarkerArray, 'glory/markers', 10)
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_subscription(PoseStamped, 'glory/pose', self.on_pose, 10)
        self.create_subscription(WeightState, 'glory/weights', self.on_weights, 10)
        self.create_subscription(PoseStamped, 'goal_pose', self.on_goal, 10)
        self.create_timer(1.0 / max(0.1, rate), self.publish)
        self.create_timer(1.0, self.diagnostics)
        self.get_logger().info('markers ready')

    def on_pose(self, msg: PoseStamped) -> None:
        p = msg.pose.position
        if not all(math.isfinite(v) for v in (p.x, p.y, p.z)):
            self.rejected += 1
            return
        self.pose = msg
        self.path.add((p.x, p.y, p.z))

    def on_weights(self, msg: WeightState) -> None:
        pos = [float(v) for v in msg.position]
        if not all(math.isfinite(v) for v in pos):
            self.rejected += 1
            return
        self.weights = pos

    def on_goal(self, msg: PoseStamped) -> None:
        p = msg.pose.position
        if not (math.isfinite(p.x) and math.isfinite(p.y)):
            self.rejected += 1
            return
        self.goal = msg
        if self.pose is not None:
            q = self.pose.pose.position
            self.line_start = (q.x, q.y, self.options.shell_radius)
        else:
            self.line_start = None

    def _marker(self, ns: str, mid: int, kind: int, colour: ColorRGBA) -> Marker:
        m = Marker()
        m.header.frame_id = self.frame_id
        m.header.stamp = self.get_clock().now().to_msg()
        m.ns, m.id, m.type, m.action = ns, mid, kind, Marker.ADD
        m.color = colour
        m.pose.orientation.w = 1.0
        m.lifetime = DurationMsg()
        return m

    def build(self) -> MarkerArray:
        arr = MarkerArray()
        R = self.options.shell_radius
        if self.pose is not None:
            p, o = self.pose.pose.position, self.pose.pose.orientation
            centre = (p.x, p.y, p.z)
            geo = ball_geometry(centre, (o.x, o.y, o.z, o.w), self.weights, self.options)
            ball = self._marker('ball', 0, Marker.SPHERE, _colour(0.1, 0.3, 0.9, 0.35))
            ball.pose.position = _pt(centre)
            ball.scale.x = ball.scale.y = ball.scale.z = 2 * R
            arr.markers.append(ball)
            for i, circle in enumerate(geo.stripes):
                s = self._marker('stripes', i, Marker.LINE_STRIP, _colour(0.9, 0.1, 0.1))
                s.scale.x = self.stripe_width
                s.points = [_pt(q) for q in circle]
                arr.markers.append(s)
            spokes = self._marker('spokes', 0, Marker.LINE_LIST, _colour(0.6, 0.6, 0.6))
            spokes.scale.x = 0.01
            spokes.points = [_pt(q) for seg in geo.spokes for q in seg]
            arr.markers.append(spokes)
            w = self._marker('weights', 0, Marker.SPHERE_LIST, _colour(0.95, 0.75, 0.1))
            w.scale.x = w.scale.y = w.scale.z = 0.05
            w.points = [_pt(q) for q in geo.weights]
            arr.markers.append(w)
        if self.goal is not None:
            g = self.goal.pose.position
            goal = self._marker('goal', 0, Marker.CYLINDER, _colour(0.1, 0.8, 0.2, 0.8))
            goal.pose.position = Point(x=g.x, y=g.y, z=0.005)
            goal.scale.x = goal.scale.y = 0.04
            goal.scale.z = 0.01
            arr.markers.append(goal)
            if self.line_start is not None:
                line = self._marker('planned_line', 0, Marker.LINE_STRIP, _colour(0, 0, 0, 0.7))
                line.scale.x = 0.005
                line.points = [_pt(self.line_start), Point(x=g.x, y=g.y, z=R)]
                arr.markers.append(line)
        if len(self.path.points) >= 2:
            path = self._marker('path', 0, Marker.LINE_STRIP, _colour(0.1, 0.7, 0.1))
            path.scale.x = 0.01
            path.points = [_pt(q) for q in self.path.points]
            arr.markers.append(path)
        return arr

    def publish(self) -> None:
        arr = self.build()
        if arr.markers:
            self.pub.publish(arr)

    def diagnostics(self) -> None:
        st = DiagnosticStatus(
            level=DiagnosticStatus.OK if not self.rejected else DiagnosticStatus.WARN,
            name='glory_markers',
            message='ok' if not self.rejected else f'{self.rejected} non-finite inputs ignored',
            values=[KeyValue(key='path_points', value=str(len(self.path.points)))],
        )
        msg = DiagnosticArray(status=[st])
        msg.header.stamp = self.get_clock().now().to_msg()
        self.pub_diag.publish(msg)


def main(args=None) -> None:
    rclpy.init(args=args)
    node = None
    try:
        node = MarkersNode()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
