"""What the ball detector takes and gives (no ROS imports): :class:`DetectOptions`, one field
per threshold with its range (each a tracker node parameter ``detect.<name>``,
docs/vision.md); :class:`Detection`, a ball found, with :class:`RoiData`, the images of its
region kept for the stripe orientation; :class:`DetectStatus`, the check that refused a blob;
:class:`ImageFrameError`, a frame that cannot be processed. The detector is
:mod:`glory_vision.detect`."""

from __future__ import annotations

from dataclasses import dataclass, field
import enum
from typing import Any

from glory_common.params import setting, validate_fields
import numpy as np

from .segment import red_mask

__all__ = ['DetectOptions', 'DetectStatus', 'Detection', 'ImageFrameError', 'RoiData']


class ImageFrameError(ValueError):
    """A frame that cannot be processed (wrong type, shape or size); the message says why."""


class DetectStatus(enum.Enum):
    """Why a candidate blob was (not) reported as the ball; the first check that failed.

    Each value names the :class:`DetectOptions` field that decides it.
    """

    OK = 'ok'
    #: no silhouette pixels (blue | red) in the box
    NO_BLOB = 'no blob'
    #: the largest blob is smaller than ``min_blob_area_px``
    BLOB_TOO_SMALL = 'blob too small'
    #: fewer than ``min_outline_points`` outline points off the image/ROI border
    TOO_FEW_OUTLINE_POINTS = 'too few outline points'
    #: fewer than ``min_edge_fraction`` of the outline shows an edge of ``min_edge_contrast``
    NO_CLEAR_EDGE = 'no clear edge'
    #: no cone fits the outline rays, or its axis does not point down to the floor
    NO_CONE = 'no cone fit'
    #: the cone axis meets the plane z = R behind or inside the ball's radius from the camera
    CENTRE_NOT_IN_FRONT = 'centre not in front of the camera'
    #: tan(half angle) / tan(model half angle) outside [``min_size_ratio``, ``max_size_ratio``]
    WRONG_SIZE = 'wrong size'
    #: RMS outline residual above ``max_residual_px``
    NOT_ROUND = 'not round'
    #: fewer than ``min_inlier_fraction`` of the outline points on the cone
    TOO_MANY_OUTLIERS = 'too many outliers'
    #: less than ``min_coverage`` of the outline (10 deg sectors) seen
    LOW_COVERAGE = 'low coverage'
    #: the confidence is below ``min_confidence``
    LOW_CONFIDENCE = 'low confidence'


@dataclass(frozen=True)
class DetectOptions:
    """Options of the detector (thresholds in OpenCV HSV units: H 0..179, S and V 0..255).

    Each field is a parameter of the tracker node (``detect.<name>``, docs/vision.md); the
    ranges are enforced here. The checks each produce a :class:`DetectStatus` when they fail.
    """

    blue_hue: tuple[int, int] = setting(
        (95, 135), 'inclusive hue range of the shell', min=0, max=179, lengths=(2,)
    )
    blue_sat_min: int = setting(60, 'minimum saturation of shell pixels', min=0, max=255)
    blue_val_min: int = setting(12, 'minimum value of shell pixels', min=0, max=255)
    red_hue_low_max: int = setting(12, 'red band 1 is hue 0..red_hue_low_max', min=0, max=179)
    red_hue_high_min: int = setting(165, 'red band 2 is hue red_hue_high_min..179', min=0, max=179)
    red_sat_min: int = setting(60, 'minimum saturation of stripe pixels', min=0, max=255)
    red_val_min: int = setting(12, 'minimum value of stripe pixels', min=0, max=255)
    coarse_factor: int = setting(
        4, 'shrink factor of the full search (1 = search at full resolution)', min=1, max=16
    )
    min_size_ratio: float = setting(
        0.8,
        'smallest accepted tan(fitted half angle) / tan(half angle the camera model predicts '
        'at the fitted position)',
        min=0.0,
        max=1.0,
        min_open=True,
        max_open=True,
    )
    max_size_ratio: float = setting(
        1.25, 'largest accepted size ratio (see min_size_ratio)', min=1.0, min_open=True
    )
    size_ratio_sigma: float = setting(
        0.1,
        'the confidence falls as exp(-((size_ratio - 1) / size_ratio_sigma)^2)',
        min=0.0,
        min_open=True,
    )
    max_residual_px: float = setting(
        1.5,
        'roundness: largest RMS distance of the outline points from the fitted cone',
        unit='px',
        min=0.0,
        min_open=True,
    )
    outlier_px: float = setting(
        2.0,
        'outline points further than this from the fit are trimmed',
        unit='px',
        min=0.0,
        min_open=True,
    )
    min_inlier_fraction: float = setting(
        0.6, 'smallest fraction of outline points kept after trimming', min=0.0, max=1.0
    )
    min_coverage: float = setting(
        0.45,
        'smallest fraction of the outline (10 deg sectors around the axis) seen; the rest '
        'may be cut by the image border or occluded',
        min=0.0,
        max=1.0,
    )
    roi_margin_px: int = setting(
        10, "margin around a candidate's box for the full-resolution fit", unit='px', min=0
    )
    max_candidates: int = setting(4, 'candidates fitted at most per full search', min=1)
    max_blob_area_ratio: float = setting(
        12.0,
        'blobs up to this many times the area of the ball are candidates (a ball merged with '
        'another blue object; its arc is found in the merged outline)',
        min=1.0,
    )
    min_arc_coverage: float = setting(
        0.6,
        'a ball found as an arc of a merged outline must cover this fraction of its outline',
        min=0.0,
        max=1.0,
    )
    max_fit_points: int = setting(
        120, 'outline points used by the fit at most (evenly subsampled)', min=12
    )
    min_blob_area_px: float = setting(
        20.0, 'a blob smaller than this is not fitted', unit='px^2', min=0.0
    )
    min_outline_points: int = setting(
        12, 'fewest outline points (off the image and ROI borders) to fit', min=6
    )
    open_kernel: int = setting(
        3,
        'size of the morphological opening that removes speckle (0 = off)',
        unit='px',
        min=0,
        max=15,
    )
    subpixel: bool = setting(
        True,
        'refine each outline point to the half-contrast crossing of a colour score that is '
        'linear in the coverage of the pixel (max(B - max(G, R), R - max(G, B)))',
    )
    edge_window_px: int = setting(
        4,
        'half length of the sub-pixel edge search line (covers blur)',
        unit='px',
        min=1,
        max=20,
    )
    min_edge_contrast: float = setting(
        12.0,
        'an outline point shows a clear edge when the colour score (0 on grey, 100 on the '
        'ball) drops by at least this across it',
        min=0.0,
        min_open=True,
    )
    min_edge_fraction: float = setting(
        0.5,
        'at least this fraction of the outline points must show a clear edge; a ball too dark '
        'or noisy for that is not reported (rather than reported wrong)',
        min=0.0,
        max=1.0,
    )
    bridge_hues: bool = setting(
        True, 'count the purple hues between blue and red (blurred stripe edges) as ball'
    )
    min_confidence: float = setting(
        0.3,
        'detections whose shape confidence is below this are not reported',
        min=0.0,
        max=1.0,
    )
    min_stripe_fraction: float = setting(
        0.01,
        'from above the stripes are always partly visible: a blob with less than this fraction '
        'of stripe (red or purple) pixels inside its silhouette is at best stripeless_confidence',
        min=0.0,
        max=1.0,
    )
    stripeless_confidence: float = setting(
        0.2,
        'the highest confidence of a blob without stripes (a flat blue decoy); reported, so that '
        'a consumer can refuse it',
        min=0.0,
        max=1.0,
    )

    def __post_init__(self) -> None:
        validate_fields(self)
        lo, hi = self.blue_hue
        if not (lo <= hi):
            raise ValueError(f'blue_hue: need lo <= hi, got {self.blue_hue}')
        if not (self.red_hue_low_max < self.red_hue_high_min):
            raise ValueError(
                'red hue bands: need red_hue_low_max < red_hue_high_min, got '
                f'{self.red_hue_low_max}, {self.red_hue_high_min}'
            )


