"""The bottom of the Glory package graph (below glory_vision).

- ``glory_common.rotations``: every quaternion / matrix / rotation-vector conversion, the
  convention in each name (pure math and numpy).
- ``glory_common.params``: the house pattern's parameter table (``Param``), validation with
  one-line errors, and config dataclass fields that carry their own description and range.
- ``glory_common.node``: the rclpy side of the house pattern (declare, --help, diagnostics,
  the Jazzy ``main``); with ``glory_common.qos`` the only modules here that import rclpy at
  import time.
- ``glory_common.qos``: the graph's QoS profiles; ``glory_common.dds``: the Fast DDS profile.
- ``glory_common.session``: what short rclpy command-line tools share (start-up, a stop flag,
  message classes by name, namespaced topics; rclpy imported when used).
- ``glory_common.resources``: a package's files, source tree first, then the installed share;
  installed interface definitions.
"""
