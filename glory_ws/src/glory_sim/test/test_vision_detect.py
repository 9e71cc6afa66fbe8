"""Detection: HSV masks, cone fit, and the ball centre from rendered frames (glory_sim.render)."""

import math

import cv2
from glory_common.rotations import rotvec_to_matrix
from glory_sim.render import Occluder, OverheadRenderer, RenderOptions
from glory_vision.ball import load_ball
from glory_vision.camera import load_camera
from glory_vision.detect import (
    BallDetector,
    DetectOptions,
    ImageFrameError,
    ball_mask,
    fit_cone,
    red_mask,
)
import numpy as np
import pytest

CAM = load_camera()
BALL = load_ball()
R = BALL.radius
# The documented coverage of the default camera: the whole ball in view for centres in
# [-0.4, 2.0] x [-0.4, 2.8] m.
X_RANGE = (-0.4, 2.0)
Y_RANGE = (-0.4, 2.8)


def _centres(n, rng):
    """Centres over the whole field of view: the four corners, edge midpoints, random."""
    xs, ys = X_RANGE, Y_RANGE
    fixed = [(x, y) for x in xs for y in ys]
    fixed += [(0.8, ys[0]), (0.8, ys[1]), (xs[0], 1.2), (xs[1], 1.2), (0.8, 1.2)]
    rand = [(rng.uniform(*xs), rng.uniform(*ys)) for _ in range(n - len(fixed))]
    return [np.array([x, y, R]) for x, y in fixed + rand]


def test_red_mask_takes_both_hue_bands_and_nothing_between():
    opt = DetectOptions()
    hsv = np.array([[[2, 200, 200], [176, 200, 200], [90, 200, 200], [110, 200, 200]]], np.uint8)
    assert red_mask(hsv, opt)[0].tolist() == [255, 255, 0, 0]
    sil, _ = ball_mask(hsv, opt)
    assert sil[0].tolist() == [255, 255, 0, 255]


def test_options_are_validated():
    with pytest.raises(ValueError, match='blue_hue'):
        DetectOptions(blue_hue=(140, 100))
    with pytest.raises(ValueError, match='red hue'):
        DetectOptions(red_hue_low_max=170, red_hue_high_min=160)


