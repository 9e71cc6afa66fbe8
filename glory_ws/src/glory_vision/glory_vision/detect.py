"""Detection of the Glory ball in one overhead camera frame (paper Sec. 3.2).

Pipeline (no ROS imports; docs/vision.md has the reasons and the figures):

1. Segmentation in HSV: the shell is blue, the stripes red (two hue bands, hue wraps at
   0/180 in OpenCV). The silhouette is blue | red | the purple hues between (blurred stripe
   edges), opened to remove speckle.
2. Full search: the frame is shrunk by ``coarse_factor`` (nearest neighbour), segmented, and
   the connected components of plausible size become candidate boxes. Each candidate (or the
   tracker's predicted region of interest) is then fitted at full resolution.
3. Outline: the outer contour's points, except those on the image border or the ROI border
   (where the silhouette is cut), each moved to the sub-pixel edge: the half-contrast
   crossing of a linear colour score that is 0 on any grey and equal on shell and stripes,
   so linear in the pixel's coverage (:func:`score_weights`, :func:`refine_edges`).
4. Fit: the outline points become rays through the camera model. The rays of a sphere's
   silhouette form a circular cone tangent to the sphere, whose axis passes through the
   sphere's centre. A linear least-squares cone fit (d_i . w = 1, axis = w / |w|,
   cos(half angle) = 1 / |w|) with outlier trimming, or RANSAC over 3-ray cones when much of
   the outline is not the sphere's (an occluder), gives the axis; the ball centre is where the
   axis meets the plane z = R (the centre's height, not the floor). The silhouette's own
   centre is NOT the projection of the sphere centre (several px apart near the image
   edges), which is why the cone and not a 2-D blob centroid is fitted.
5. Checks against the camera model: the fitted half angle must match asin(R / distance) at
   that position (size), the outline residual must be small (roundness), enough of the
   outline must be seen (coverage) and show a clear edge, and the confidence must reach
   ``min_confidence``.

All lengths in m (map frame), angles in rad, pixel coordinates in OpenCV convention (centre of
the top-left pixel at (0, 0)).

The masks and edges are in :mod:`glory_vision.segment`, the cone fit in
:mod:`glory_vision.cone_fit`, the options (:class:`DetectOptions`, each threshold next to its
range), the outcomes (:class:`DetectStatus`, the check that refused a blob) and the result
(:class:`Detection`) in :mod:`glory_vision.detection`. Over 500 lines because the detector
class holds the one pipeline above, which both trackers share (the one-ball tracker and the
arena tracker's chroma edges and closing, issue 26): split, its steps would pass their state
between modules.
"""

from __future__ import annotations

import math
from typing import Any

import cv2
import numpy as np

from .cone_fit import cone_coverage, fit_cone
from .detection import Detection, DetectOptions, DetectStatus, ImageFrameError, RoiData
from .segment import (
    ball_mask,
    blue_mask,
    cut_outline_points,
    red_mask,
    refine_edges,
    refine_edges_chroma,
    score_weights,
    silhouette_mask,
    stripe_fraction,
)

__all__ = [
    'BallDetector',
    'DetectOptions',
    'DetectStatus',
    'Detection',
    'ImageFrameError',
    'ball_mask',
    'blue_mask',
    'fit_cone',
    'red_mask',
]


#: Failures of a whole outline after which the ball's arc is looked for within it.
_ARC_RETRY = frozenset(
    {
        DetectStatus.NO_CONE,
        DetectStatus.WRONG_SIZE,
        DetectStatus.NOT_ROUND,
        DetectStatus.TOO_MANY_OUTLIERS,
        DetectStatus.LOW_COVERAGE,
        DetectStatus.LOW_CONFIDENCE,
    }
)


# ---------------------------------------------------------------------------------- detector


