"""The rclpy side of the scene: the subscriptions that feed a SceneState, the shared rows.

Both live views (``markers_node`` for RViz, ``viewer_node`` for Foxglove) take their inputs
here, so they draw the same scene from the same topics: ``glory/pose`` (tracked pose),
``glory/weights``, ``goal_pose`` (RELIABLE, VOLATILE, as ``ros2 topic pub``),
``glory/planner/route`` (latched: the accepted goal's waypoints, whatever it came by) and
``glory/sim/odom`` (ground truth, only published by the simulator).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from geometry_msgs.msg import PoseStamped
from glory_common.arena_names import robot_topic
from glory_common.params import Param, params_of
from glory_common.qos import LATCHED
from glory_msgs.msg import WeightState
from nav_msgs.msg import Odometry, Path
from rclpy.node import Node
from rclpy.serialization import deserialize_message

from .markers import MarkerOptions
from .scene import ScenePalette, SceneState, SceneStyle, arena_of, camera_footprint

#: Rows shared by both live views: the drawn ball (MarkerOptions) and the scene's style.
SCENE_PARAMS: list[Param] = [
    *params_of(MarkerOptions),
    Param('stripe_width', 0.03, 'drawn stripe line width', unit='m', min=0.0, min_open=True),
    Param(
        'camera_file',
        '',
        "calibration YAML for the camera's field of view on the floor "
        "('' = glory_vision/config/camera.yaml)",
    ),
    Param('draw_arena', True, 'draw the floor outline, grid and camera field of view'),
]


def load_scene_camera(node: Node, values: dict[str, Any], needed: bool) -> Any:
    """The camera model of ``camera_file`` (a glory_vision CameraModel) when ``needed``.

    None when not needed, or when it cannot be loaded (said once in the node's log: nothing
    that needs it is drawn).
    """
    if not needed:
        return None
    from glory_vision.camera import load_camera

    try:
        return load_camera(values['camera_file'] or None)
    except (OSError, ValueError) as exc:
        node.get_logger().warning(f'no camera model ({exc}): nothing drawn that needs it')
        return None


def make_scene(
    values: dict[str, Any],
    camera: Any,
    palette: ScenePalette | None = None,
    shared: bool = True,
) -> SceneState:
    """A SceneState from the validated SCENE_PARAMS values; the arena is ``camera``'s view.

    ``palette``: the robot's colours (None: the one-robot ball's); ``shared``: it draws the
    arena, grid and camera field of view (in an arena, one robot's state only)."""
    opts = MarkerOptions(**{p.name: values[p.name] for p in params_of(MarkerOptions)})
    footprint = None
    arena = None
    if shared and values['draw_arena'] and camera is not None:
        footprint = camera_footprint(camera)
        arena = arena_of(footprint)
    style = SceneStyle(stripe_width=values['stripe_width'], arena=arena)
    return SceneState(
        options=opts, style=style, footprint=footprint, palette=palette or ScenePalette()
    )


#: Topics subscribed serialized (relative names); ``on_raw`` gets their bytes too.
RAW_TOPICS = {'weights': 'glory/weights', 'odom': 'glory/sim/odom'}


def subscribe_scene(
    node: Node,
    scene: SceneState,
    on_pose: Callable[[PoseStamped], None] | None = None,
    on_raw: Callable[[str, bytes], None] | None = None,
    robot: str = '',
) -> Callable[[], None]:
    """Feed ``scene`` from the graph's topics (relative names; ``on_pose`` also gets the pose;
    ``on_raw`` the relative name of :data:`RAW_TOPICS` and the bytes). ``robot`` ('robot2'):
    that arena robot's topics instead (``/robot2/glory/pose``, glory_common.arena_names).

    The pose and the goal are applied as they come (the travelled path needs every pose).
    Weights and ground truth arrive at the simulator's step rate (100 Hz) but only their
    latest value is drawn: they are subscribed KEEP_LAST 1 (a polled ``node`` takes only the
    newest, view/polling.py), kept serialized and decoded by the returned ``refresh()``, which
    the node calls before it draws.
    """
    latest: dict[str, bytes] = {}

    def pose(msg: PoseStamped) -> None:
        p, o = msg.pose.position, msg.pose.orientation
        if scene.on_pose((p.x, p.y, p.z), (o.x, o.y, o.z, o.w)) and on_pose is not None:
            on_pose(msg)

    def goal(msg: PoseStamped) -> None:
        scene.on_goal(msg.pose.position.x, msg.pose.position.y)

    def route(msg: Path) -> None:
        scene.on_route([(p.pose.position.x, p.pose.position.y) for p in msg.poses])

    def keep(key: str) -> Callable[[bytes], None]:
        topic = RAW_TOPICS[key]

        def cb(raw: bytes) -> None:
            latest[key] = raw
            if on_raw is not None:
                on_raw(topic, raw)

        return cb

    def refresh() -> None:
        raw = latest.pop('weights', None)
        if raw is not None:
            scene.on_weights(list(deserialize_message(raw, WeightState).position))
        raw = latest.pop('odom', None)
        if raw is not None:
            msg = deserialize_message(raw, Odometry)
            p, o = msg.pose.pose.position, msg.pose.pose.orientation
            scene.on_ground_truth((p.x, p.y, p.z), (o.x, o.y, o.z, o.w))

    def name(topic: str) -> str:
        return robot_topic(robot, topic) if robot else topic

    node.create_subscription(PoseStamped, name('glory/pose'), pose, 10)
    node.create_subscription(
        WeightState, name(RAW_TOPICS['weights']), keep('weights'), 1, raw=True
    )
    node.create_subscription(PoseStamped, name('goal_pose'), goal, 10)
    node.create_subscription(Path, name('glory/planner/route'), route, LATCHED)
    node.create_subscription(Odometry, name(RAW_TOPICS['odom']), keep('odom'), 1, raw=True)
    return refresh
