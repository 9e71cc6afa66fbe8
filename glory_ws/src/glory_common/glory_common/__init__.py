"""The bottom of the Glory package graph (below glory_vision).

- ``glory_common.rotations``: every quaternion / matrix / rotation-vector conversion, the
  convention in each name (pure math and numpy).
- ``glory_common.params``: the house pattern's parameter table (``Param``), validation with
  one-line errors, and config dataclass fields that carry their own description and range.
- ``glory_common.node``: the rclpy side of the house pattern (declare, --help, diagnostics,
  the Jazzy ``main``); the only module here that imports rclpy.
"""