class BallDetector:
    """Finds the ball in BGR frames of one calibrated camera.

    Args:
        camera: a ``glory_vision.camera.CameraModel`` (project, pixel_rays, sphere_outline).
        ball: a ``glory_vision.ball.BallAppearance`` (radius R, colours); the centre is on
            the plane z = R.
        options: detection options.
        chroma_edges: refine the outline on the chroma (any colour against grey) instead of
            the linear score of this ball's two colours: for balls whose stripes have other
            colours (the arena's, :mod:`glory_vision.arena_tracker`).
        close_px: at full resolution, close the silhouette mask with a square of this size
            after the opening (0: not): stripes whose blend with the shell is almost grey
            (yellow on blue) would otherwise cut the silhouette into pieces along their edges.
        stripe_check: measure the red stripes' share of each blob (``stripe_fraction``; a
            blob without caps its ``confidence`` at ``stripeless_confidence``). False for
            balls whose stripes are told by their own measure (the arena's): then
            ``stripe_fraction`` is NaN and ``confidence`` the shape's.
    """

    def __init__(
        self,
        camera: Any,
        ball: Any,
        options: DetectOptions | None = None,
        chroma_edges: bool = False,
        close_px: int = 0,
        stripe_check: bool = True,
    ) -> None:
        self.camera = camera
        self.chroma_edges = bool(chroma_edges)
        self.stripe_check = bool(stripe_check)
        self.ball = ball
        self.radius = float(ball.radius)
        self._score_w = score_weights(ball.shell_bgr, ball.stripe_bgr)
        self.options = options or DetectOptions()
        self.width = int(camera.width)
        self.height = int(camera.height)
        self._origin = np.asarray(camera.position, dtype=float).reshape(3)
        self._focal = float(math.sqrt(camera.K[0, 0] * camera.K[1, 1]))
        k = int(self.options.open_kernel)
        self._kernel = cv2.getStructuringElement(cv2.MORPH_RECT, (k, k)) if k > 1 else None
        c = int(close_px)
        self._close = cv2.getStructuringElement(cv2.MORPH_RECT, (c, c)) if c > 1 else None
        # silhouette radius of the ball below the camera, px (the scale of the blob searches)
        self._r_nominal = (
            self._focal * self.radius / max(float(self._origin[2]) - self.radius, 1e-3)
        )

    def check_frame(self, frame: Any) -> np.ndarray:
        """The frame if it is a uint8 BGR image of the calibrated size; else ImageFrameError."""
        if not isinstance(frame, np.ndarray):
            raise ImageFrameError(f'frame must be a numpy array, got {type(frame).__name__}')
        if frame.dtype != np.uint8 or frame.ndim != 3 or frame.shape[2] != 3:
            raise ImageFrameError(
                f'frame must be uint8 BGR (H, W, 3), got {frame.dtype} {frame.shape}; convert '
                'mono/other encodings first'
            )
        h, w = frame.shape[:2]
        if (w, h) != (self.width, self.height):
            raise ImageFrameError(
                f'frame is {w}x{h} px but the camera calibration is {self.width}x'
                f'{self.height}; use the calibration of this camera (camera_file)'
            )
        return frame

    def expected_radius_px(self, center: np.ndarray) -> float:
        """Approximate silhouette radius (px) of the ball with its centre at ``center`` (m)."""
        L = float(np.linalg.norm(np.asarray(center, dtype=float) - self._origin))
        if L <= self.radius:
            return float('inf')
        return self._focal * math.tan(math.asin(self.radius / L))

    def predicted_box(self, center: np.ndarray, margin_px: float) -> tuple[int, int, int, int]:
        """Pixel box (x0, y0, x1, y1), clipped to the image, of the ball's silhouette at
        ``center`` (m) grown by ``margin_px``; empty (x1 <= x0) when out of view."""
        out = self.camera.sphere_outline(np.asarray(center, dtype=float), self.radius, n=24)
        if not np.all(np.isfinite(out)):
            return (0, 0, 0, 0)
        x0 = int(math.floor(out[:, 0].min() - margin_px))
        x1 = int(math.ceil(out[:, 0].max() + margin_px)) + 1
        y0 = int(math.floor(out[:, 1].min() - margin_px))
        y1 = int(math.ceil(out[:, 1].max() + margin_px)) + 1
        return (max(0, x0), max(0, y0), min(self.width, x1), min(self.height, y1))

    def candidates(self, frame: np.ndarray) -> list[tuple[int, int, int, int]]:
        """Full search on the shrunk frame: boxes (x0, y0, x1, y1) of plausible blobs, px."""
        opt = self.options
        f = int(opt.coarse_factor)
        if f > 1:
            # nearest neighbour: 7x cheaper than area averaging; the blob is all we need here
            small = cv2.resize(
                frame, (self.width // f, self.height // f), interpolation=cv2.INTER_NEAREST
            )
        else:
            small = frame
        hsv = cv2.cvtColor(small, cv2.COLOR_BGR2HSV)
        mask = silhouette_mask(hsv, opt)
        if self._kernel is not None:
            # speckle (sensor noise on a dark floor passes the saturation test) goes; the
            # ball's blob (~13 px radius at the coarse scale) stays
            mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, self._kernel)
        n, _, stats, cents = cv2.connectedComponentsWithStats(mask, connectivity=8)
        if n <= 1:
            return []
        r_nominal = self._r_nominal
        min_area = 0.08 * math.pi * r_nominal**2 / (f * f)  # partly visible at the border
        # a ball merged with another blue object makes a larger blob (its arc is found in it)
        max_area = opt.max_blob_area_ratio * math.pi * r_nominal**2 / (f * f)
        found = []
        for i in range(1, n):
            x, y, w, h, area = (int(v) for v in stats[i])
            if area < min_area or area > max_area:
                continue
            found.append((abs(area - math.pi * (r_nominal / f) ** 2), i))
        found.sort(key=lambda t: t[0])
        m = opt.roi_margin_px + f
        half = 1.5 * r_nominal  # a part of the ball (split by an occluder) still gets a box
        boxes = []
        for _, i in found[: opt.max_candidates]:
            x, y, w, h, _ = (int(v) for v in stats[i])
            cu, cv = (float(c) * f for c in cents[i])
            boxes.append(
                (
                    max(0, int(min(x * f - m, cu - half))),
                    max(0, int(min(y * f - m, cv - half))),
                    min(self.width, int(max((x + w) * f + m, cu + half))),
                    min(self.height, int(max((y + h) * f + m, cv + half))),
                )
            )
        return boxes

    def detect_all(self, frame: np.ndarray) -> list[Detection]:
        """Full search: every accepted ball, best confidence first."""
        frame = self.check_frame(frame)
        out: list[Detection] = []
        for box in self.candidates(frame):
            det = self.fit_box(frame, box)
            if det is None:
                continue
            # two candidate boxes (parts of one ball) may give the same ball: keep the best
            same = [k for k, o in enumerate(out) if np.linalg.norm(o.center - det.center) < 0.05]
            if not same:
                out.append(det)
            elif det.confidence > out[same[0]].confidence:
                out[same[0]] = det
        out.sort(key=lambda d: -d.confidence)
        return out

    def detect(self, frame: np.ndarray) -> Detection | None:
        """Full search: the best accepted ball, or None."""
        dets = self.detect_all(frame)
        return dets[0] if dets else None

    def fit_box(
        self, frame: np.ndarray, box: tuple[int, int, int, int], allow_cut: bool = False
    ) -> Detection | None:
        """The ball fitted in the pixel box (x0, y0, x1, y1), or None (see :meth:`fit`)."""
        return self.fit(frame, box, allow_cut)[0]

    def fit(
        self, frame: np.ndarray, box: tuple[int, int, int, int], allow_cut: bool = False
    ) -> tuple[Detection | None, DetectStatus]:
        """Fit the ball in the pixel box (x0, y0, x1, y1) at full resolution.

        Returns (detection, DetectStatus.OK), or (None, the reason) when no blob in the box
        passes the camera-model checks. If the largest blob touches a box side that is not an
        image border the box was too small; those outline points are ignored (and the
        coverage check decides) unless the caller enlarges the box (``allow_cut`` False: the
        detector retries once with a larger box itself).
        """
        opt = self.options
        x0, y0, x1, y1 = (int(v) for v in box)
        if x1 - x0 < 4 or y1 - y0 < 4:
            return None, DetectStatus.NO_BLOB
        roi = frame[y0:y1, x0:x1]
        hsv = cv2.cvtColor(roi, cv2.COLOR_BGR2HSV)
        mask = silhouette_mask(hsv, opt)
        if self._kernel is not None:
            mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, self._kernel)
        if self._close is not None:
            mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, self._close)
        contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        if not contours:
            return None, DetectStatus.NO_BLOB
        areas = [cv2.contourArea(c) for c in contours]
        k = int(np.argmax(areas))
        area = areas[k]
        if area < opt.min_blob_area_px:
            return None, DetectStatus.BLOB_TOO_SMALL
        det, why = self._fit_outline(
            frame, roi, hsv, mask, (x0, y0, x1, y1), contours[k].reshape(-1, 2), area, allow_cut
        )
        parts = [c for c, a in zip(contours, areas, strict=True) if a >= 0.1 * area]
        if det is None and len(parts) > 1:
            # An occluder may split the silhouette: fit all of its parts together (the
            # occluder's own edges are not tangent to the sphere and get trimmed).
            pts = np.concatenate([c.reshape(-1, 2) for c in parts])
            total = float(sum(a for a in areas if a >= 0.1 * area))
            det2, why2 = self._fit_outline(
                frame, roi, hsv, mask, (x0, y0, x1, y1), pts, total, True
            )
            if det2 is not None:
                det, why = det2, why2
        if det is None and why in _ARC_RETRY and area >= 0.5 * math.pi * self._r_nominal**2:
            # A ball touching another blue object: one merged outline. Find the ball's arc.
            det2, why2 = self._fit_arcs(frame, roi, hsv, mask, (x0, y0, x1, y1), contours[k])
            if det2 is not None:
                det, why = det2, why2
        return det, why

    def _fit_arcs(
        self,
        frame: np.ndarray,
        roi: np.ndarray,
        hsv: np.ndarray,
        mask: np.ndarray,
        box: tuple[int, int, int, int],
        contour: np.ndarray,
    ) -> tuple[Detection | None, DetectStatus]:
        """The ball's arc within a merged outline (the ball touching another blue object).

        Ball-sized inscribed circles of the blob (peaks of its distance transform whose value
        is near the radius the camera model predicts there) are candidate centres. For each,
        the outline points near the silhouette predicted at that centre are fitted
        (:meth:`_fit_outline`), then reselected near the silhouette of the fitted centre and
        fitted again; an arc fit must cover ``min_arc_coverage`` of the outline. The most
        confident ball is returned.
        """
        opt = self.options
        x0, y0 = box[0], box[1]
        offset = np.array([x0, y0], dtype=float)
        blob = np.zeros(mask.shape, np.uint8)
        cv2.drawContours(blob, [contour], -1, 255, -1)
        dist = cv2.distanceTransform(blob, cv2.DIST_L2, 5)
        k = max(3, int(self._r_nominal) | 1)
        peaks = (dist >= cv2.dilate(dist, np.ones((k, k), np.uint8))) & (
            dist > 0.6 * self._r_nominal
        )
        ys, xs = np.nonzero(peaks)
        order = np.argsort(-dist[ys, xs])
        chosen: list[np.ndarray] = []
        for i in order:  # non-maximum suppression: peaks a radius apart, four at most
            p = np.array([xs[i], ys[i]], dtype=float)
            if all(np.linalg.norm(p - q) > self._r_nominal for q in chosen):
                chosen.append(p)
            if len(chosen) == 4:
                break
        pts = contour.reshape(-1, 2).astype(float)
        best: Detection | None = None
        why = DetectStatus.TOO_MANY_OUTLIERS
        for p in chosen:
            centre = self.camera.pixels_to_plane((p + offset).reshape(1, 2), self.radius)[0]
            r_exp = self.expected_radius_px(centre)
            if not (np.all(np.isfinite(centre)) and math.isfinite(r_exp)):
                continue
            if not (0.7 * r_exp <= dist[int(p[1]), int(p[0])] <= 1.3 * r_exp):
                continue  # not a ball-sized part of the blob
            det = None
            tol = 0.15 * r_exp
            for _ in range(2):
                outline = self.camera.sphere_outline(centre, self.radius, n=360) - offset
                if not np.all(np.isfinite(outline)):
                    break
                d2 = ((pts[:, None, :] - outline[None, :, :]) ** 2).sum(axis=2).min(axis=1)
                near = pts[d2 < tol * tol].astype(np.int32)
                if near.shape[0] < opt.min_outline_points:
                    break
                det, why = self._fit_outline(
                    frame, roi, hsv, mask, box, near, math.pi * r_exp**2, True
                )
                if det is None:
                    break
                centre, tol = det.center, max(3.0, 2.0 * opt.outlier_px)
            if det is None:
                continue
            if det.coverage < opt.min_arc_coverage:
                why = DetectStatus.LOW_COVERAGE
                continue
            if best is None or det.confidence > best.confidence:
                best = det
        return (best, DetectStatus.OK) if best is not None else (None, why)

    def _stripe_fraction(
        self, hsv: np.ndarray, mask: np.ndarray, center: np.ndarray, offset: np.ndarray
    ) -> float:
        """:func:`stripe_fraction` of the silhouette ``mask`` (ROI) within the model's
        silhouette radius of the projection of ``center`` (m), so that a blue object touching
        the ball does not dilute it."""
        u, v = self.camera.project(center.reshape(1, 3))[0] - offset
        return stripe_fraction(hsv, mask, (u, v), self.expected_radius_px(center), self.options)

    def _fit_outline(
        self,
        frame: np.ndarray,
        roi: np.ndarray,
        hsv: np.ndarray,
        mask: np.ndarray,
        box: tuple[int, int, int, int],
        pts: np.ndarray,
        area: float,
        allow_cut: bool,
    ) -> tuple[Detection | None, DetectStatus]:
        """Fit the sphere to outline points ``pts`` (ROI pixels) of a blob of ``area`` px."""
        opt = self.options
        x0, y0, x1, y1 = box
        on_img_border, on_roi_border, (bx, by, bww, bhh) = cut_outline_points(
            pts, box, self.width, self.height
        )
        if not allow_cut and np.any(on_roi_border):
            # The blob runs out of the box: grow the box around the blob once and refit.
            m = opt.roi_margin_px + 2
            grown = (
                max(0, x0 + bx - max(bww, 2 * m)),
                max(0, y0 + by - max(bhh, 2 * m)),
                min(self.width, x0 + bx + 2 * bww + 2 * m),
                min(self.height, y0 + by + 2 * bhh + 2 * m),
            )
            if grown != (x0, y0, x1, y1):
                return self.fit(frame, grown, allow_cut=True)
        offset = np.array([x0, y0], dtype=float)
        fit_pts, why = self._edge_points(roi, pts[~(on_img_border | on_roi_border)])
        if fit_pts is None:
            return None, why
        fit_pts += offset
        origin, dirs = self.camera.pixel_rays(fit_pts)
        cone = fit_cone(dirs, opt.outlier_px / self._focal)
        if cone is None or cone.axis[2] >= -1e-6:
            return None, DetectStatus.NO_CONE
        # Eq.: centre on the plane z = R along the cone axis (the axis passes the centre).
        t = (self.radius - origin[2]) / cone.axis[2]
        if t <= self.radius:
            return None, DetectStatus.CENTRE_NOT_IN_FRONT
        center = origin + t * cone.axis
        L = float(np.linalg.norm(center - origin))
        model_half = math.asin(min(1.0, self.radius / L))
        size_ratio = math.tan(cone.half_angle) / math.tan(model_half)
        inl = cone.inliers
        inlier_fraction = float(np.count_nonzero(inl)) / len(inl)
        residual_px = float(np.sqrt(np.mean(cone.residual[inl] ** 2))) * self._focal
        coverage = cone_coverage(cone.axis, dirs[inl])
        failed = _shape_check(size_ratio, residual_px, inlier_fraction, coverage, opt)
        if failed is not None:
            return None, failed
        confidence = _shape_confidence(coverage, inlier_fraction, residual_px, size_ratio, opt)
        if confidence < opt.min_confidence:
            return None, DetectStatus.LOW_CONFIDENCE
        stripes = (
            self._stripe_fraction(hsv, mask, center, offset) if self.stripe_check else math.nan
        )
        det = Detection(
            center=center,
            blob_center=pts.mean(axis=0) + offset,
            radius_px=math.sqrt(area / math.pi) + 0.5,
            half_angle=cone.half_angle,
            size_ratio=size_ratio,
            residual_px=residual_px,
            coverage=coverage,
            inlier_fraction=inlier_fraction,
            confidence=(
                min(confidence, opt.stripeless_confidence)
                if stripes < opt.min_stripe_fraction  # False for NaN: not measured
                else confidence
            ),
            shape_confidence=confidence,
            stripe_fraction=stripes,
            touches_border=bool(np.any(on_img_border)),
            box=(x0 + bx, y0 + by, x0 + bx + bww, y0 + by + bhh),
            roi=RoiData(x0=x0, y0=y0, hsv=hsv, ball=mask, contour=pts + (x0, y0), options=opt),
            camera=self.camera,
        )
        return det, DetectStatus.OK

    def _edge_points(
        self, roi: np.ndarray, pts: np.ndarray
    ) -> tuple[np.ndarray | None, DetectStatus]:
        """The outline points to fit (ROI pixels, float): at most ``max_fit_points`` of
        ``pts`` (evenly subsampled), each moved to its sub-pixel edge when ``subpixel``; None
        and the reason when too few remain or too few show a clear edge."""
        opt = self.options
        fit_pts = pts.astype(float)
        n_fit = fit_pts.shape[0]
        if n_fit < opt.min_outline_points:
            return None, DetectStatus.TOO_FEW_OUTLINE_POINTS
        if n_fit > opt.max_fit_points:
            fit_pts = fit_pts[
                (np.arange(opt.max_fit_points) * (n_fit / opt.max_fit_points)).astype(int)
            ]
        if opt.subpixel:
            c0 = fit_pts.sum(axis=0) / fit_pts.shape[0]
            if self.chroma_edges:
                ref, ok = refine_edges_chroma(
                    roi, fit_pts, c0, opt.edge_window_px, opt.min_edge_contrast
                )
            else:
                ref, ok = refine_edges(
                    roi, self._score_w, fit_pts, c0, opt.edge_window_px, opt.min_edge_contrast
                )
            n_ok = int(np.count_nonzero(ok))
            if n_ok < max(opt.min_outline_points, opt.min_edge_fraction * len(ok)):
                return None, DetectStatus.NO_CLEAR_EDGE
            fit_pts = ref[ok]
        return fit_pts, DetectStatus.OK


