"""Calibration images and the checkerboard's corners in them (cv2.findChessboardCorners)."""

from __future__ import annotations

from collections.abc import Iterable
import glob
import math
import os
from pathlib import Path

import cv2
import numpy as np

from .errors import CalibrationError
from .options import BoardSpec

# Termination of cornerSubPix: 30 iterations or 0.001 px, as in OpenCV's calibration sample.
_SUBPIX_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 1e-3)
_IMAGE_EXTENSIONS = ('.png', '.jpg', '.jpeg', '.bmp', '.tif', '.tiff', '.pgm', '.ppm', '.webp')


def expand_image_paths(patterns: str | Iterable[str]) -> list[str]:
    """Expand glob patterns (and plain paths, and directories) to sorted image paths.

    Raises CalibrationError when nothing matches, naming the patterns.
    """
    if isinstance(patterns, (str, os.PathLike)):
        patterns = [str(patterns)]
    paths: list[str] = []
    empty: list[str] = []
    for pat in patterns:
        pat = os.path.expanduser(str(pat))
        if os.path.isdir(pat):
            hits = [
                str(p)
                for p in sorted(Path(pat).iterdir())
                if p.suffix.lower() in _IMAGE_EXTENSIONS and p.is_file()
            ]
        else:
            hits = sorted(glob.glob(pat)) or ([pat] if os.path.isfile(pat) else [])
        if not hits:
            empty.append(pat)
        paths.extend(h for h in hits if h not in paths)
    if not paths:
        raise CalibrationError(
            f'no image files match {", ".join(repr(p) for p in empty)}; quote the glob '
            "(--images 'calib/*.png') so the shell does not expand it, and check the folder"
        )
    return paths


def load_images(
    paths: Iterable[str],
) -> tuple[list[tuple[str, np.ndarray]], list[tuple[str, str]]]:
    """Read image files with cv2.imread.

    Returns (images, rejected): (name, BGR or grey array) for the readable ones and
    (name, reason) for files that are missing or not an image.
    """
    images: list[tuple[str, np.ndarray]] = []
    rejected: list[tuple[str, str]] = []
    for p in paths:
        if not os.path.isfile(p):
            rejected.append((p, 'file not found'))
            continue
        img = cv2.imread(p, cv2.IMREAD_UNCHANGED)
        if img is None or img.size == 0:
            rejected.append((p, 'not a readable image'))
            continue
        images.append((p, img))
    return images, rejected


def to_gray(image: np.ndarray) -> np.ndarray:
    """Grey uint8 copy (or view) of a grey, BGR or BGRA image of any integer or float depth."""
    img = np.asarray(image)
    if img.dtype != np.uint8:
        if img.dtype == np.uint16:
            img = (img >> 8).astype(np.uint8)
        else:
            f = img.astype(np.float64)
            hi = float(np.nanmax(f)) if f.size else 0.0
            img = np.clip(f * (255.0 / hi if hi > 1.0 else 255.0), 0, 255).astype(np.uint8)
    if img.ndim == 2:
        return img
    if img.ndim == 3 and img.shape[2] == 1:
        return img[:, :, 0]
    if img.ndim == 3 and img.shape[2] == 3:
        return cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
    if img.ndim == 3 and img.shape[2] == 4:
        return cv2.cvtColor(img, cv2.COLOR_BGRA2GRAY)
    raise CalibrationError(f'unsupported image shape {img.shape} (need grey, BGR or BGRA)')


def find_board(image: np.ndarray, board: BoardSpec) -> np.ndarray | None:
    """Sub-pixel inner corners (cols * rows, 2) float32 of the board in an image, or None.

    ``cv2.findChessboardCorners`` (adaptive threshold, normalised image) then
    ``cv2.cornerSubPix`` with a half-window of 0.4 times the smallest corner spacing, 2..11 px
    (ROS camera_calibration's 0.5 lets the window reach the next corner on oblique views).
    """
    gray = to_gray(image)
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    found, corners = cv2.findChessboardCorners(gray, board.pattern_size, flags=flags)
    if not found or corners is None:
        return None
    grid = corners.reshape(board.rows, board.cols, 2)
    spacing = min(
        float(np.min(np.linalg.norm(np.diff(grid, axis=1), axis=2))),
        float(np.min(np.linalg.norm(np.diff(grid, axis=0), axis=2))),
    )
    radius = int(max(2, min(11, math.floor(spacing * 0.4))))
    refined = cv2.cornerSubPix(gray, corners, (radius, radius), (-1, -1), _SUBPIX_CRITERIA)
    return refined.reshape(-1, 2).astype(np.float32)
