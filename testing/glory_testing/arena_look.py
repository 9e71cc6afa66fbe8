"""Measuring the appearance of the balls in a rendered arena frame (tests and bench).

``disc_mask``: the pixels well inside a ball's image (its projected disc, by the renderer's
own pixel rays, so any lens distortion is handled); ``stripe_hues``: the hue of the pixels of
a disc that are neither the shell nor grey (the stripe pixels); ``stripe_shares``: what
share of those pixels is nearest to each robot's stripe hue. A measurement, not the tracker.
"""

from __future__ import annotations

import math
from typing import Any

from glory_sim.render import camera_geometry
from glory_vision.arena_balls import MIN_HUE_SEPARATION_DEG, chroma, hue_deg, hue_distance_deg
from glory_vision.ball import BallAppearance
from glory_vision.camera import CameraModel
import numpy as np

__all__ = ['CLIPPED', 'STRIPE_MIN_CHROMA', 'disc_mask', 'stripe_hues', 'stripe_shares']

STRIPE_MIN_CHROMA = 25.0  # grey levels: below, a pixel's hue is mostly noise (floor, limb)
CLIPPED = 250  # grey level from which a channel counts as clipped (saturated highlight)


def disc_mask(camera: CameraModel, center_map: Any, radius: float, inset_px: float = 2.0):
    """Boolean (H, W): pixels whose ray passes through the ball (centre map, m; radius m)
    at least ``inset_px`` pixel angles inside its silhouette."""
    geo = camera_geometry(camera)
    v = np.asarray(center_map, dtype=np.float64) - camera.position
    L = float(np.linalg.norm(v))
    cos_ang = np.clip(geo.rays @ (v / L).astype(np.float32), -1.0, 1.0)
    limit = math.asin(radius / L) - inset_px * geo.pixel_angle
    return cos_ang > math.cos(max(limit, 0.0))


def stripe_hues(img: np.ndarray, mask: np.ndarray, shell_bgr: Any) -> np.ndarray:
    """Hues (deg) of the pixels of ``mask`` that are stripe-like: not clipped (every channel
    below CLIPPED: a clipped highlight's hue is not the paint's; the blue shell's turns
    cyan), chroma at least STRIPE_MIN_CHROMA and hue at least MIN_HUE_SEPARATION_DEG from the
    shell's."""
    px = img[mask].astype(np.float64)
    h = hue_deg(px)
    keep = (
        (px.max(axis=1) < CLIPPED)
        & (chroma(px) >= STRIPE_MIN_CHROMA)
        & (hue_distance_deg(h, hue_deg(shell_bgr)) >= MIN_HUE_SEPARATION_DEG)
    )
    return h[keep]


def stripe_shares(hues: np.ndarray, appearances: list[BallAppearance]) -> np.ndarray:
    """(n,) share of ``hues`` nearest to each appearance's stripe hue (sums to 1; zeros
    when there are no hues)."""
    ref = np.array([float(hue_deg(a.stripe_bgr)) for a in appearances])
    if hues.size == 0:
        return np.zeros(len(appearances))
    nearest = np.argmin(hue_distance_deg(hues[:, None], ref[None, :]), axis=1)
    return np.bincount(nearest, minlength=len(appearances)) / hues.size
