"""The tracker's pose message from one frame's result (no node, no publisher).

The orientation in the pose (docs/vision.md): the full stripe orientation when its
confidence reaches ``min_confidence``; a yaw-only rotation about z when only the yaw is known
(one stripe seen); the identity when unknown. The text names which, for TrackerStatus.
"""

from __future__ import annotations

from typing import Any

from geometry_msgs.msg import PoseStamped
from glory_common.rotations import matrix_to_quat_xyzw, yaw_to_quat_xyzw

from glory_vision.tracker import TrackState


def pose_message(result: Any, stamp: Any, min_confidence: float) -> tuple[PoseStamped | None, str]:
    """The PoseStamped (frame ``map``, the ball's centre [m], stamped with the image's
    ``stamp``) of a tracker ``result``, None while LOST; and the orientation's kind."""
    if result.state == TrackState.LOST or result.position is None:
        return None, 'orientation unknown'
    pose = PoseStamped()
    pose.header.stamp = stamp
    pose.header.frame_id = 'map'
    p = pose.pose.position
    p.x, p.y, p.z = (float(c) for c in result.position[:3])
    q, mode = (0.0, 0.0, 0.0, 1.0), 'orientation unknown'
    if result.orientation is not None and result.orientation_confidence >= min_confidence:
        q = tuple(float(c) for c in matrix_to_quat_xyzw(result.orientation))
        unresolved = '' if result.orientation_resolved else ' (stripe symmetry unresolved)'
        mode = 'orientation full' + unresolved
    elif result.yaw is not None:
        q, mode = yaw_to_quat_xyzw(result.yaw), 'orientation yaw only'
    o = pose.pose.orientation
    o.x, o.y, o.z, o.w = q
    return pose, mode
