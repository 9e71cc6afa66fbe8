"""The one image conversion (mono8 where allowed, writable copies) and the one overlay."""

from __future__ import annotations

from glory_vision.camera import load_camera
from glory_vision.imageconv import (
    ENCODINGS,
    SUPPORTED_ENCODINGS,
    EncodingError,
    fields_to_bgr,
    image_to_bgr,
)
from glory_vision.overlay import AXES, AXIS_LENGTH_M, CENTRE, GOAL, draw_overlay, draw_pose_overlay
from glory_vision.tracker import TrackResult, TrackState
import numpy as np
import pytest

RADIUS_M = 0.29  # the shell radius (glory_sim robot parameters)


def test_mono8_only_where_allowed_and_grey():
    grey = np.arange(20, dtype=np.uint8).reshape(4, 5)
    with pytest.raises(EncodingError, match='mono'):
        fields_to_bgr('mono8', 4, 5, 5, grey.tobytes())
    bgr = fields_to_bgr('mono8', 4, 5, 5, grey.tobytes(), allow_mono=True)
    assert bgr.shape == (4, 5, 3) and np.array_equal(bgr[..., 1], grey)
    assert np.array_equal(bgr[..., 0], bgr[..., 2])
    assert 'mono8' in ENCODINGS and 'mono8' not in SUPPORTED_ENCODINGS
    with pytest.raises(EncodingError, match='16UC1'):
        fields_to_bgr('16UC1', 4, 5, 10, bytes(40), allow_mono=True)


def test_bgr8_is_a_view_unless_writable_is_asked():
    img = np.random.default_rng(1).integers(0, 255, (3, 4, 3), dtype=np.uint8)
    view = fields_to_bgr('bgr8', 3, 4, 12, img.tobytes())
    assert not view.flags.writeable  # a view of the bytes
    copy = fields_to_bgr('bgr8', 3, 4, 12, img.tobytes(), writable=True)
    assert copy.flags.writeable and copy.flags.c_contiguous and np.array_equal(copy, img)


def test_image_to_bgr_reads_a_message_with_padded_rows():
    img = np.random.default_rng(2).integers(0, 255, (3, 4, 3), dtype=np.uint8)
    rgba = np.concatenate([img[..., ::-1], np.full((3, 4, 1), 255, np.uint8)], axis=2)
    padded = np.zeros((3, 20), np.uint8)
    padded[:, :16] = rgba.reshape(3, 16)

    class Msg:
        encoding, height, width, step, data = 'rgba8', 3, 4, 20, padded.tobytes()

    assert np.array_equal(image_to_bgr(Msg()), img)


def _pixel(camera, point) -> tuple[int, int]:
    u, v = camera.project(np.asarray(point, float).reshape(1, 3))[0]
    return int(round(u)), int(round(v))


def test_pose_overlay_draws_centre_axes_and_goal_where_the_camera_sees_them():
    camera = load_camera()
    img = np.zeros((camera.height, camera.width, 3), np.uint8)
    centre = np.array([0.4, 0.3, RADIUS_M])
    out = draw_pose_overlay(
        img, camera, radius_m=RADIUS_M, centre=centre, rotation=np.eye(3), goal_xy=(-0.3, 0.2)
    )
    assert out is img  # in place
    u, v = _pixel(camera, centre)
    assert tuple(img[v, u]) == CENTRE
    for k, colour in enumerate(AXES):  # a pixel near the far end of each body axis
        tip = centre + 0.9 * AXIS_LENGTH_M * np.eye(3)[:, k]
        u, v = _pixel(camera, tip)
        patch = img[v - 2 : v + 3, u - 2 : u + 3].reshape(-1, 3)
        assert any(tuple(p) == colour for p in patch), (k, patch)
    u, v = _pixel(camera, (-0.3 + 0.04, 0.2, 0.0))  # on the goal ring
    patch = img[v - 2 : v + 3, u - 2 : u + 3].reshape(-1, 3)
    assert any(tuple(p) == GOAL for p in patch)


def test_pose_overlay_ignores_what_is_not_known():
    camera = load_camera()
    img = np.zeros((camera.height, camera.width, 3), np.uint8)
    draw_pose_overlay(
        img, camera, radius_m=RADIUS_M, centre=(np.nan, 0.0, 0.1), goal_xy=(np.inf, 0)
    )
    assert not img.any()
    draw_pose_overlay(img, camera, radius_m=RADIUS_M, header=['t = 1.00 s'])
    assert img[:20].any() and not img[60:].any()


def test_tracker_overlay_is_a_copy_with_the_state():
    camera = load_camera()
    frame = np.zeros((camera.height, camera.width, 3), np.uint8)
    result = TrackResult(
        state=TrackState.LOST,
        position=None,
        velocity=None,
        confidence=0.0,
        detection=None,
        orientation=None,
        orientation_confidence=0.0,
        orientation_resolved=False,
        yaw=None,
        searched='full',
    )
    out = draw_overlay(frame, result, camera)
    assert not frame.any() and out[:30, :80].any()
