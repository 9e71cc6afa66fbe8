"""The camera overlays, one home: drawn over a BGR camera frame (numpy + OpenCV, no ROS imports).

Two compositions of the same parts, colours and axis length:

- :func:`draw_overlay`: the tracker's debug overlay, what it found in this frame: the fitted
  outline, the detected centre (a cross), the body axes of its orientation and its state;
- :func:`draw_pose_overlay`: the live view's and the mission video's, the tracked pose through
  the camera model (lens distortion included): the sphere's silhouette at the tracked centre
  (as the tracker fits it), the body axes, a filled dot at the centre, the goal (a ring on the
  floor), the travelled trail, and a header band of text lines.

Body axes: x red, y green, z blue (the stripes' body normals n_a, n_b and the body z axis),
``AXIS_LENGTH_M`` long. Colours are BGR.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import cv2
import numpy as np

from .tracker import TrackResult

__all__ = [
    'AXES',
    'AXIS_LENGTH_M',
    'CENTRE',
    'GOAL',
    'OUTLINE',
    'TRAIL',
    'draw_overlay',
    'draw_pose_overlay',
]

OUTLINE = (0, 255, 255)
CENTRE = (0, 255, 0)
AXES = ((0, 0, 255), (0, 255, 0), (255, 0, 0))
GOAL = (255, 0, 255)
TRAIL = (40, 200, 40)
TEXT = (255, 255, 255)
#: Length of the drawn body axes, m.
AXIS_LENGTH_M = 0.25
HEADER_LINE_PX = 34  # height of one text line of the header band
GOAL_RING_M = 0.04  # radius of the goal ring on the floor


def _px(camera: Any, points: np.ndarray) -> np.ndarray:
    return camera.project(np.asarray(points, float).reshape(-1, 3))


def _ok(px: np.ndarray) -> np.ndarray:
    """Pixels that can be drawn (finite, not far outside any image)."""
    return np.all(np.isfinite(px), axis=1) & np.all(np.abs(px) < 1e5, axis=1)


def _polyline(img: np.ndarray, px: np.ndarray, closed: bool, colour, thickness: int) -> None:
    pts = px.round().astype(np.int32).reshape(-1, 1, 2)
    cv2.polylines(img, [pts], closed, colour, thickness, cv2.LINE_AA)


def _draw_body_axes(
    img: np.ndarray, camera: Any, centre: np.ndarray, rotation: np.ndarray
) -> None:
    """The body axes (columns of ``rotation``, body -> map) from ``centre`` [m], in place."""
    for k, colour in enumerate(AXES):
        px = _px(camera, np.vstack([centre, centre + AXIS_LENGTH_M * rotation[:, k]]))
        if np.all(_ok(px)):
            a, b = px.round().astype(int)
            cv2.line(img, (int(a[0]), int(a[1])), (int(b[0]), int(b[1])), colour, 2, cv2.LINE_AA)


def draw_overlay(frame: np.ndarray, result: TrackResult, camera: Any) -> np.ndarray:
    """A copy of the BGR ``frame`` with the tracker's ``result`` drawn on it.

    The fitted outline, the projection of the ball centre (a cross), the body axes of the
    orientation when known and the track state (top left). ``camera`` is the ``CameraModel``
    the frame was taken with.
    """
    img = frame.copy()
    det = result.detection
    if det is not None:
        u, v = (int(round(c)) for c in det.pixel)
        if det.roi is not None:
            contour = det.roi.contour.reshape(-1, 1, 2).astype(np.int32)
            cv2.polylines(img, [contour], True, OUTLINE, 1)
        cv2.drawMarker(img, (u, v), CENTRE, cv2.MARKER_CROSS, 12, 1)
    if result.orientation is not None and result.position is not None:
        _draw_body_axes(img, camera, np.asarray(result.position, float), result.orientation)
    cv2.putText(img, result.state.name, (10, 24), cv2.FONT_HERSHEY_SIMPLEX, 0.7, TEXT, 2)
    return img


def _draw_trail(img: np.ndarray, camera: Any, trail: Sequence[Sequence[float]]) -> None:
    if len(trail) < 2:
        return
    px = _px(camera, np.asarray(trail, float))
    keep = _ok(px)
    if np.count_nonzero(keep) >= 2:
        _polyline(img, px[keep], False, TRAIL, 2)


def _draw_goal(img: np.ndarray, camera: Any, goal_xy: Sequence[float]) -> None:
    if not np.all(np.isfinite(goal_xy)):
        return
    ring = np.linspace(0, 2 * np.pi, 33)
    x = goal_xy[0] + GOAL_RING_M * np.cos(ring)
    y = goal_xy[1] + GOAL_RING_M * np.sin(ring)
    px = _px(camera, np.stack([x, y, np.zeros_like(ring)], 1))
    if np.all(_ok(px)):
        _polyline(img, px, True, GOAL, 2)


def _draw_ball(
    img: np.ndarray, camera: Any, centre: np.ndarray, radius_m: float, rotation: Any
) -> None:
    try:
        outline = np.asarray(camera.sphere_outline(centre, radius_m), float).reshape(-1, 2)
    except (ValueError, np.linalg.LinAlgError):
        outline = np.zeros((0, 2))
    if len(outline) >= 3 and np.all(_ok(outline)):
        _polyline(img, outline, True, OUTLINE, 2)
    if rotation is not None:
        _draw_body_axes(img, camera, centre, np.asarray(rotation, float))
    px = _px(camera, centre[None])
    if np.all(_ok(px)):
        u, v = (int(round(x)) for x in px[0])
        cv2.circle(img, (u, v), 6, CENTRE, -1, cv2.LINE_AA)


def _draw_header(img: np.ndarray, header: Sequence[str]) -> None:
    band = HEADER_LINE_PX * len(header) + 8
    img[:band] = (img[:band] * 0.35).astype(img.dtype)
    for j, line in enumerate(header):
        org = (10, 26 + HEADER_LINE_PX * j)
        cv2.putText(img, line, org, cv2.FONT_HERSHEY_SIMPLEX, 0.75, TEXT, 2, cv2.LINE_AA)


def draw_pose_overlay(
    img: np.ndarray,
    camera: Any,
    *,
    radius_m: float,
    centre: Sequence[float] | None = None,
    rotation: np.ndarray | None = None,
    goal_xy: Sequence[float] | None = None,
    trail: Sequence[Sequence[float]] | None = None,
    header: Sequence[str] = (),
) -> np.ndarray:
    """Draw the tracked pose on ``img`` (BGR, writable, the camera's size) in place; return it.

    ``centre`` [m] is the tracked ball centre in map, ``rotation`` its orientation (3x3, body
    -> map; None: not known, no axes), ``radius_m`` the shell radius, ``goal_xy`` the goal on
    the floor [m], ``trail`` centre points (N, 3) [m], ``header`` lines of text on a dark band.
    """
    if trail is not None:
        _draw_trail(img, camera, trail)
    if goal_xy is not None:
        _draw_goal(img, camera, goal_xy)
    if centre is not None and np.all(np.isfinite(centre)):
        _draw_ball(img, camera, np.asarray(centre, float), radius_m, rotation)
    if header:
        _draw_header(img, header)
    return img