@dataclass
class RoiData:
    """Per-ROI intermediate images, kept for the stripe orientation (avoids recomputing)."""

    x0: int
    y0: int
    hsv: np.ndarray
    ball: np.ndarray  # uint8 mask of the silhouette (blue | red) in the ROI
    contour: np.ndarray  # (N, 2) int outline points in full-image pixels
    options: DetectOptions = field(repr=False, default_factory=lambda: DetectOptions())
    _red: np.ndarray | None = field(default=None, repr=False)

    @property
    def red(self) -> np.ndarray:
        """uint8 mask of the red (stripe) pixels in the ROI, computed on first use."""
        if self._red is None:
            self._red = red_mask(self.hsv, self.options)
        return self._red


@dataclass
class Detection:
    """One ball found in a frame.

    Attributes:
        center: (3,) ball centre in map, m (z = R by construction).
        pixel: (2,) projection of the ball centre into the raw image, px (not the blob centre).
        blob_center: (2,) centroid of the silhouette's outline, px.
        radius_px: equivalent radius of the silhouette, sqrt(area / pi), px.
        half_angle: fitted half angle of the silhouette cone, rad.
        size_ratio: tan(fitted half angle) / tan(model half angle at the fitted position).
        residual_px: RMS outline residual of the inliers, px.
        coverage: fraction of the outline seen (10 deg sectors), 0..1.
        inlier_fraction: fraction of outline points kept.
        confidence: 0..1: the shape's confidence, at most ``stripeless_confidence`` when the
            blob shows no stripes (``stripe_fraction`` < ``min_stripe_fraction``).
        shape_confidence: 0..1 summary of size, residual, coverage and inliers.
        stripe_fraction: fraction of the silhouette's inner pixels (within the model's radius
            of the centre's projection) with a stripe hue (red or the purple of a blurred
            stripe edge); NaN when not measured (``BallDetector(stripe_check=False)``).
        touches_border: the silhouette is cut by the image border.
        box: (x0, y0, x1, y1) bounding box of the silhouette's outline, px (end exclusive).
    """

    center: np.ndarray
    blob_center: np.ndarray
    radius_px: float
    half_angle: float
    size_ratio: float
    residual_px: float
    coverage: float
    inlier_fraction: float
    confidence: float
    touches_border: bool
    box: tuple[int, int, int, int] = (0, 0, 0, 0)
    shape_confidence: float = 1.0
    stripe_fraction: float = 1.0
    roi: RoiData | None = field(default=None, repr=False)
    camera: Any = field(default=None, repr=False)
    _pixel: np.ndarray | None = field(default=None, repr=False)

    @property
    def pixel(self) -> np.ndarray:
        """(2,) projection of the ball centre into the raw image, px (computed on use)."""
        if self._pixel is None:
            self._pixel = self.camera.project(np.asarray(self.center).reshape(1, 3))[0]
        return self._pixel

    def as_dict(self) -> dict[str, Any]:
        return {
            'x': float(self.center[0]),
            'y': float(self.center[1]),
            'u': float(self.pixel[0]),
            'v': float(self.pixel[1]),
            'radius_px': float(self.radius_px),
            'confidence': float(self.confidence),
        }
