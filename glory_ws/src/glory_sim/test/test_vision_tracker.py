"""Tracker: Kalman filter, gate, states TRACKING/COASTING/LOST on rendered sequences."""

import math

from glory_sim.render import OverheadRenderer, RenderOptions
from glory_vision.ball import load_ball
from glory_vision.camera import load_camera
from glory_vision.detect import ImageFrameError
from glory_vision.tracker import (
    ConstantVelocityKalman,
    Tracker,
    TrackerConfigError,
    TrackerOptions,
    TrackState,
    load_tracker_options,
)
import numpy as np
import pytest

CAM = load_camera()
BALL = load_ball()
R = BALL.radius
DT = 1 / 30


def test_kalman_follows_constant_velocity():
    kf = ConstantVelocityKalman(0.0015, 0.1)
    kf.init([0.0, 0.0], 1.0)
    rng = np.random.default_rng(0)
    v = np.array([0.2, -0.1])
    for k in range(1, 60):
        kf.predict(DT)
        kf.update(v * k * DT + rng.normal(0, 0.0015, 2))
    assert np.allclose(kf.velocity, v, atol=0.03)
    assert np.linalg.norm(kf.position - v * 59 * DT) < 0.002
    _, _, d2 = kf.innovation(kf.position + [0.2, 0.0])
    assert d2 > 100  # 20 cm away: far outside the gate


def test_options_file_and_errors(tmp_path):
    assert load_tracker_options() == load_tracker_options(None)
    bad = tmp_path / 'bad.yaml'
    bad.write_text('meas_sigma: -1\n')
    with pytest.raises(TrackerConfigError, match='meas_sigma'):
        load_tracker_options(bad)
    bad.write_text('detect: {blue_hue_typo: [1, 2]}\n')
    with pytest.raises(TrackerConfigError, match='blue_hue_typo'):
        load_tracker_options(bad)
    with pytest.raises(FileNotFoundError):
        load_tracker_options(tmp_path / 'missing.yaml')


def _fully_visible(c):
    return bool(CAM.in_image(CAM.sphere_outline(c, R, 48)).all())


def _any_visible(c):
    return bool(CAM.in_image(CAM.sphere_outline(c, R, 48)).any()) or bool(
        CAM.in_image(CAM.project(np.reshape(c, (1, 3)))).all()
    )


def test_leaving_and_returning_states_and_accuracy():
    """LOST within two frames of the ball leaving the view, TRACKING within two frames of its
    return; tracked positions within 5 mm; a tracked frame searches only its ROI."""
    rend = OverheadRenderer(CAM, BALL, RenderOptions(noise_std=4.0, blur_ksize=3, seed=2))
    tr = Tracker(CAM, BALL)
    # out along +x (image bottom) at 0.6 m/s, then back along the same line
    xs = list(np.arange(1.6, 3.4, 0.6 * DT)) + list(np.arange(3.4, 1.4, -0.6 * DT))
    left, back = None, None
    errs, searched = [], []
    for k, x in enumerate(xs):
        c = np.array([x, 1.0, R])
        res = tr.process(rend.render(c, np.eye(3)), k * DT)
        vis_any, vis_full = _any_visible(c), _fully_visible(c)
        if left is None and not vis_any:
            left = k
        if left is not None and back is None and k > left and vis_full:
            back = k
        if left is not None and k >= left + 2 and back is None and not vis_any:
            assert res.state == TrackState.LOST, f'frame {k}: {res.state.name}'
            assert res.position is None
        if back is not None and k >= back + 2:
            assert res.state == TrackState.TRACKING, f'frame {k}: {res.state.name}'
        if res.state == TrackState.TRACKING:
            errs.append(np.linalg.norm(res.position[:2] - c[:2]))
            if vis_full and k > 0:
                searched.append(res.searched)
    assert left is not None and back is not None
    assert max(errs) < 0.005
    assert searched.count('roi') >= 0.9 * len(searched)


def test_no_ball_is_lost_and_publishes_nothing():
    tr = Tracker(CAM, BALL)
    floor = OverheadRenderer(CAM, BALL).floor.copy()
    for k in range(3):
        res = tr.process(floor, k * DT)
        assert res.state == TrackState.LOST and res.position is None