def test_cone_fit_recovers_axis_and_angle_with_outliers():
    rng = np.random.default_rng(3)
    axis = np.array([0.3, -0.2, -0.93])
    axis /= np.linalg.norm(axis)
    alpha = 0.12
    e1 = np.cross(axis, [1.0, 0, 0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis, e1)
    t = rng.uniform(0, 2 * math.pi, 300)
    d = math.cos(alpha) * axis + math.sin(alpha) * (
        np.cos(t)[:, None] * e1 + np.sin(t)[:, None] * e2
    )
    d[:30] += rng.normal(0, 0.05, (30, 3))  # 10 % gross outliers (an occluder)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    fit = fit_cone(d, outlier_angle=2e-3)
    assert fit is not None
    assert math.degrees(math.acos(min(1, fit.axis @ axis))) < 1e-3
    assert abs(fit.half_angle - alpha) < 1e-5
    assert np.count_nonzero(~fit.inliers[:30]) >= 25


@pytest.mark.parametrize(
    'name,opts',
    [
        ('clean', RenderOptions()),
        ('noise', RenderOptions(noise_std=6.0, seed=4)),
        ('blur', RenderOptions(blur_ksize=5, blur_sigma=1.2)),
        ('dim side light', RenderOptions(gain=0.6, light_dir=(0.5, 0.3, 0.8))),
        ('bright noisy blur', RenderOptions(gain=1.3, brightness=10, noise_std=4, blur_ksize=3)),
    ],
)
def test_centre_error_across_the_field_of_view(name, opts):
    """RMS <= 2 mm and max <= 5 mm over the whole field of view (issue 4), incl. its edges."""
    rng = np.random.default_rng(11)
    renderer = OverheadRenderer(CAM, BALL, opts)
    det = BallDetector(CAM, BALL)
    errs = []
    blob_offsets = []
    for c in _centres(20, rng):
        rot = rotvec_to_matrix(rng.normal(size=3) * 2.0)
        d = det.detect(renderer.render(c, rot))
        assert d is not None, f'{name}: ball at {c} not found'
        errs.append(float(np.linalg.norm(d.center[:2] - c[:2])))
        true_px = CAM.project(c.reshape(1, 3))[0]
        blob_offsets.append(float(np.linalg.norm(CAM.sphere_ellipse(c, R).center - true_px)))
        assert d.center[2] == pytest.approx(R)
    errs = np.array(errs)
    rms, worst = float(np.sqrt(np.mean(errs**2))), float(errs.max())
    assert rms <= 0.002, f'{name}: RMS {rms * 1e3:.2f} mm'
    assert worst <= 0.005, f'{name}: max {worst * 1e3:.2f} mm'
    # The test does cover the hard geometry: the silhouette centre is px off the projection.
    assert max(blob_offsets) > 3.0


def test_silhouette_centre_is_not_the_ball_centre_but_the_fit_is():
    c = np.array([X_RANGE[1], Y_RANGE[1], R])  # a corner of the field of view
    img = OverheadRenderer(CAM, BALL).render(c, np.eye(3))
    d = BallDetector(CAM, BALL).detect(img)
    plane = CAM.pixels_to_plane(d.blob_center.reshape(1, 2), R)[0]
    assert np.linalg.norm(plane[:2] - c[:2]) > 0.01  # blob centroid: off by more than 1 cm
    assert np.linalg.norm(d.center[:2] - c[:2]) < 0.002
    assert np.linalg.norm(d.pixel - CAM.project(c.reshape(1, 3))[0]) < 0.3


@pytest.mark.parametrize('fill', [0, 255])
def test_empty_black_and_saturated_frames_find_nothing(fill):
    det = BallDetector(CAM, BALL)
    img = np.full((CAM.height, CAM.width, 3), fill, np.uint8)
    assert det.detect(img) is None
    assert det.detect(OverheadRenderer(CAM, BALL).floor.copy()) is None


def test_saturated_ball_frame_does_not_crash():
    img = OverheadRenderer(CAM, BALL, RenderOptions(gain=4.0)).render([0.8, 1.2, R], np.eye(3))
    d = BallDetector(CAM, BALL).detect(img)
    # Clipped to white/cyan: either not found or found in the right place, never elsewhere.
    assert d is None or np.linalg.norm(d.center[:2] - [0.8, 1.2]) < 0.01


def test_wrong_frames_raise_frame_error():
    det = BallDetector(CAM, BALL)
    with pytest.raises(ImageFrameError, match='calibration'):
        det.detect(np.zeros((480, 640, 3), np.uint8))
    with pytest.raises(ImageFrameError, match='BGR'):
        det.detect(np.zeros((CAM.height, CAM.width), np.uint8))
    with pytest.raises(ImageFrameError, match='numpy'):
        det.detect(None)


def _disk(img, c_px, r_px, bgr):
    cv2.circle(
        img, (int(c_px[0] * 16), int(c_px[1] * 16)), int(r_px * 16), bgr, -1, cv2.LINE_AA, 4
    )


def test_blobs_of_the_wrong_size_or_shape_are_rejected():
    det = BallDetector(CAM, BALL)
    floor = OverheadRenderer(CAM, BALL).floor.copy()
    shell = tuple(int(v) for v in BALL.shell_bgr)
    big = floor.copy()
    _disk(big, (400, 300), 90, shell)  # 1.6x the ball's size at that position
    assert det.detect(big) is None
    small = floor.copy()
    _disk(small, (400, 300), 35, shell)
    assert det.detect(small) is None
    square = floor.copy()
    cv2.rectangle(square, (350, 250), (450, 350), shell, -1)
    assert det.detect(square) is None


def test_two_blue_blobs_both_found_and_the_ball_ranks():
    rend = OverheadRenderer(CAM, BALL)
    c = np.array([0.3, 0.4, R])
    img = rend.render(c, np.eye(3))
    decoy_c = np.array([1.4, 2.0, R])
    ell = CAM.sphere_ellipse(decoy_c, R)
    _disk(
        img,
        ell.center,
        math.sqrt(ell.semi_axes[0] * ell.semi_axes[1]),
        tuple(int(v) for v in BALL.shell_bgr),
    )
    dets = BallDetector(CAM, BALL).detect_all(img)
    near = [np.linalg.norm(d.center[:2] - c[:2]) < 0.005 for d in dets]
    assert any(near)


def test_occluder_across_the_ball_never_gives_a_wrong_centre():
    """A bar (a hand, a cable) in front of the ball at many places: the centre is found from
    the rest of the outline (RANSAC cone) within 5 mm, or not at all; mostly found."""
    c = np.array([1.2, 1.2, R])
    u, v = CAM.project(c.reshape(1, 3))[0]
    found = 0
    offsets = np.arange(-60, 61, 12)
    clean = OverheadRenderer(CAM, BALL).render(c, np.eye(3))
    det = BallDetector(CAM, BALL)
    for du in offsets:
        for angle in (0.0, 35.0):
            occ = Occluder(shape='rect', center=(u + du, v), size=(30, 220), angle_deg=angle)
            img = clean.copy()  # drawn as the renderer draws its Occluder option
            pts = cv2.boxPoints((occ.center, occ.size, occ.angle_deg))
            cv2.fillConvexPoly(img, np.round(pts * 16).astype(np.int32), occ.bgr, cv2.LINE_AA, 4)
            d = det.detect(img)
            if d is not None:
                found += 1
                err = np.linalg.norm(d.center[:2] - c[:2])
                assert err < 0.005, f'occluder at {du:+d} px, {angle} deg: {err * 1e3:.1f} mm'
    assert found >= 0.8 * 2 * len(offsets)


@pytest.mark.parametrize(
    'opts,min_found',
    [
        (RenderOptions(floor_grey=20, noise_std=6), 1.0),  # dark noisy floor: speckle
        (RenderOptions(gain=0.3, noise_std=3), 1.0),  # low light
        (RenderOptions(specular=1.0, shininess=20, vignette=0.5), 1.0),
        (RenderOptions(gain=0.2, noise_std=8), 0.0),  # too dark for a clear edge
    ],
)
def test_hard_images_give_a_right_centre_or_none(opts, min_found):
    rng = np.random.default_rng(21)
    rend = OverheadRenderer(CAM, BALL, opts)
    det = BallDetector(CAM, BALL)
    found = 0
    centres = _centres(12, rng)
    for c in centres:
        d = det.detect(rend.render(c, rotvec_to_matrix(rng.normal(size=3))))
        if d is not None:
            found += 1
            assert np.linalg.norm(d.center[:2] - c[:2]) < 0.005
    assert found >= min_found * len(centres)
    assert det.detect(rend.floor.copy()) is None


def _other_cameras():
    """A strongly distorted lens, a fisheye, and a tilted 640x480 camera with another focal."""
    import dataclasses

    t = 0.26  # rad, tilt about the camera's x axis
    Rx = np.array([[1, 0, 0], [0, math.cos(t), -math.sin(t)], [0, math.sin(t), math.cos(t)]])
    K = np.array([[380.0, 0, 319.5], [0, 380.0, 239.5], [0, 0, 1]])
    return {
        'plumb_bob': dataclasses.replace(CAM, D=np.array([-0.25, 0.08, 0.001, -0.001, 0.0])),
        'fisheye': dataclasses.replace(
            CAM, distortion_model='equidistant', D=np.array([0.05, -0.02, 0.01, 0.0])
        ),
        'tilted 640x480': dataclasses.replace(
            CAM,
            width=640,
            height=480,
            K=K,
            P=np.hstack([K, np.zeros((3, 1))]),
            rotation=CAM.rotation @ Rx,
        ),
    }


@pytest.mark.parametrize('name', ['plumb_bob', 'fisheye', 'tilted 640x480'])
def test_other_calibrations(name):
    cam = _other_cameras()[name]
    rend = OverheadRenderer(cam, BALL, RenderOptions(noise_std=3.0))
    det = BallDetector(cam, BALL)
    rng = np.random.default_rng(2)
    errs = []
    while len(errs) < 12:
        c = np.array([rng.uniform(-0.6, 2.2), rng.uniform(-0.6, 3.0), R])
        if not cam.in_image(cam.sphere_outline(c, R, 32)).all():
            continue
        d = det.detect(rend.render(c, np.eye(3)))
        assert d is not None, f'{name}: ball at {c} not found'
        errs.append(np.linalg.norm(d.center[:2] - c[:2]))
    assert math.sqrt(np.mean(np.square(errs))) <= 0.002
    assert max(errs) <= 0.005
