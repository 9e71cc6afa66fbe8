"""The tracker's debug overlay: what it found, drawn over the camera frame (no ROS imports)."""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np

from .tracker import TrackResult

__all__ = ['AXIS_LENGTH_M', 'draw_overlay']

#: Length of the drawn body axes (x red, y green, z blue), m.
AXIS_LENGTH_M = 0.25


def draw_overlay(frame: np.ndarray, result: TrackResult, camera: Any) -> np.ndarray:
    """A copy of the BGR ``frame`` with the tracker's ``result`` drawn on it.

    The fitted outline (yellow), the projection of the ball centre (green cross), the body
    axes of the orientation when known (x red, y green, z blue, ``AXIS_LENGTH_M`` long) and
    the track state (top left). ``camera`` is the ``CameraModel`` the frame was taken with.
    """
    img = frame.copy()
    det = result.detection
    if det is not None:
        u, v = (int(round(c)) for c in det.pixel)
        if det.roi is not None:
            contour = det.roi.contour.reshape(-1, 1, 2).astype(np.int32)
            cv2.polylines(img, [contour], True, (0, 255, 255), 1)
        cv2.drawMarker(img, (u, v), (0, 255, 0), cv2.MARKER_CROSS, 12, 1)
    if result.orientation is not None and result.position is not None:
        for k, colour in ((0, (0, 0, 255)), (1, (0, 255, 0)), (2, (255, 0, 0))):
            tip = result.position + AXIS_LENGTH_M * result.orientation[:, k]
            px = camera.project(np.vstack([result.position, tip]))
            if np.all(np.isfinite(px)):
                a, b = px.round().astype(int)
                cv2.line(img, tuple(int(c) for c in a), tuple(int(c) for c in b), colour, 2)
    cv2.putText(
        img, result.state.name, (10, 24), cv2.FONT_HERSHEY_SIMPLEX, 0.7, (255, 255, 255), 2
    )
    return img
