"""Pairing of a tracker pose with the TrackerStatus of the same image (no ROS).

The tracker publishes, per image, a PoseStamped (centre and stripe orientation) and a
TrackerStatus (the position's and the orientation's confidence) with the same header stamp;
they arrive in either order. Whichever comes first waits here (a few stamps deep) for the
other; a pose pushed out unpaired is counted (`unpaired_poses`) and never used.
"""

from __future__ import annotations

from collections import OrderedDict
from typing import Any


class StampPairing:
    """Match poses and statuses by image stamp (s); ``depth`` unmatched of each kept."""

    def __init__(self, depth: int = 10, tolerance_s: float = 1e-6) -> None:
        self.depth = depth
        self.tolerance_s = tolerance_s
        self._poses: OrderedDict[float, Any] = OrderedDict()
        self._statuses: OrderedDict[float, Any] = OrderedDict()
        self.unpaired_poses = 0

    @staticmethod
    def _take(store: OrderedDict, stamp: float, tol: float):
        for t in store:
            if abs(t - stamp) <= tol:
                return store.pop(t)
        return None

    def _keep(self, store: OrderedDict, stamp: float, value) -> int:
        store[stamp] = value
        dropped = 0
        while len(store) > self.depth:
            store.popitem(last=False)
            dropped += 1
        return dropped

    def add_pose(self, stamp: float, pose: Any) -> tuple[float, Any, Any] | None:
        """A pose; (stamp, pose, status) when its status is here, else it waits."""
        status = self._take(self._statuses, stamp, self.tolerance_s)
        if status is None:
            self.unpaired_poses += self._keep(self._poses, stamp, pose)
            return None
        return stamp, pose, status

    def add_status(self, stamp: float, status: Any) -> tuple[float, Any, Any] | None:
        """A status; (stamp, pose, status) when its pose is here, else it waits (a LOST or
        refused frame has no pose: it is pushed out unused)."""
        pose = self._take(self._poses, stamp, self.tolerance_s)
        if pose is None:
            self._keep(self._statuses, stamp, status)
            return None
        return stamp, pose, status
