"""BallDetector.fit says why a blob is not the ball: one frame for each DetectStatus.

The frames are drawn with OpenCV (a blue shape of the ball's colour on a grey floor) on the
package's camera, so each fails exactly one check of the detector with the default options.
"""

from __future__ import annotations

import math

import cv2
from glory_vision.ball import load_ball
from glory_vision.camera import CameraModel, load_camera
from glory_vision.detect import BallDetector, DetectStatus
import numpy as np
import pytest

CAM = load_camera()
BALL = load_ball()
DET = BallDetector(CAM, BALL)
CENTRE = np.array([0.8, 1.2, BALL.radius])
U, V = CAM.project(CENTRE[None])[0]
R_PX = DET.expected_radius_px(CENTRE)
BOX = (int(U - 2 * R_PX), int(V - 2 * R_PX), int(U + 2 * R_PX), int(V + 2 * R_PX))
GREY = (90, 90, 90)
BLUE = BALL.shell_bgr


def _floor(bg=GREY) -> np.ndarray:
    f = np.empty((CAM.height, CAM.width, 3), np.uint8)
    f[:] = bg
    return f


def _disc(f: np.ndarray, scale: float = 1.0, colour=BLUE, centre=None) -> np.ndarray:
    cu, cv = centre if centre is not None else (U, V)
    cv2.circle(f, (int(cu), int(cv)), int(R_PX * scale), colour, -1, cv2.LINE_AA)
    return f


def _wobbly(amp_px: float, cycles: int) -> np.ndarray:
    t = np.linspace(0.0, 2.0 * math.pi, 720, endpoint=False)
    rr = R_PX + amp_px * np.sin(cycles * t)
    pts = np.stack([U + rr * np.cos(t), V + rr * np.sin(t)], 1).round().astype(np.int32)
    return cv2.fillPoly(_floor(), [pts], BLUE)


def _square() -> np.ndarray:
    a = int(0.9 * R_PX)
    return cv2.rectangle(_floor(), (int(U) - a, int(V) - a), (int(U) + a, int(V) + a), BLUE, -1)


def _looking_up() -> CameraModel:
    """The package camera turned upside down (its optical axis up): no cone points down."""
    flip = np.diag([1.0, -1.0, -1.0])
    return CameraModel(
        width=CAM.width,
        height=CAM.height,
        K=CAM.K,
        D=CAM.D,
        distortion_model=CAM.distortion_model,
        R=CAM.R,
        P=CAM.P,
        position=CAM.position,
        rotation=CAM.rotation @ flip,
    )


CASES = {
    DetectStatus.OK: lambda: (DET, _disc(_floor()), BOX),
    DetectStatus.NO_BLOB: lambda: (DET, _floor(), BOX),
    DetectStatus.BLOB_TOO_SMALL: lambda: (
        DET,
        cv2.rectangle(_floor(), (int(U), int(V)), (int(U) + 4, int(V) + 4), BLUE, -1),
        BOX,
    ),
    # a 6x6 px blob in the image corner: most of its outline is the image border
    DetectStatus.TOO_FEW_OUTLINE_POINTS: lambda: (
        DET,
        cv2.rectangle(_floor(), (0, 0), (5, 5), BLUE, -1),
        (0, 0, 40, 40),
    ),
    # a dim blue disc on black: hue and saturation pass, but the edge has no contrast
    DetectStatus.NO_CLEAR_EDGE: lambda: (DET, _disc(_floor((0, 0, 0)), colour=(20, 8, 2)), BOX),
    DetectStatus.NO_CONE: lambda: (BallDetector(_looking_up(), BALL), _disc(_floor()), BOX),
    # a camera 0.11 m above the plane of the ball's centre: any ball would enclose it
    DetectStatus.CENTRE_NOT_IN_FRONT: lambda: (
        BallDetector(CameraModel.overhead(position=(0.8, 1.2, 0.4)), BALL),
        cv2.circle(_floor(), (400, 300), 120, BLUE, -1, cv2.LINE_AA),
        (200, 100, 600, 500),
    ),
    DetectStatus.WRONG_SIZE: lambda: (DET, _disc(_floor(), 0.5), BOX),
    DetectStatus.NOT_ROUND: lambda: (DET, _wobbly(3.0, 30), BOX),
    DetectStatus.TOO_MANY_OUTLIERS: lambda: (DET, _square(), BOX),
    # the ball 30 % of its radius beyond the left image border: 40 % of the outline in view
    DetectStatus.LOW_COVERAGE: lambda: (
        DET,
        _disc(_floor(), centre=(-0.3 * R_PX, V)),
        (0, int(V - 2 * R_PX), int(2 * R_PX), int(V + 2 * R_PX)),
    ),
    # 18 % too large: within the size range, but the confidence falls below min_confidence
    DetectStatus.LOW_CONFIDENCE: lambda: (DET, _disc(_floor(), 1.18), BOX),
}


def test_every_status_has_a_case():
    assert set(CASES) == set(DetectStatus)


@pytest.mark.parametrize('status', list(DetectStatus), ids=lambda s: s.name)
def test_fit_reports_why(status):
    detector, frame, box = CASES[status]()
    det, why = detector.fit(frame, box)
    assert why == status
    assert (det is not None) == (status == DetectStatus.OK)
    assert (detector.fit_box(frame, box) is not None) == (status == DetectStatus.OK)
