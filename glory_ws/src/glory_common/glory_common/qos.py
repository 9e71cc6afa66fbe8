"""The graph's QoS profiles, one home (docs/topics.md, "QoS names").

- ``RELIABLE``: RELIABLE, VOLATILE, KEEP_LAST 10 (rclpy's default; what ``ros2 topic pub``
  offers, so a goal published by hand matches);
- ``COMMANDS``: RELIABLE, VOLATILE, KEEP_LAST 100 (``/glory/motor_cmd``: no step lost between
  the planner and the simulator or the radio bridge);
- ``LATCHED``: RELIABLE, TRANSIENT_LOCAL, KEEP_LAST 1 (``/glory/arena``, ``/glory/planner/route``:
  a late joiner gets it);
- ``SENSOR``: ``rclpy.qos.qos_profile_sensor_data`` (BEST_EFFORT, VOLATILE, KEEP_LAST 5: camera
  frames, where the newest matters and a lost one is not resent);
- ``NEWEST``: the same with KEEP_LAST 1, for a reader that wants only the newest frame (the
  tracker, the viewer: a frame not taken in time is overwritten in DDS, never queued).
"""

from __future__ import annotations

from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)

__all__ = ['COMMANDS', 'LATCHED', 'NEWEST', 'RELIABLE', 'SENSOR', 'reliable', 'sensor']


def reliable(depth: int = 10) -> QoSProfile:
    """RELIABLE, VOLATILE, KEEP_LAST ``depth``."""
    return QoSProfile(
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.VOLATILE,
        history=HistoryPolicy.KEEP_LAST,
    )


RELIABLE = reliable(10)
COMMANDS = reliable(100)
LATCHED = QoSProfile(
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
    history=HistoryPolicy.KEEP_LAST,
)
SENSOR = qos_profile_sensor_data


def sensor(reliable_delivery: bool = False, depth: int | None = None) -> QoSProfile:
    """``SENSOR`` (KEEP_LAST ``depth``, its own 5 by default), with RELIABLE delivery when
    ``reliable_delivery`` (a reliable writer still matches best-effort readers; the lockstep
    simulator's camera, where no frame may be lost)."""
    return QoSProfile(
        depth=qos_profile_sensor_data.depth if depth is None else depth,
        history=HistoryPolicy.KEEP_LAST,
        durability=qos_profile_sensor_data.durability,
        reliability=ReliabilityPolicy.RELIABLE
        if reliable_delivery
        else qos_profile_sensor_data.reliability,
    )


NEWEST = QoSProfile(
    depth=1,
    reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE,
    history=HistoryPolicy.KEEP_LAST,
)
