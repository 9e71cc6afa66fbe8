"""The camera overlay of the live view and the mission video (pure numpy + OpenCV, no rclpy).

Everything is projected through glory_vision's camera model (lens distortion included): the
ball's outline at the tracked pose (the sphere's silhouette, as the tracker fits it), the
stripe axes (the stripes' body normals n_a, n_b and the body z axis, 0.25 m long, red, green,
blue as the tracker's own overlay), a filled green dot at the tracked centre, the goal
(magenta ring on the floor) and the travelled trail; and a header band with text lines.
Colours are BGR.
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

from .markers import orientation_matrix

OUTLINE = (0, 255, 255)
CENTRE = (0, 255, 0)
AXES = ((0, 0, 255), (0, 255, 0), (255, 0, 0))
GOAL = (255, 0, 255)
TRAIL = (40, 200, 40)
HEADER_H = 34  # px per text line of the header band
AXIS_LENGTH = 0.25  # m


def _px(camera, points: np.ndarray) -> np.ndarray:
    return camera.project(np.asarray(points, float).reshape(-1, 3))


def _ok(px: np.ndarray) -> np.ndarray:
    return np.all(np.isfinite(px), axis=1) & np.all(np.abs(px) < 1e5, axis=1)


def draw_overlay(
    img: np.ndarray,
    camera,
    *,
    radius_m: float,
    centre: Sequence[float] | None = None,
    quat_xyzw: Sequence[float] | None = None,
    goal_xy: Sequence[float] | None = None,
    trail: Sequence[Sequence[float]] | None = None,
    header: Sequence[str] = (),
) -> np.ndarray:
    """Draw the overlay on ``img`` (BGR, the camera's size) in place and return it.

    ``centre`` [m] is the tracked ball centre in map, ``quat_xyzw`` its orientation (body ->
    map), ``goal_xy`` the goal on the floor [m], ``trail`` centre points (N, 3) [m].
    """
    if trail is not None and len(trail) >= 2:
        px = _px(camera, np.asarray(trail, float))
        keep = _ok(px)
        if np.count_nonzero(keep) >= 2:
            cv2.polylines(
                img,
                [px[keep].round().astype(np.int32).reshape(-1, 1, 2)],
                False,
                TRAIL,
                2,
                cv2.LINE_AA,
            )
    if goal_xy is not None and np.all(np.isfinite(goal_xy)):
        ring = np.linspace(0, 2 * np.pi, 33)
        pts = np.stack(
            [
                goal_xy[0] + 0.04 * np.cos(ring),
                goal_xy[1] + 0.04 * np.sin(ring),
                np.zeros_like(ring),
            ],
            1,
        )
        px = _px(camera, pts)
        if np.all(_ok(px)):
            cv2.polylines(
                img, [px.round().astype(np.int32).reshape(-1, 1, 2)], True, GOAL, 2, cv2.LINE_AA
            )
    if centre is not None and np.all(np.isfinite(centre)):
        c = np.asarray(centre, float)
        try:
            outline = camera.sphere_outline(c, radius_m)
        except (ValueError, np.linalg.LinAlgError):
            outline = np.zeros((0, 2))
        outline = np.asarray(outline, float).reshape(-1, 2)
        if len(outline) >= 3 and np.all(_ok(outline)):
            cv2.polylines(
                img,
                [outline.round().astype(np.int32).reshape(-1, 1, 2)],
                True,
                OUTLINE,
                2,
                cv2.LINE_AA,
            )
        if quat_xyzw is not None:
            rot = orientation_matrix(quat_xyzw)
            for k, colour in enumerate(AXES):
                px = _px(camera, np.vstack([c, c + AXIS_LENGTH * rot[:, k]]))
                if np.all(_ok(px)):
                    a, b = px.round().astype(int)
                    cv2.line(
                        img,
                        tuple(int(v) for v in a),
                        tuple(int(v) for v in b),
                        colour,
                        2,
                        cv2.LINE_AA,
                    )
        px = _px(camera, c[None])
        if np.all(_ok(px)):
            u, v = (int(round(x)) for x in px[0])
            cv2.circle(img, (u, v), 6, CENTRE, -1, cv2.LINE_AA)
    if header:
        band = HEADER_H * len(header) + 8
        img[:band] = (img[:band] * 0.35).astype(img.dtype)
        for j, line in enumerate(header):
            cv2.putText(
                img,
                line,
                (10, 26 + HEADER_H * j),
                cv2.FONT_HERSHEY_SIMPLEX,
                0.75,
                (255, 255, 255),
                2,
                cv2.LINE_AA,
            )
    return img
