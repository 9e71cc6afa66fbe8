"""Segmentation of the ball in HSV and its sub-pixel edge (detection steps 1 and 3).

The shell is blue, the stripes red (two hue bands; hue wraps at 0/180 in OpenCV); the
silhouette is blue | red | the purple hues between (blurred stripe edges). The outline is
refined to the half-contrast crossing of a linear colour score that is 0 on any grey and equal
on shell and stripes, so linear in the pixel's coverage. ``opt`` is a
:class:`glory_vision.detection.DetectOptions`. No ROS imports.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np

if TYPE_CHECKING:
    from .detection import DetectOptions

__all__ = [
    'ball_mask',
    'cut_outline_points',
    'blue_mask',
    'colour_score',
    'red_mask',
    'refine_edges',
    'refine_edges_chroma',
    'score_weights',
    'silhouette_mask',
    'stripe_fraction',
]

_KERNEL5 = np.ones((5, 5), np.uint8)  # the 2 px erosion of stripe_fraction


def blue_mask(hsv: np.ndarray, opt: DetectOptions) -> np.ndarray:
    """uint8 mask (255 = shell blue) of an HSV image."""
    return cv2.inRange(
        hsv,
        (int(opt.blue_hue[0]), int(opt.blue_sat_min), int(opt.blue_val_min)),
        (int(opt.blue_hue[1]), 255, 255),
    )


def red_mask(hsv: np.ndarray, opt: DetectOptions) -> np.ndarray:
    """uint8 mask (255 = stripe red) of an HSV image: two hue bands (hue wraps at 180)."""
    low = cv2.inRange(
        hsv, (0, int(opt.red_sat_min), int(opt.red_val_min)), (int(opt.red_hue_low_max), 255, 255)
    )
    high = cv2.inRange(
        hsv,
        (int(opt.red_hue_high_min), int(opt.red_sat_min), int(opt.red_val_min)),
        (179, 255, 255),
    )
    return cv2.bitwise_or(low, high)


def silhouette_mask(hsv: np.ndarray, opt: DetectOptions) -> np.ndarray:
    """uint8 mask of the ball's silhouette: blue | red (| the purple hues between them)."""
    if (
        tuple(opt.blue_hue) == (0, 179)
        and opt.red_sat_min >= opt.blue_sat_min
        and opt.red_val_min >= opt.blue_val_min
    ):
        return blue_mask(hsv, opt)  # every saturated hue (the arena's): red is in it
    s_min = min(opt.blue_sat_min, opt.red_sat_min)
    v_min = min(opt.blue_val_min, opt.red_val_min)
    if opt.bridge_hues and opt.blue_hue[1] < opt.red_hue_high_min:
        # hue blue_lo..179 and 0..red_low_max: two ranges cover blue, purple and red
        hi = cv2.inRange(hsv, (int(opt.blue_hue[0]), s_min, v_min), (179, 255, 255))
        lo = cv2.inRange(hsv, (0, s_min, v_min), (int(opt.red_hue_low_max), 255, 255))
        if opt.blue_sat_min == opt.red_sat_min and opt.blue_val_min == opt.red_val_min:
            return cv2.bitwise_or(hi, lo)
        return cv2.bitwise_or(
            cv2.bitwise_or(hi, lo), cv2.bitwise_or(blue_mask(hsv, opt), red_mask(hsv, opt))
        )
    return cv2.bitwise_or(blue_mask(hsv, opt), red_mask(hsv, opt))


def ball_mask(hsv: np.ndarray, opt: DetectOptions) -> tuple[np.ndarray, np.ndarray]:
    """(silhouette mask, red mask) of an HSV image (see :func:`silhouette_mask`)."""
    return silhouette_mask(hsv, opt), red_mask(hsv, opt)


