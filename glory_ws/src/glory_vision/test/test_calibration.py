"""Camera calibration recovers a KNOWN camera from real (synthesized) images.

Checkerboard views are rendered through a known camera (K, plumb_bob distortion): every pixel
is undistorted to its ray, the ray meets the board plane, the board texture is sampled with
cv2.remap, 2x2 supersampled, plus sensor noise. Floor points are projected through the known
camera pose with the shared CameraModel and 0.3 px noise. The calibration must give back the
focal length within 1 % and the camera position within 1 cm.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
import subprocess
import sys

import cv2
from glory_vision import calibration as cal
from glory_vision.ball import load_ball
from glory_vision.camera import CameraModel, load_camera
import numpy as np
import pytest
import yaml

SCRIPT = Path(__file__).resolve().parents[1] / 'scripts' / 'calibrate.py'
W, H = 800, 600
K_TRUE = np.array([[520.0, 0.0, 403.2], [0.0, 518.0, 297.1], [0.0, 0.0, 1.0]])
D_TRUE = np.array([-0.18, 0.05, 0.0008, -0.0005, 0.0])
BOARD = cal.BoardSpec(9, 6, 0.05)
BALL_R = load_ball().radius


def _true_camera(K=K_TRUE, D=D_TRUE) -> CameraModel:
    """The known mounted camera: 2.6 m up, turned 0.2 rad about z, tilted ~2 deg."""
    return cal.mounted_camera(K, D, (W, H))


_floor_grid = cal.floor_grid
_floor_points = cal.seen_floor_points


@pytest.fixture(scope='module')
def views():
    """12 rendered board views: [(name, grey image, rvec, tvec)], unevenly lit, half blurred."""
    poses = cal.board_view_poses(K_TRUE, D_TRUE, BOARD, (W, H), 12, seed=1)
    rng = np.random.default_rng(2)
    # Uneven light (a gradient over the image), a slightly soft lens, sensor noise.
    yy, xx = np.mgrid[0:H, 0:W]
    out = []
    for i, (rvec, tvec) in enumerate(poses):
        img = cal.render_board_image(K_TRUE, D_TRUE, rvec, tvec, BOARD, (W, H)).astype(float)
        angle = rng.uniform(0.0, 2.0 * math.pi)
        light = 0.75 + 0.25 * ((xx * math.cos(angle) + yy * math.sin(angle)) / max(W, H))
        img = cv2.GaussianBlur(img * light, (0, 0), 0.7 if i % 2 else 0.01)
        img = np.clip(img + rng.normal(0.0, 2.0, img.shape), 0, 255).astype(np.uint8)
        out.append((f'view{i:02d}.png', img, rvec, tvec))
    return out


@pytest.fixture(scope='module')
def intrinsics(views):
    return cal.calibrate_intrinsics([(n, im) for n, im, _, _ in views], BOARD)


@pytest.fixture(scope='module')
def image_dir(views, tmp_path_factory):
    d = tmp_path_factory.mktemp('board')
    for name, img, _, _ in views:
        # Colour images as a camera writes them.
        assert cv2.imwrite(str(d / name), cv2.cvtColor(img, cv2.COLOR_GRAY2BGR))
    return d


def test_rendered_corners_are_where_the_camera_projects_them(views):
    obj = BOARD.object_points().astype(float)
    for _name, img, rvec, tvec in views[:4]:
        found = cal.find_board(img, BOARD)
        assert found is not None
        truth, _ = cv2.projectPoints(obj, rvec, tvec, K_TRUE, D_TRUE)
        truth = truth.reshape(-1, 2)
        # The detector may start from either end of the (symmetric) board.
        err = min(
            np.abs(found - truth).max(),
            np.abs(found[::-1] - truth).max(),
        )
        assert err < 0.25, f'corner off by {err:.3f} px'


def test_intrinsics_recover_the_focal_length(intrinsics):
    intr = intrinsics
    assert intr.rejected == ()
    assert len(intr.used) == 12
    assert (intr.width, intr.height) == (W, H)
    fx_err = intr.K[0, 0] / K_TRUE[0, 0] - 1.0
    fy_err = intr.K[1, 1] / K_TRUE[1, 1] - 1.0
    print(f'focal error fx {100 * fx_err:+.4f} %, fy {100 * fy_err:+.4f} %')
    assert abs(fx_err) < 0.01 and abs(fy_err) < 0.01
    # Tighter than the issue asks: the camera height scales with the focal length.
    assert abs(fx_err) < 0.002 and abs(fy_err) < 0.002
    assert abs(intr.K[0, 2] - K_TRUE[0, 2]) < 1.5 and abs(intr.K[1, 2] - K_TRUE[1, 2]) < 1.5
    assert intr.rms_px < 0.2
    assert 0 < intr.focal_rel_std < 0.002
    # The lens model: pixels over the whole image map to the same rays as the true lens.
    grid = np.array([[u, v] for u in (0, 200, 400, 600, 799) for v in (0, 150, 300, 450, 599)])
    n_true = cv2.undistortPoints(grid.reshape(-1, 1, 2).astype(float), K_TRUE, D_TRUE)
    px_back, _ = cv2.projectPoints(
        np.concatenate([n_true.reshape(-1, 2), np.ones((len(grid), 1))], axis=1),
        np.zeros(3),
        np.zeros(3),
        intr.K,
        intr.D,
    )
    lens_err = np.linalg.norm(px_back.reshape(-1, 2) - grid, axis=1).max()
    print(f'lens model max pixel error over the image {lens_err:.3f} px')
    assert lens_err < 1.0


def test_pose_from_noisy_floor_points_within_1_cm(intrinsics):
    truth = _true_camera()
    xyz = _floor_grid(5)
    errors, angles = [], []
    for seed in range(10):
        pose = cal.estimate_floor_pose(intrinsics, _floor_points(truth, xyz, 0.3, seed))
        err = float(np.linalg.norm(pose.position - truth.position))
        errors.append(err)
        rel = pose.rotation.T @ truth.rotation
        angles.append(math.degrees(math.acos(min(1.0, (np.trace(rel) - 1.0) / 2.0))))
        assert pose.rms_px < 0.6
        # The reported uncertainty is honest: the error is within 4 std on each axis.
        assert np.all(np.abs(pose.position - truth.position) < 4 * pose.position_std + 2e-3)
    print(
        f'camera position error over 10 seeds: max {1000 * max(errors):.2f} mm, '
        f'RMS {1000 * math.sqrt(np.mean(np.square(errors))):.2f} mm; '
        f'rotation error max {max(angles):.3f} deg'
    )
    assert max(errors) < 0.01
    assert max(angles) < 0.25


def test_pose_exact_without_noise_and_with_non_floor_points():
    truth = _true_camera()
    intr = cal.intrinsics_from_camera(truth)
    xyz = _floor_grid(3)
    xyz[4, 2] = 0.3  # one marker on a box, 0.3 m up: the points are no longer coplanar
    pose = cal.estimate_floor_pose(intr, _floor_points(truth, xyz, 0.0, 0))
    assert np.linalg.norm(pose.position - truth.position) < 1e-6
    assert np.abs(pose.rotation - truth.rotation).max() < 1e-7
    # Four points, the minimum, coplanar (IPPE).
    pose4 = cal.estimate_floor_pose(intr, _floor_points(truth, _floor_grid(2), 0.0, 0))
    assert np.linalg.norm(pose4.position - truth.position) < 1e-6


def test_shipped_default_camera_is_recovered():
    """The pose of config/camera.yaml (the renderer's and tracker's default) from its points."""
    default = load_camera()
    pose = cal.estimate_floor_pose(
        cal.intrinsics_from_camera(default), _floor_points(default, _floor_grid(4), 0.3, 7)
    )
    assert np.linalg.norm(pose.position - default.position) < 0.01
    model = cal.make_camera_model(cal.intrinsics_from_camera(default), pose)
    assert np.allclose(model.K, default.K)
    assert np.allclose(model.P[:, :3], default.K)  # no distortion: the rectified K is K


def test_calibrated_model_locates_the_ball_centre_within_1_cm(intrinsics):
    """What the tracker does with the file: pixel of the ball centre -> map on z = R."""
    truth = _true_camera()
    pose = cal.estimate_floor_pose(intrinsics, _floor_points(truth, _floor_grid(5), 0.3, 3))
    model = cal.make_camera_model(intrinsics, pose)
    centres = np.array([[x, y, BALL_R] for x in (0.0, 0.8, 1.6) for y in (0.0, 1.2, 2.4)])
    back = model.pixels_to_plane(truth.project(centres), BALL_R)
    err = np.linalg.norm(back - centres, axis=1).max()
    print(f'ball centre error through the calibrated model: max {1000 * err:.2f} mm')
    assert err < 0.01


@pytest.mark.slow
def test_script_end_to_end(image_dir, tmp_path):
    truth = _true_camera()
    fps = _floor_points(truth, _floor_grid(5), 0.3, 11)
    floor = tmp_path / 'floor.yaml'
    floor.write_text(
        yaml.safe_dump(
            {
                'points': [
                    {'name': p.name, 'map': list(p.map_xyz[:2]), 'pixel': list(p.pixel)}
                    for p in fps
                ]
            }
        )
    )
    out = tmp_path / 'cfg' / 'camera.yaml'
    cmd = [
        sys.executable,
        str(SCRIPT),
        '--board',
        '9x6',
        '--square',
        '0.05',
        '--images',
        str(image_dir / '*.png'),
        '--floor-points',
        str(floor),
        '--out',
        str(out),
        '--size',
        '800x600',
        '--json',
        '--corners-dir',
        str(tmp_path / 'corners'),
    ]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    model = load_camera(out)
    assert abs(model.fx / K_TRUE[0, 0] - 1) < 0.01
    assert np.linalg.norm(model.position - truth.position) < 0.01
    assert summary['floor_points'] == 25 and len(summary['images_used']) == 12
    assert len(list((tmp_path / 'corners').glob('*_corners.png'))) == 12
    # ROS camera_info layout, readable by camera_calibration_parsers.
    data = yaml.safe_load(out.read_text())
    assert data['image_width'] == 800 and data['camera_matrix']['rows'] == 3
    assert len(data['projection_matrix']['data']) == 12
    # A second run keeps the previous file as .bak, and --intrinsics-from redoes the pose only.
    csv_path = tmp_path / 'floor.csv'
    csv_path.write_text(
        'name,x,y,u,v\n'
        + ''.join(
            f'{p.name},{p.map_xyz[0]},{p.map_xyz[1]},{p.pixel[0]},{p.pixel[1]}\n' for p in fps[:9]
        )
    )
    r2 = subprocess.run(
        [
            sys.executable,
            str(SCRIPT),
            '--intrinsics-from',
            str(out),
            '--floor-points',
            str(csv_path),
            '--floor-point',
            f'extra=1.9,2.9:{fps[-1].pixel[0]},{fps[-1].pixel[1]}',
            '--out',
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r2.returncode == 0, r2.stderr
    assert 'pose: 10 floor points' in r2.stdout
    assert (tmp_path / 'cfg' / 'camera.yaml.bak').is_file()
    again = load_camera(out)
    assert np.allclose(again.K, model.K)
    assert np.linalg.norm(again.position - truth.position) < 0.015


@pytest.mark.slow
def test_script_help():
    r = subprocess.run([sys.executable, str(SCRIPT), '--help'], capture_output=True, text=True)
    assert r.returncode == 0 and '--floor-points' in r.stdout and 'INNER corners' in r.stdout


def test_fisheye_lens():
    """The equidistant (fisheye) model: a 300 px wide-angle lens, calibrated and placed."""
    K = np.array([[300.0, 0.0, 401.0], [0.0, 300.5, 298.0], [0.0, 0.0, 1.0]])
    D = np.array([0.05, -0.02, 0.004, -0.001])
    model = 'equidistant'
    poses = cal.board_view_poses(
        K, D, BOARD, (W, H), 10, seed=3, distance=(0.35, 0.6), distortion_model=model
    )
    rng = np.random.default_rng(4)
    views = []
    for i, (rvec, tvec) in enumerate(poses):
        img = cal.render_board_image(K, D, rvec, tvec, BOARD, (W, H), distortion_model=model)
        views.append(
            (f'f{i}', np.clip(img + rng.normal(0, 2, img.shape), 0, 255).astype(np.uint8))
        )
    intr = cal.calibrate_intrinsics(views, BOARD, cal.CalibrationOptions(fisheye=True))
    assert intr.distortion_model == 'equidistant' and intr.D.shape == (4,)
    f_err = intr.K[0, 0] / K[0, 0] - 1.0
    base = _true_camera()
    truth = CameraModel(
        width=W,
        height=H,
        K=K,
        D=D,
        distortion_model=model,
        R=np.eye(3),
        P=np.hstack([K, np.zeros((3, 1))]),
        position=base.position,
        rotation=base.rotation,
    )
    pose = cal.estimate_floor_pose(intr, _floor_points(truth, _floor_grid(5), 0.3, 5))
    err = float(np.linalg.norm(pose.position - truth.position))
    print(f'fisheye: focal error {100 * f_err:+.3f} %, position error {1000 * err:.2f} mm')
    assert abs(f_err) < 0.01 and intr.rms_px < 0.2
    assert err < 0.01
    saved = cal.make_camera_model(intr, pose)
    assert saved.distortion_model == 'equidistant'
