"""``glory_markers`` node: /glory/markers (visualization_msgs/MarkerArray) for RViz.

Subscribes ``glory/pose`` (geometry_msgs/PoseStamped), ``glory/weights`` (WeightState),
``goal_pose`` (PoseStamped, RELIABLE+VOLATILE) and ``glory/sim/odom`` (ground truth, when a
simulator publishes it); publishes ``glory/markers`` at ``rate`` Hz: the scene of
:mod:`glory_bringup.view.scene` (ball, stripes, spokes, weights, goal, planned line, travelled
path, ghost ball, arena, camera field of view), the same description the Foxglove viewer
sends. Names are relative, so ``-r __ns:=/robot1`` moves them all.
"""

from __future__ import annotations

from collections.abc import Sequence

from builtin_interfaces.msg import Duration as DurationMsg
from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Point
from glory_common.node import DiagLevel, declare, diag_status, retime, run_node
from glory_common.params import Changes, Param, make_dynamic
from rclpy.node import Node
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from .scene import Disc, LineKind, Lines, SceneItem, Sphere
from .scene_ros import SCENE_PARAMS, load_scene_camera, make_scene, subscribe_scene

DESCRIPTION = (
    'glory_markers: /glory/markers (MarkerArray) from /glory/pose, /glory/weights, /goal_pose'
)

PARAMS: list[Param] = make_dynamic(
    [
        Param('frame_id', 'map', 'frame of every marker'),
        Param('rate', 10.0, 'publish rate', unit='Hz', min=0.0, min_open=True, max=100.0),
        *SCENE_PARAMS,
    ],
    'from the next period',
    {'rate': 'only how often the markers are published'},
)

_LINE_TYPE = {
    LineKind.STRIP: Marker.LINE_STRIP,
    LineKind.LOOP: Marker.LINE_STRIP,  # closed by repeating the first point
    LineKind.LIST: Marker.LINE_LIST,
}


def _pt(p: Sequence[float]) -> Point:
    return Point(x=float(p[0]), y=float(p[1]), z=float(p[2]))


def to_marker(item: SceneItem, frame_id: str, stamp: TimeMsg) -> Marker:
    """One scene item as an RViz marker (namespace = item name, id = item index)."""
    m = Marker()
    m.header.frame_id = frame_id
    m.header.stamp = stamp
    m.ns, m.id, m.action = item.name, item.index, Marker.ADD
    c = item.colour
    m.color = ColorRGBA(r=c.r, g=c.g, b=c.b, a=c.a)
    m.pose.orientation.w = 1.0
    m.lifetime = DurationMsg()
    s = item.shape
    if isinstance(s, Sphere):
        if len(s.centres) == 1:
            m.type = Marker.SPHERE
            m.pose.position = _pt(s.centres[0])
            q = s.quat_xyzw
            m.pose.orientation.x, m.pose.orientation.y = q[0], q[1]
            m.pose.orientation.z, m.pose.orientation.w = q[2], q[3]
        else:
            m.type = Marker.SPHERE_LIST
            m.points = [_pt(p) for p in s.centres]
        m.scale.x = m.scale.y = m.scale.z = float(s.diameter)
    elif isinstance(s, Lines):
        m.type = _LINE_TYPE[s.kind]
        pts = list(s.points)
        if s.kind == LineKind.LOOP and pts:
            pts.append(pts[0])
        m.points = [_pt(p) for p in pts]
        m.scale.x = float(s.width)
    elif isinstance(s, Disc):
        m.type = Marker.CYLINDER
        m.pose.position = _pt(s.centre)
        m.scale.x = m.scale.y = float(s.diameter)
        m.scale.z = float(s.height)
    return m


class MarkersNode(Node):
    def __init__(self) -> None:
        super().__init__('glory_markers')
        values = declare(self, PARAMS, self.on_params)
        self.frame_id = values['frame_id']
        camera = load_scene_camera(self, values, needed=values['draw_arena'])
        self.scene = make_scene(values, camera)
        self.pub = self.create_publisher(MarkerArray, 'glory/markers', 10)
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.refresh = subscribe_scene(self, self.scene)
        self.timer = self.create_timer(1.0 / values['rate'], self.publish)
        self.create_timer(1.0, self.diagnostics)
        self.get_logger().info('markers ready')

    def on_params(self, changes: Changes) -> None:
        """``ros2 param set rate``: the publish timer's new period."""
        retime(self.timer, 1.0 / changes['rate'])

    def build(self) -> MarkerArray:
        stamp = self.get_clock().now().to_msg()
        self.refresh()
        return MarkerArray(
            markers=[to_marker(i, self.frame_id, stamp) for i in self.scene.items()]
        )

    def publish(self) -> None:
        arr = self.build()
        if arr.markers:
            self.pub.publish(arr)

    def diagnostics(self) -> None:
        rejected = self.scene.rejected
        st = diag_status(
            'glory_markers',
            'markers',
            DiagLevel.OK if not rejected else DiagLevel.WARN,
            'ok' if not rejected else f'{rejected} non-finite inputs ignored',
            {'path_points': len(self.scene.path.points), 'rejected': rejected},
        )
        msg = DiagnosticArray(status=[st])
        msg.header.stamp = self.get_clock().now().to_msg()
        self.pub_diag.publish(msg)


def main(args: Sequence[str] | None = None) -> int:
    # orderly_sigint: a KeyboardInterrupt inside take_message was a traceback and exit 1.
    return run_node(MarkersNode, DESCRIPTION, PARAMS, args, name='glory_markers')