def test_occluded_frame_coasts_then_recovers():
    rend = OverheadRenderer(CAM, BALL)
    tr = Tracker(CAM, BALL)
    c = np.array([0.8, 1.2, R])
    assert tr.process(rend.render(c, np.eye(3)), 0.0).state == TrackState.TRACKING
    res = tr.process(rend.floor.copy(), DT)
    assert res.state == TrackState.COASTING
    assert np.linalg.norm(res.position[:2] - c[:2]) < 0.01
    assert tr.process(rend.render(c, np.eye(3)), 2 * DT).state == TrackState.TRACKING


def test_two_blue_blobs_keep_the_tracked_ball_and_pick_the_striped_one():
    rend = OverheadRenderer(CAM, BALL)
    c = np.array([0.4, 0.6, R])
    decoy = np.array([1.5, 2.2, R])
    img = rend.render(c, np.eye(3))
    plain = OverheadRenderer(
        CAM, type(BALL)(radius=R, shell_bgr=BALL.shell_bgr, stripe_bgr=BALL.shell_bgr)
    ).render(decoy, np.eye(3))
    box = OverheadRenderer(CAM, BALL).ball_bbox(decoy)
    u0, v0, u1, v1 = box
    img[v0:v1, u0:u1] = plain[v0:v1, u0:u1]
    # A new track takes the ball with stripes, not the plain blue sphere.
    tr = Tracker(CAM, BALL)
    res = tr.process(img, 0.0)
    assert res.state == TrackState.TRACKING
    assert np.linalg.norm(res.position[:2] - c[:2]) < 0.003
    for k in range(1, 5):
        res = tr.process(img, k * DT)
        assert np.linalg.norm(res.position[:2] - c[:2]) < 0.003


def test_bad_frames_raise_and_the_track_survives():
    rend = OverheadRenderer(CAM, BALL)
    tr = Tracker(CAM, BALL)
    c = np.array([0.8, 1.2, R])
    tr.process(rend.render(c, np.eye(3)), 0.0)
    with pytest.raises(ImageFrameError):
        tr.process(np.zeros((10, 10, 3), np.uint8), DT)
    res = tr.process(rend.render(c, np.eye(3)), 2 * DT)
    assert res.state == TrackState.TRACKING


def test_stamp_going_backwards_restarts_the_track():
    rend = OverheadRenderer(CAM, BALL)
    tr = Tracker(CAM, BALL, TrackerOptions())
    img = rend.render([0.8, 1.2, R], np.eye(3))
    tr.process(img, 10.0)
    res = tr.process(img, 5.0)
    assert res.state == TrackState.TRACKING
    assert 'restarted' in res.text
    assert math.isfinite(res.position[0])


def test_lighting_change_while_tracking():
    """Exposure and light direction change from one frame to the next: the track holds."""
    looks = [
        OverheadRenderer(CAM, BALL, RenderOptions(noise_std=3.0)),
        OverheadRenderer(CAM, BALL, RenderOptions(gain=0.55, light_dir=(0.6, -0.3, 0.75))),
        OverheadRenderer(CAM, BALL, RenderOptions(gain=1.35, brightness=15, noise_std=4.0)),
    ]
    tr = Tracker(CAM, BALL)
    for k in range(24):
        c = np.array([0.3 + 0.02 * k, 2.0 - 0.015 * k, R])
        res = tr.process(looks[(k // 4) % 3].render(c, np.eye(3)), k * DT)
        assert res.state == TrackState.TRACKING
        assert np.linalg.norm(res.position[:2] - c[:2]) < 0.004


def test_changed_thresholds_take_effect_at_the_next_frame():
    """The tracker node's dynamic rows (ros2 param set): `Tracker.use_options` between frames."""
    from dataclasses import replace

    rend = OverheadRenderer(CAM, BALL, RenderOptions())
    frame = rend.render(np.array([0.3, 0.2, R]), np.eye(3))
    tr = Tracker(CAM, BALL, TrackerOptions())
    assert tr.process(frame, 0.0).state != TrackState.LOST
    blind = replace(tr.options.detect, blue_sat_min=255, red_sat_min=255)  # no pixel that vivid
    tr.use_options(TrackerOptions(detect=blind, max_coast_frames=0))
    assert tr.process(frame, DT).state == TrackState.LOST
    tr.use_options(TrackerOptions())
    assert tr.process(frame, 2 * DT).state != TrackState.LOST
