"""Pairing of a pose's stripe orientation with the TrackerStatus of the same image (no ROS).

The tracker publishes, per image, a PoseStamped (centre and stripe orientation) and a
TrackerStatus (the orientation's confidence) with the same header stamp; they arrive in either
order. Whichever comes first waits here (a few stamps deep) for the other.
"""

from __future__ import annotations

from collections import OrderedDict

Quat = tuple[float, float, float, float]


class OrientationPairing:
    """Match orientations and confidences by image stamp (s); ``depth`` unmatched kept."""

    def __init__(self, depth: int = 10, tolerance_s: float = 1e-6) -> None:
        self.depth = depth
        self.tolerance_s = tolerance_s
        self._quats: OrderedDict[float, Quat] = OrderedDict()
        self._confs: OrderedDict[float, float] = OrderedDict()

    @staticmethod
    def _take(store: OrderedDict, stamp: float, tol: float):
        for t in store:
            if abs(t - stamp) <= tol:
                return store.pop(t)
        return None

    def _keep(self, store: OrderedDict, stamp: float, value) -> None:
        store[stamp] = value
        while len(store) > self.depth:
            store.popitem(last=False)

    def add_orientation(self, stamp: float, quat: Quat) -> tuple[float, Quat, float] | None:
        """A pose's orientation; (stamp, quat, confidence) when its confidence is here."""
        conf = self._take(self._confs, stamp, self.tolerance_s)
        if conf is None:
            self._keep(self._quats, stamp, quat)
            return None
        return stamp, quat, conf

    def add_confidence(self, stamp: float, confidence: float) -> tuple[float, Quat, float] | None:
        """A TrackerStatus's confidence; (stamp, quat, confidence) when its pose is here."""
        quat = self._take(self._quats, stamp, self.tolerance_s)
        if quat is None:
            self._keep(self._confs, stamp, confidence)
            return None
        return stamp, quat, confidence
