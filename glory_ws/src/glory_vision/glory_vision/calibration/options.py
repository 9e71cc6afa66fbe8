"""Inputs of the calibration: the checkerboard and the options of both steps."""

from __future__ import annotations

from dataclasses import dataclass
import math
import re

import numpy as np

from .errors import CalibrationError


@dataclass(frozen=True)
class BoardSpec:
    """A planar checkerboard: ``cols`` x ``rows`` INNER corners, squares of ``square`` m.

    A board printed with 10 x 7 squares has 9 x 6 inner corners.
    """

    cols: int
    rows: int
    square: float

    def __post_init__(self) -> None:
        for name in ('cols', 'rows'):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or int(v) < 2:
                raise CalibrationError(
                    f'board: {name} must be an integer >= 2 inner corners, got {v!r}'
                )
        sq = float(self.square)
        if not math.isfinite(sq) or sq <= 0.0:
            raise CalibrationError(f'board: square size must be > 0 m, got {self.square!r}')
        object.__setattr__(self, 'square', sq)

    @classmethod
    def parse(cls, text: str, square: float) -> BoardSpec:
        """``'9x6'`` (inner corners, COLSxROWS) and the square size in m."""
        m = re.fullmatch(r'\s*(\d+)\s*[xX*]\s*(\d+)\s*', str(text))
        if not m:
            raise CalibrationError(
                f'board: {text!r} is not COLSxROWS (inner corners), for example 9x6'
            )
        return cls(int(m.group(1)), int(m.group(2)), square)

    @property
    def pattern_size(self) -> tuple[int, int]:
        """(cols, rows) as OpenCV's patternSize."""
        return (int(self.cols), int(self.rows))

    def object_points(self) -> np.ndarray:
        """Board corners (cols * rows, 3) float32 in the board frame (z = 0), m.

        Row-major in the order findChessboardCorners returns them: x along a row.
        """
        xs, ys = np.meshgrid(np.arange(self.cols), np.arange(self.rows))
        pts = np.zeros((self.cols * self.rows, 3), np.float32)
        pts[:, 0] = xs.reshape(-1) * self.square
        pts[:, 1] = ys.reshape(-1) * self.square
        return pts


@dataclass(frozen=True)
class CalibrationOptions:
    """Options of both calibration steps.

    Attributes:
        min_images: usable board images needed for the intrinsics.
        k_coefficients: radial distortion terms estimated: 2 (k1, k2; k3 held at 0, the ROS
            camera_calibration default), 3 (k1..k3) or 6 (rational_polynomial k1..k6).
        fisheye: the equidistant (OpenCV fisheye, k1..k4) lens model instead of plumb_bob /
            rational_polynomial, for lenses wider than about 120 degrees; ``k_coefficients``,
            ``fix_tangential`` and ``fix_aspect_ratio`` do not apply.
        fix_tangential: hold p1 = p2 = 0.
        fix_principal_point: hold (cx, cy) at the image centre.
        fix_aspect_ratio: estimate one focal length (fx = fy).
        max_reprojection_px: reject the intrinsics if the RMS reprojection error of the board
            corners exceeds this (px): a wrong board size, motion blur or a bent board.
        outlier_view_factor: a view whose corner RMS error exceeds this times the median of
            all views (and 0.5 px) is dropped and named, if ``min_images`` views remain.
        max_focal_rel_std: reject the intrinsics if the estimated standard deviation of the
            focal length, relative to it, exceeds this: the views do not constrain it (boards
            all seen face-on; tilt the board).
        min_tilt_spread_deg: the board normals of the views must differ by at least this
            angle (deg); boards all facing the same way are Zhang's degenerate case, in which
            the focal length trades off against the distance.
        min_floor_points: marked floor points needed for the pose.
        max_floor_rms_px: reject the pose if the floor points' RMS reprojection error exceeds
            this (px): a mistyped coordinate or pixel.
        min_spread_ratio: the second singular value of the centred points over the first must
            reach this, in the map and in the image; below it the points are (nearly)
            collinear and the pose is undetermined.
        pixel_noise_px: the least pixel noise assumed for the floor points (px) when the
            pose's standard deviation is estimated; hand-read pixels are rarely better.
        camera_name: written to the YAML's camera_name.
    """

    min_images: int = 5
    k_coefficients: int = 2
    fisheye: bool = False
    fix_tangential: bool = False
    fix_principal_point: bool = False
    fix_aspect_ratio: bool = False
    max_reprojection_px: float = 1.0
    outlier_view_factor: float = 3.0
    max_focal_rel_std: float = 0.01
    min_tilt_spread_deg: float = 10.0
    min_floor_points: int = 4
    max_floor_rms_px: float = 3.0
    min_spread_ratio: float = 0.05
    pixel_noise_px: float = 0.3
    camera_name: str = 'overhead'

    def __post_init__(self) -> None:
        if int(self.min_images) < 3:
            raise CalibrationError(f'min_images must be >= 3, got {self.min_images}')
        if int(self.k_coefficients) not in (2, 3, 6):
            raise CalibrationError(
                f'k_coefficients must be 2, 3 or 6 radial terms, got {self.k_coefficients}'
            )
        if int(self.min_floor_points) < 4:
            raise CalibrationError(
                f'min_floor_points must be >= 4 (solvePnP needs 4), got {self.min_floor_points}'
            )
        for name in (
            'max_reprojection_px',
            'outlier_view_factor',
            'max_focal_rel_std',
            'max_floor_rms_px',
        ):
            v = float(getattr(self, name))
            if not v > 0.0:
                raise CalibrationError(f'{name} must be > 0, got {v}')
        if not 0.0 < float(self.min_spread_ratio) < 1.0:
            raise CalibrationError(
                f'min_spread_ratio must be in (0, 1), got {self.min_spread_ratio}'
            )

    @property
    def distortion_model(self) -> str:
        """ROS distortion model name for these options."""
        if self.fisheye:
            return 'equidistant'
        return 'rational_polynomial' if int(self.k_coefficients) == 6 else 'plumb_bob'


def parse_size(text: str) -> tuple[int, int]:
    """``'800x600'`` -> (800, 600) (width, height in px)."""
    m = re.fullmatch(r'\s*(\d+)\s*[xX*]\s*(\d+)\s*', str(text))
    if not m or int(m.group(1)) <= 0 or int(m.group(2)) <= 0:
        raise CalibrationError(f'size: {text!r} is not WIDTHxHEIGHT in px, for example 800x600')
    return int(m.group(1)), int(m.group(2))
