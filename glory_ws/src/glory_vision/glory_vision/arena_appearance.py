"""A ball's appearance in the arena (issue 26): the stripes of one detection's disc, told by
their hue (no ROS imports).

:func:`disc_appearance`: the stripe pixels of the disc (3 px inside the sphere's outline; not
clipped (a channel >= 250), chroma >= 25, hue >= 40 deg from the shell's; eroded by 1 px so
the stripes' edges, blended with the shell, go, unless too few are left: noise breaks the
stripes up); the hue of their mean colour is compared with each robot's stripe hue. Verdict
(:class:`AppearanceVerdict`): IDENTIFIED (one robot within ``max_hue_error_deg`` and the next
``min_hue_margin_deg`` further), AMBIGUOUS (too few stripe pixels, or a hue between robots:
the candidates are the robots within ``ambiguous_hue_deg``), FOREIGN (a hue of no robot) or
STRIPELESS (no stripes: a blue decoy). Never pixel by pixel: a pixel's hue can be another
robot's. The thresholds are :class:`~glory_vision.arena_tracker.ArenaTrackerOptions`' (the
tracker's parameter rows); what the tracker does with a verdict is
:mod:`glory_vision.arena_tracker`'s. Hues in degrees (arena_balls.hue_deg), pixels in px.
"""

from __future__ import annotations

from dataclasses import dataclass
import enum
import math
from typing import TYPE_CHECKING

import cv2
import numpy as np

from .arena_balls import hue_distance_deg

if TYPE_CHECKING:
    from .arena_tracker import ArenaTrackerOptions

__all__ = [
    'CLIPPED',
    'AppearanceVerdict',
    'DiscAppearance',
    'disc_appearance',
    'unidentified_reason',
]

CLIPPED = 250  # grey level from which a channel is clipped (a highlight: its hue is not paint)
_KERNEL3 = np.ones((3, 3), np.uint8)
# BGR -> opponent plane (x = r - (g + b) / 2, y = sqrt(3) / 2 (g - b)): arena_balls.hue_deg
_OPPONENT = np.array(
    [[-0.5, -0.5, 1.0], [-math.sqrt(3.0) / 2.0, math.sqrt(3.0) / 2.0, 0.0]], np.float32
)


class AppearanceVerdict(enum.Enum):
    """What a detection's stripes say of its robot."""

    IDENTIFIED = 'identified'  # one robot's stripe hue
    AMBIGUOUS = 'ambiguous'  # between robots, or too few stripe pixels: motion may decide
    FOREIGN = 'foreign'  # stripes of a hue that is no robot's
    STRIPELESS = 'stripeless'  # no stripes: a blue decoy


@dataclass(frozen=True)
class DiscAppearance:
    """The stripes seen in one detection's disc.

    Attributes:
        verdict: see :class:`AppearanceVerdict`.
        robot: the robot's index (0-based) when IDENTIFIED, else None.
        candidates: indices of the robots the appearance allows (all when too few pixels).
        hue_deg: hue of the stripe pixels' mean colour, deg (None without stripe pixels).
        stripe_pixels: stripe pixels used; disc_pixels: pixels of the disc.
    """

    verdict: AppearanceVerdict
    robot: int | None
    candidates: tuple[int, ...]
    hue_deg: float | None
    stripe_pixels: int
    disc_pixels: int


