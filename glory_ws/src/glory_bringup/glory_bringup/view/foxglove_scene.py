"""The scene description (:mod:`.scene`) as Foxglove messages; ros2msg schemas.

No rclpy here: ``scene_update`` turns SceneItems into a ``foxglove.SceneUpdate`` (one entity
per item name, all in one frame), ``frame_transform`` builds a ``foxglove.FrameTransform``
(``camera_transforms``: the camera's two), and ``ros2msg_schema`` gives the ROS 2 message
definition text (``ros2msg``: the type, then every nested type after a ``====`` line, as
rosbag2 writes it into MCAP) that lets Foxglove's Plot and Raw Message panels decode the
passed-through CDR messages by field name.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from functools import cache, lru_cache
from typing import Any

from foxglove.messages import (
    Color,
    CylinderPrimitive,
    FrameTransform,
    LinePrimitive,
    LinePrimitiveLineType,
    Point3,
    Pose,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    SpherePrimitive,
    Timestamp,
    Vector3,
)

from .scene import Disc, Lines, SceneItem, Sphere

_LINE_TYPE = {
    0: LinePrimitiveLineType.LineStrip,
    1: LinePrimitiveLineType.LineLoop,
    2: LinePrimitiveLineType.LineList,
}
_IDENTITY = Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)


def timestamp(stamp_ns: int) -> Timestamp:
    """A foxglove Timestamp of ``stamp_ns`` nanoseconds."""
    return Timestamp(sec=int(stamp_ns // 1_000_000_000), nsec=int(stamp_ns % 1_000_000_000))


def _vec(p: Sequence[float]) -> Vector3:
    return Vector3(x=float(p[0]), y=float(p[1]), z=float(p[2]))


def _pose(p: Sequence[float], q: Sequence[float] | None = None) -> Pose:
    quat = _IDENTITY if q is None else Quaternion(x=q[0], y=q[1], z=q[2], w=q[3])
    return Pose(position=_vec(p), orientation=quat)


def scene_update(items: Iterable[SceneItem], frame_id: str, stamp_ns: int) -> SceneUpdate:
    """One SceneUpdate of the scene: an entity per item name (its items as primitives)."""
    ts = timestamp(stamp_ns)
    by_name: dict[str, dict[str, list]] = {}
    for item in items:
        prims = by_name.setdefault(item.name, {'spheres': [], 'lines': [], 'cylinders': []})
        c = item.colour
        colour = Color(r=c.r, g=c.g, b=c.b, a=c.a)
        s = item.shape
        if isinstance(s, Sphere):
            size = Vector3(x=s.diameter, y=s.diameter, z=s.diameter)
            for centre in s.centres:
                prims['spheres'].append(
                    SpherePrimitive(pose=_pose(centre, s.quat_xyzw), size=size, color=colour)
                )
        elif isinstance(s, Lines):
            prims['lines'].append(
                LinePrimitive(
                    type=_LINE_TYPE[int(s.kind)],
                    pose=_pose((0.0, 0.0, 0.0)),
                    thickness=float(s.width),
                    points=[Point3(x=float(p[0]), y=float(p[1]), z=float(p[2])) for p in s.points],
                    color=colour,
                )
            )
        elif isinstance(s, Disc):
            prims['cylinders'].append(
                CylinderPrimitive(
                    pose=_pose(s.centre),
                    size=Vector3(x=s.diameter, y=s.diameter, z=s.height),
                    bottom_scale=1.0,
                    top_scale=1.0,
                    color=colour,
                )
            )
    entities = [
        SceneEntity(timestamp=ts, frame_id=frame_id, id=name, **prims)
        for name, prims in by_name.items()
    ]
    return SceneUpdate(entities=entities)


def frame_transform(
    parent: str,
    child: str,
    translation: Sequence[float],
    quat_xyzw: Sequence[float],
    stamp_ns: int,
) -> FrameTransform:
    """The pose of ``child`` in ``parent`` (translation [m], rotation child -> parent)."""
    q = quat_xyzw
    return FrameTransform(
        timestamp=timestamp(stamp_ns),
        parent_frame_id=parent,
        child_frame_id=child,
        translation=_vec(translation),
        rotation=Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])),
    )


def camera_transforms(camera: Any, stamp_ns: int) -> list[FrameTransform]:
    """map -> camera (``camera``'s optical frame, a glory_vision CameraModel) and camera ->
    camera_optical_frame (identity); none without a camera model."""
    if camera is None:
        return []
    q = tuple(float(c) for c in camera.quat_xyzw)
    return [
        frame_transform('map', 'camera', camera.position, q, stamp_ns),
        frame_transform('camera', 'camera_optical_frame', (0, 0, 0), (0, 0, 0, 1), stamp_ns),
    ]


@cache
def ros2msg_schema(typename: str) -> bytes:
    """The ``ros2msg`` definition text of ``pkg/msg/Type`` with its nested types (UTF-8)."""
    text, _ = _store().generate_msgdef(typename, ros_version=2)
    return text.encode()


@lru_cache(maxsize=1)
def _store():
    from glory_bag import make_typestore

    return make_typestore()
