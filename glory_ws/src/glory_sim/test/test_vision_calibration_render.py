"""End to end: a camera calibrated from synthetic board views locates the rendered ball.

(glory_vision's calibration and detector with glory_sim's renderer: here, not in glory_vision,
so that glory_vision's tests do not depend on the package above it.)
"""

from __future__ import annotations

from glory_sim.render import OverheadRenderer
from glory_vision import calibration as cal
from glory_vision.ball import load_ball
from glory_vision.detect import BallDetector
import numpy as np

W, H = 800, 600
K_TRUE = np.array([[520.0, 0.0, 403.2], [0.0, 518.0, 297.1], [0.0, 0.0, 1.0]])
D_TRUE = np.array([-0.18, 0.05, 0.0008, -0.0005, 0.0])
BOARD = cal.BoardSpec(9, 6, 0.05)


def test_calibrated_file_tracks_the_rendered_ball():
    """The simulator renders the ball through the TRUE camera; the detector, given only the
    CALIBRATED model, finds the ball's centre where it is."""
    poses = cal.board_view_poses(K_TRUE, D_TRUE, BOARD, (W, H), 12, seed=1)
    rng = np.random.default_rng(2)
    views = []
    for i, (rvec, tvec) in enumerate(poses):
        img = cal.render_board_image(K_TRUE, D_TRUE, rvec, tvec, BOARD, (W, H)).astype(float)
        img = np.clip(img + rng.normal(0.0, 2.0, img.shape), 0, 255).astype(np.uint8)
        views.append((f'view{i:02d}.png', img))
    intrinsics = cal.calibrate_intrinsics(views, BOARD)
    truth = cal.mounted_camera(K_TRUE, D_TRUE, (W, H))
    floor = cal.seen_floor_points(truth, cal.floor_grid(5), 0.3, 3)
    model = cal.make_camera_model(intrinsics, cal.estimate_floor_pose(intrinsics, floor))
    ball = load_ball()
    renderer = OverheadRenderer(truth, ball)
    detector = BallDetector(model, ball)
    errors = []
    for x, y in [(0.8, 1.2), (0.2, 0.3), (1.4, 2.1), (0.3, 2.2), (1.3, 0.2), (1.7, 1.0)]:
        centre = np.array([x, y, ball.radius])
        found = detector.detect(renderer.render(centre, np.eye(3)))
        assert found is not None, f'ball at ({x}, {y}) not found'
        errors.append(float(np.linalg.norm(found.center - centre)))
    print(f'rendered ball located through the calibrated file: max {1000 * max(errors):.2f} mm')
    assert max(errors) < 0.01