def disc_appearance(
    frame: np.ndarray,
    outline_px: np.ndarray,
    stripe_hues: np.ndarray,
    shell_hue: float,
    opt: ArenaTrackerOptions,
) -> DiscAppearance:
    """The stripes inside the silhouette ``outline_px`` (N, 2) (u, v; the sphere's outline
    through the camera model, an ellipse near the image corners) shrunk by ``disc_inset_px``,
    in a BGR ``frame``, against the robots' ``stripe_hues`` (deg) (module docstring)."""
    out = np.asarray(outline_px, dtype=np.float64).reshape(-1, 2)
    h, w = frame.shape[:2]
    if out.shape[0] < 3 or not np.all(np.isfinite(out)):
        return _verdict(None, 0, 0, stripe_hues, opt)
    c = out.mean(axis=0)
    r_mean = float(np.linalg.norm(out - c, axis=1).mean())
    if r_mean <= opt.disc_inset_px + 2:
        return _verdict(None, 0, 0, stripe_hues, opt)
    inner = c + (out - c) * (1.0 - opt.disc_inset_px / r_mean)
    x0, y0 = (max(0, int(math.floor(v))) for v in inner.min(axis=0))
    x1, y1 = int(math.ceil(inner[:, 0].max())) + 1, int(math.ceil(inner[:, 1].max())) + 1
    x1, y1 = min(w, x1), min(h, y1)
    if x1 - x0 < 3 or y1 - y0 < 3:
        return _verdict(None, 0, 0, stripe_hues, opt)
    crop = frame[y0:y1, x0:x1]
    disc = np.zeros(crop.shape[:2], np.uint8)
    cv2.fillPoly(disc, [np.round(inner - (x0, y0)).astype(np.int32)], 255)
    n_disc = cv2.countNonZero(disc)
    xy = cv2.transform(crop.astype(np.float32), _OPPONENT)  # (x, y) of the opponent plane
    x, y = cv2.split(xy)
    mag, hue = cv2.cartToPolar(x, y, angleInDegrees=True)
    gap = opt.shell_hue_gap_deg
    # uint8 masks (255 = true), combined by OpenCV: the disc's stripe pixels
    far_from_shell = cv2.inRange(cv2.absdiff(hue, float(shell_hue)), gap, 360.0 - gap)
    unclipped = cv2.inRange(crop, (0, 0, 0), (CLIPPED - 1,) * 3)
    chromatic = cv2.compare(mag, float(opt.stripe_min_chroma), cv2.CMP_GE)
    raw = cv2.bitwise_and(
        cv2.bitwise_and(unclipped, chromatic), cv2.bitwise_and(far_from_shell, disc)
    )
    core = cv2.erode(raw, _KERNEL3)  # the stripes' edges (blended with the shell) go
    n = cv2.countNonZero(core)
    if n < opt.min_stripe_pixels:  # noise breaks the stripes up: their pixels, edges too
        core, n = raw, cv2.countNonZero(raw)
    if n == 0:
        return _verdict(None, 0, n_disc, stripe_hues, opt)
    mean_x, mean_y = cv2.mean(xy, mask=core)[:2]
    return _verdict(math.degrees(math.atan2(mean_y, mean_x)) % 360.0, n, n_disc, stripe_hues, opt)


def _verdict(
    hue: float | None, n: int, n_disc: int, stripe_hues: np.ndarray, opt: ArenaTrackerOptions
) -> DiscAppearance:
    everyone = tuple(range(len(stripe_hues)))
    if n_disc == 0 or n < opt.stripeless_share * n_disc or (hue is None and n == 0):
        return DiscAppearance(AppearanceVerdict.STRIPELESS, None, (), hue, n, n_disc)
    if hue is None or n < opt.min_stripe_pixels:
        return DiscAppearance(AppearanceVerdict.AMBIGUOUS, None, everyone, hue, n, n_disc)
    d = hue_distance_deg(hue, stripe_hues)
    order = np.argsort(d)
    k = int(order[0])
    second = float(d[order[1]]) if len(d) > 1 else 180.0
    if d[k] <= opt.max_hue_error_deg and second - d[k] >= opt.min_hue_margin_deg:
        return DiscAppearance(AppearanceVerdict.IDENTIFIED, k, (k,), hue, n, n_disc)
    near = tuple(int(i) for i in np.nonzero(d <= opt.ambiguous_hue_deg)[0])
    if not near:
        return DiscAppearance(AppearanceVerdict.FOREIGN, None, (), hue, n, n_disc)
    return DiscAppearance(AppearanceVerdict.AMBIGUOUS, None, near, hue, n, n_disc)


def unidentified_reason(look: DiscAppearance) -> str:
    """Why a detection of appearance ``look`` was given to no robot (one line)."""
    if look.verdict == AppearanceVerdict.STRIPELESS:
        return 'no stripes (a blue object, not a robot)'
    if look.verdict == AppearanceVerdict.FOREIGN:
        return f"stripe hue {look.hue_deg:.0f} deg is no robot's"
    if look.verdict == AppearanceVerdict.AMBIGUOUS:
        if look.hue_deg is None or look.stripe_pixels < 1:
            return "too few stripe pixels and not in exactly one robot's gate"
        return (
            f"stripe hue {look.hue_deg:.0f} deg between robots and not in exactly one robot's gate"
        )
    return 'its robot took a better detection'
