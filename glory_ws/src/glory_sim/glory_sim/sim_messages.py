"""The simulator's outgoing messages, built from its state (no node, no publisher).

``odometry`` is the ground truth ``/glory/sim/odom`` (frame ``map``, child ``base_link``: the
pose of the ball's centre, the twist in the body frame, REP-103 units), ``weight_state`` the
four weights on their spokes (``/glory/weights``), ``camera_info`` the rendered camera's
intrinsics beside each frame. Times are seconds on the simulation clock.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from builtin_interfaces.msg import Time as TimeMsg
from glory_msgs.msg import WeightState
from nav_msgs.msg import Odometry
import numpy as np
from sensor_msgs.msg import CameraInfo
from std_msgs.msg import Header


def stamp(t: float) -> TimeMsg:
    """``t`` [s] as a builtin_interfaces/Time (rounded to the nanosecond)."""
    ns = round(t * 1e9)
    return TimeMsg(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def to_sec(msg: TimeMsg) -> float:
    """A builtin_interfaces/Time in seconds."""
    return msg.sec + msg.nanosec * 1e-9


def odometry(
    snapshot: Any, radius: float, v_body: Sequence[float], w_body: Sequence[float]
) -> Odometry:
    """Ground truth of ``snapshot`` (a `SimCore.snapshot`): the centre at height ``radius``
    [m], the orientation (w, x, y, z) and the body-frame twist [m/s, rad/s]."""
    odom = Odometry()
    odom.header.stamp = stamp(snapshot.t)
    odom.header.frame_id = 'map'
    odom.child_frame_id = 'base_link'
    pos = odom.pose.pose.position
    pos.x, pos.y = snapshot.position
    pos.z = radius
    o = odom.pose.pose.orientation
    o.w, o.x, o.y, o.z = snapshot.quat
    lin, ang = odom.twist.twist.linear, odom.twist.twist.angular
    lin.x, lin.y, lin.z = v_body
    ang.x, ang.y, ang.z = w_body
    return odom


def weight_state(snapshot: Any) -> WeightState:
    """The weights of ``snapshot``: positions on their spokes [m] and step counts."""
    ws = WeightState()
    ws.header.stamp = stamp(snapshot.t)
    ws.header.frame_id = 'base_link'
    ws.position = np.asarray(snapshot.weight_positions, dtype=np.float64)
    ws.steps = np.asarray(snapshot.steps, dtype=np.int32)
    return ws


def camera_info(header: Header, fields: Mapping[str, Any]) -> CameraInfo:
    """The CameraInfo of a frame with ``header`` from the camera model's fields."""
    return CameraInfo(
        header=header,
        width=fields['width'],
        height=fields['height'],
        distortion_model=fields['distortion_model'],
        d=[float(v) for v in fields['d']],
        k=[float(v) for v in fields['k']],
        r=[float(v) for v in fields['r']],
        p=[float(v) for v in fields['p']],
    )