def _shape_check(
    size_ratio: float,
    residual_px: float,
    inlier_fraction: float,
    coverage: float,
    opt: DetectOptions,
) -> DetectStatus | None:
    """The first shape check that fails (size, roundness in px, inliers, coverage), or None."""
    if not (opt.min_size_ratio <= size_ratio <= opt.max_size_ratio):
        return DetectStatus.WRONG_SIZE
    if residual_px > opt.max_residual_px:
        return DetectStatus.NOT_ROUND
    if inlier_fraction < opt.min_inlier_fraction:
        return DetectStatus.TOO_MANY_OUTLIERS
    if coverage < opt.min_coverage:
        return DetectStatus.LOW_COVERAGE
    return None


def _shape_confidence(
    coverage: float,
    inlier_fraction: float,
    residual_px: float,
    size_ratio: float,
    opt: DetectOptions,
) -> float:
    """0..1 from coverage, inliers, roundness (px) and size ratio; 1 for a full outline, all
    inliers and the size right at half the residual limit."""
    confidence = (
        coverage
        * inlier_fraction
        * math.exp(-((residual_px / opt.max_residual_px) ** 2))
        * math.exp(-(((size_ratio - 1.0) / opt.size_ratio_sigma) ** 2))
    )
    return float(min(1.0, max(0.0, confidence / math.exp(-0.25))))
