"""The trackers' messages from one frame's result (no node, no publisher).

The one-ball tracker's orientation in the pose (docs/vision.md): the full stripe orientation
when its confidence reaches ``min_confidence``; a yaw-only rotation about z when only the yaw
is known (one stripe seen); the identity when unknown. The text names which, for
TrackerStatus.

The arena tracker's (issue 26): per robot K its pose and status on ``/robotK/...``
(:func:`robot_topic`, the one place its names are built), by the same rules: the robot's own
stripe orientation (its stripes' colour) when confident, yaw only, or the identity with
``orientation_confidence`` 0 ("orientation unknown").
"""

from __future__ import annotations

from typing import Any

from geometry_msgs.msg import PoseStamped
from glory_common.rotations import matrix_to_quat_xyzw, yaw_to_quat_xyzw
from glory_msgs.msg import TrackerStatus

from glory_vision.tracker import TrackState

IDENTITY_XYZW = (0.0, 0.0, 0.0, 1.0)
ORIENTATION_UNKNOWN = 'orientation unknown'


def centre_pose(stamp: Any, position: Any, quat_xyzw: Any = IDENTITY_XYZW) -> PoseStamped:
    """A PoseStamped in ``map`` stamped ``stamp``: a ball's centre ``position`` (3,) m and
    the rotation ``quat_xyzw`` body -> map."""
    pose = PoseStamped()
    pose.header.stamp = stamp
    pose.header.frame_id = 'map'
    p = pose.pose.position
    p.x, p.y, p.z = (float(c) for c in position[:3])
    o = pose.pose.orientation
    o.x, o.y, o.z, o.w = (float(c) for c in quat_xyzw)
    return pose


def pose_message(result: Any, stamp: Any, min_confidence: float) -> tuple[PoseStamped | None, str]:
    """The PoseStamped (frame ``map``, the ball's centre [m], stamped with the image's
    ``stamp``) of a tracker ``result``, None while LOST; and the orientation's kind."""
    if result.state == TrackState.LOST or result.position is None:
        return None, ORIENTATION_UNKNOWN
    q, mode = IDENTITY_XYZW, ORIENTATION_UNKNOWN
    if result.orientation is not None and result.orientation_confidence >= min_confidence:
        q = tuple(float(c) for c in matrix_to_quat_xyzw(result.orientation))
        unresolved = '' if result.orientation_resolved else ' (stripe symmetry unresolved)'
        mode = 'orientation full' + unresolved
    elif result.yaw is not None:
        q, mode = yaw_to_quat_xyzw(result.yaw), 'orientation yaw only'
    return centre_pose(stamp, result.position, q), mode


def robot_status_message(
    track: Any, stamp: Any, latency: float, received: int, dropped: int, orientation: str
) -> TrackerStatus:
    """An arena robot's TrackerStatus for one frame (its pose: :func:`pose_message` of its
    ``RobotTrack``): its state, position and orientation confidences, the text saying how it
    was identified and which ``orientation`` its pose has (pose_message's kind)."""
    status = TrackerStatus()
    status.header.stamp = stamp
    status.header.frame_id = 'map'
    status.state = int(track.state)
    status.confidence = float(track.confidence)
    status.orientation_confidence = float(track.orientation_confidence)
    status.latency = float(max(0.0, latency))
    status.frames_received = int(received)
    status.frames_dropped = int(dropped)
    status.text = f'{track.name} {track.state.name}{_identified(track)}; {orientation}'
    return status


def _identified(track: Any) -> str:
    if not track.identified_by:
        return ''
    look = track.appearance
    hue = '' if look is None or look.hue_deg is None else f', stripe hue {look.hue_deg:.0f} deg'
    return f' by {track.identified_by}{hue}'