def score_weights(shell_bgr: Any, stripe_bgr: Any) -> np.ndarray:
    """Weights w (3,) of a linear colour score s = w . (B, G, R).

    w . (1, 1, 1) = 0 (every grey scores 0) and w . shell = w . stripe = 100 (blue shell and
    red stripes score the same, and so does any blend of them, e.g. a blurred stripe edge).
    The score of a pixel mixing the ball with a grey background is linear in the coverage, so
    its half-contrast line is the silhouette whatever the background's brightness.
    """
    A = np.array([[1.0, 1.0, 1.0], list(shell_bgr), list(stripe_bgr)], dtype=float)
    try:
        return np.linalg.solve(A, [0.0, 100.0, 100.0])
    except np.linalg.LinAlgError:
        # Degenerate colours: fall back to blueness B - G.
        return np.array([1.0, -1.0, 0.0])


def colour_score(bgr: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """float32 image of the linear colour score (see :func:`score_weights`)."""
    m = np.asarray(weights, dtype=np.float32).reshape(1, 3)
    return cv2.transform(bgr, m).astype(np.float32) if bgr.size else np.zeros(bgr.shape[:2])


def refine_edges(
    bgr: np.ndarray,
    weights: np.ndarray,
    pts: np.ndarray,
    center: np.ndarray,
    window: int,
    min_contrast: float = 12.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Sub-pixel edge points along the radial lines from ``center`` through ``pts`` (N, 2).

    The profile of the colour score (:func:`score_weights`) from ``window`` px inside to
    ``window`` px outside is sampled (bilinear, on the BGR image, then weighted); the edge is
    where it crosses the mean of its inner and outer ends. Returns (points (N, 2), ok (N,));
    points whose profile drops by less than ``min_contrast`` (no clear edge) are not ok.
    """
    samp, d, offs = _radial_samples(bgr, pts, center, window)
    prof = samp.reshape(-1, 3).astype(np.float32) @ np.asarray(weights, dtype=np.float32)
    return _edge_crossings(prof.reshape(d.shape[0], -1), pts, d, offs, min_contrast)


def refine_edges_chroma(
    bgr: np.ndarray,
    pts: np.ndarray,
    center: np.ndarray,
    window: int,
    min_contrast: float = 12.0,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`refine_edges` with the chroma (distance from grey in the opponent plane,
    :func:`glory_vision.arena_balls.chroma`) as the score: 0 on any grey and proportional to
    the coverage of a pixel mixing one colour with a grey floor, whatever that colour, so the
    half-contrast line is the silhouette of a ball whose stripes have any colour (the arena's
    balls, issue 26: one linear score cannot be equal on a blue shell and on red, yellow and
    green stripes)."""
    samp, d, offs = _radial_samples(bgr, pts, center, window)
    s = samp.reshape(-1, 3).astype(np.float32)
    x = s[:, 2] - 0.5 * (s[:, 1] + s[:, 0])
    y = np.float32(math.sqrt(3.0) / 2.0) * (s[:, 1] - s[:, 0])
    prof = np.sqrt(x * x + y * y).reshape(d.shape[0], -1)
    return _edge_crossings(prof, pts, d, offs, min_contrast)


def _radial_samples(
    bgr: np.ndarray, pts: np.ndarray, center: np.ndarray, window: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """BGR samples (N, 2 window + 1, 3) along the radial lines through ``pts``, the unit
    directions (N, 2) and the offsets (px) of the samples."""
    d = (pts - center).astype(np.float32)
    d /= np.maximum(np.sqrt((d * d).sum(axis=1)), 1e-9)[:, None]
    offs = np.arange(-window, window + 1, dtype=np.float32)
    p32 = pts.astype(np.float32)
    sx = p32[:, 0:1] + offs * d[:, 0:1]
    sy = p32[:, 1:2] + offs * d[:, 1:2]
    samp = cv2.remap(bgr, sx, sy, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return samp, d, offs


def _edge_crossings(
    prof: np.ndarray, pts: np.ndarray, d: np.ndarray, offs: np.ndarray, min_contrast: float
) -> tuple[np.ndarray, np.ndarray]:
    """Where each score profile (N, K), inside to outside, last crosses the mean of its ends."""
    inner = 0.5 * (prof[:, 0] + prof[:, 1])
    outer = 0.5 * (prof[:, -1] + prof[:, -2])
    mid = 0.5 * (inner + outer)
    above = prof >= mid[:, None]
    # last sample above the mid level followed by one below it (from inside to outside)
    cross = above[:, :-1] & ~above[:, 1:]
    last = cross.shape[1] - 1 - np.argmax(cross[:, ::-1], axis=1)
    ok = cross[np.arange(len(last)), last] & (inner - outer > min_contrast)
    rows = np.arange(len(pts))
    p0, p1 = prof[rows, last], prof[rows, last + 1]
    den = p0 - p1
    frac = np.clip((p0 - mid) / np.where(den == 0, 1.0, den), 0.0, 1.0)
    t = offs[last] + frac
    return pts + t[:, None] * d, ok


def cut_outline_points(
    pts: np.ndarray, box: tuple[int, int, int, int], width: int, height: int
) -> tuple[np.ndarray, np.ndarray, tuple[int, int, int, int]]:
    """Which outline points ``pts`` (ROI pixels of ``box`` in a ``width`` x ``height`` image)
    lie on the image border and which on the ROI's other sides (where the silhouette is cut),
    and the points' bounding rectangle (x, y, w, h) in the ROI."""
    x0, y0, x1, y1 = box
    bw, bh = x1 - x0, y1 - y0
    bx, by, bww, bhh = cv2.boundingRect(pts.reshape(-1, 1, 2).astype(np.int32))
    if bx > 0 and by > 0 and bx + bww < bw and by + bhh < bh:
        # the common case: the blob is inside the box, nothing is cut
        none = np.zeros(pts.shape[0], dtype=bool)
        return none, none, (bx, by, bww, bhh)
    on_img_border = (
        ((pts[:, 0] == 0) & (x0 == 0))
        | ((pts[:, 1] == 0) & (y0 == 0))
        | ((pts[:, 0] == bw - 1) & (x1 == width))
        | ((pts[:, 1] == bh - 1) & (y1 == height))
    )
    on_roi_border = (
        (pts[:, 0] == 0) | (pts[:, 1] == 0) | (pts[:, 0] == bw - 1) | (pts[:, 1] == bh - 1)
    ) & ~on_img_border
    return on_img_border, on_roi_border, (bx, by, bww, bhh)


def stripe_fraction(
    hsv: np.ndarray,
    mask: np.ndarray,
    centre_px: tuple[float, float],
    radius_px: float,
    opt: DetectOptions,
) -> float:
    """Fraction of a silhouette's inner pixels with a stripe hue (red or purple, not blue).

    Inner: the silhouette ``mask`` (of the ``hsv`` image) eroded by 2 px (edge pixels mix with
    the floor), within ``radius_px`` of ``centre_px`` (u, v); 0 when none is left.
    """
    u, v = centre_px
    disc = np.zeros(mask.shape, np.uint8)
    if not (math.isfinite(u) and math.isfinite(v) and math.isfinite(radius_px)):
        return 0.0
    cv2.circle(disc, (int(round(u)), int(round(v))), int(round(radius_px)), 255, -1)
    inner = cv2.bitwise_and(disc, cv2.erode(mask, _KERNEL5))
    n = cv2.countNonZero(inner)
    if n == 0:
        return 0.0
    hue = cv2.extractChannel(hsv, 0)
    blue_or_between = cv2.inRange(hue, opt.red_hue_low_max + 1, opt.blue_hue[1])
    stripe = cv2.bitwise_and(inner, cv2.bitwise_not(blue_or_between))
    return cv2.countNonZero(stripe) / n
