"""Ball tracker: detection + constant-velocity Kalman filter + stripe orientation (no ROS).

States (numbering as glory_msgs/TrackerStatus):

- TRACKING: the ball was measured in this frame (inside the innovation gate).
- COASTING: no accepted measurement in this frame, but at most ``max_coast_frames`` in a
  row; the position is the filter's prediction.
- LOST: no track. Every frame is searched in full; the first accepted detection starts a
  new track (TRACKING in that same frame).

A tracked frame only searches the region of interest around the predicted silhouette (the
predicted centre's sphere outline through the camera model, grown by a margin and three
predicted standard deviations); the full search runs only when that fails.

Units: m, m/s, s; rotations body -> map.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from enum import IntEnum
import math
import os
from pathlib import Path
from typing import Any

import cv2
from glory_common.params import ParamError, setting, validate_fields
from glory_common.rotations import matrix_yaw
import numpy as np

from .detect import BallDetector, Detection, DetectOptions
from .orientation import StripeOptions, stripe_vectors_in
from .orientation_track import OrientationTrack

__all__ = [
    'ConstantVelocityKalman',
    'TrackResult',
    'TrackState',
    'Tracker',
    'TrackerConfigError',
    'TrackerOptions',
    'default_tracker_path',
    'load_tracker_options',
]


class TrackState(IntEnum):
    """Tracker state; the values are those of glory_msgs/TrackerStatus."""

    TRACKING = 0
    COASTING = 1
    LOST = 2


class TrackerConfigError(ValueError):
    """Invalid tracker options (file or values); the message names the field."""


@dataclass(frozen=True)
class TrackerOptions:
    """Options of :class:`Tracker`: the filter's and the search's, plus ``detect`` and
    ``stripes`` (each field a parameter of the tracker node; ranges enforced here)."""

    detect: DetectOptions = field(default_factory=DetectOptions)
    stripes: StripeOptions = field(default_factory=StripeOptions)
    meas_sigma: float = setting(
        0.0015,
        'standard deviation of one position measurement',
        unit='m',
        min=0.0,
        min_open=True,
    )
    accel_sigma: float = setting(
        3.0,
        "white-acceleration process noise of the Kalman filter (the ball's accelerations are "
        'well below 1 m/s^2; larger values follow kicks faster)',
        unit='m/s^2',
        min=0.0,
        min_open=True,
    )
    init_vel_sigma: float = setting(
        1.0, 'velocity uncertainty of a new track', unit='m/s', min=0.0, min_open=True
    )
    gate_chi2: float = setting(
        16.0,
        'innovation gate, squared Mahalanobis distance (2 dof; 13.8 = 99.9 %)',
        min=0.0,
        min_open=True,
    )
    gate_floor: float = setting(
        0.02,
        'a measurement this close to the prediction is always accepted (keeps the gate from '
        'collapsing on a slow, well-tracked ball)',
        unit='m',
        min=0.0,
    )
    max_coast_frames: int = setting(
        1, 'frames without a measurement before the track is LOST', min=0
    )
    roi_margin_px: float = setting(
        10.0,
        'margin of the region of interest around the predicted silhouette',
        unit='px',
        min=0.0,
    )
    max_dt: float = setting(
        1.0,
        'a longer gap between frames (or a stamp going backwards) restarts the track; a '
        'repeated stamp is processed with dt = 0',
        unit='s',
        min=0.0,
        min_open=True,
    )

    def __post_init__(self) -> None:
        try:
            validate_fields(self)
        except ParamError as exc:
            raise TrackerConfigError(str(exc)) from None


def default_tracker_path() -> Path:
    """Path of the package's config/tracker.yaml (see :mod:`glory_vision.tracker_params`)."""
    from glory_vision.tracker_params import default_tracker_path as path

    return path()


def load_tracker_options(path: str | os.PathLike | None = None) -> TrackerOptions:
    """Tracker options from YAML (see :func:`glory_vision.tracker_params.load_tracker_options`)."""
    from glory_vision.tracker_params import load_tracker_options as load

    return load(path)


class ConstantVelocityKalman:
    """Kalman filter on x = (p_x, p_y, v_x, v_y) with white-acceleration process noise."""

    def __init__(self, meas_sigma: float, accel_sigma: float) -> None:
        self.r = float(meas_sigma) ** 2
        self.q = float(accel_sigma) ** 2
        self.x = np.zeros(4)
        self.P = np.eye(4)

    def init(self, pos: Any, vel_sigma: float) -> None:
        self.x = np.array([float(pos[0]), float(pos[1]), 0.0, 0.0])
        self.P = np.diag([self.r, self.r, vel_sigma**2, vel_sigma**2])

    def predict(self, dt: float) -> None:
        F = np.eye(4)
        F[0, 2] = F[1, 3] = dt
        q = self.q
        Q = np.zeros((4, 4))
        Q[0, 0] = Q[1, 1] = q * dt**3 / 3.0
        Q[0, 2] = Q[2, 0] = Q[1, 3] = Q[3, 1] = q * dt**2 / 2.0
        Q[2, 2] = Q[3, 3] = q * dt
        self.x = F @ self.x
        self.P = F @ self.P @ F.T + Q

    def innovation(self, z: Any) -> tuple[np.ndarray, np.ndarray, float]:
        """(innovation y, its covariance S, squared Mahalanobis distance) of a position z."""
        y = np.asarray(z, dtype=float)[:2] - self.x[:2]
        S = self.P[:2, :2] + self.r * np.eye(2)
        return y, S, float(y @ np.linalg.solve(S, y))

    def update(self, z: Any) -> None:
        y, S, _ = self.innovation(z)
        K = self.P[:, :2] @ np.linalg.inv(S)
        self.x = self.x + K @ y
        I_KH = np.eye(4)
        I_KH[:, :2] -= K
        self.P = I_KH @ self.P @ I_KH.T + self.r * (K @ K.T)  # Joseph form

    @property
    def position(self) -> np.ndarray:
        return self.x[:2].copy()

    @property
    def velocity(self) -> np.ndarray:
        return self.x[2:].copy()


@dataclass
class TrackResult:
    """Result of one frame.

    Attributes:
        state: TRACKING / COASTING / LOST after this frame.
        position: (3,) ball centre in map (z = R), m; None when LOST.
        velocity: (2,) filtered velocity, m/s; None when LOST.
        confidence: 0..1 of the position (detection confidence; decays while coasting).
        detection: this frame's accepted detection, or None.
        orientation: rotation body -> map, or None when not known.
        orientation_confidence: 0..1 (0 when unknown).
        orientation_resolved: the stripe symmetry is resolved (a prior was given).
        yaw: yaw of the orientation, rad (None when unknown).
        searched: 'roi', 'full' or 'roi+full': what this frame searched.
        text: a short human-readable note.
    """

    state: TrackState
    position: np.ndarray | None
    velocity: np.ndarray | None
    confidence: float
    detection: Detection | None
    orientation: np.ndarray | None
    orientation_confidence: float
    orientation_resolved: bool
    yaw: float | None
    searched: str
    text: str = ''


class Tracker:
    """Tracks the ball over a sequence of frames.

    Args:
        camera: ``glory_vision.camera.CameraModel``.
        ball: ``glory_vision.ball.BallAppearance``.
        options: :class:`TrackerOptions`.
    """

    def __init__(self, camera: Any, ball: Any, options: TrackerOptions | None = None) -> None:
        self.camera = camera
        self.ball = ball
        self.options = options or TrackerOptions()
        self.detector = BallDetector(camera, ball, self.options.detect)
        self.kf = ConstantVelocityKalman(self.options.meas_sigma, self.options.accel_sigma)
        self.state = TrackState.LOST
        self._stamp: float | None = None
        self._misses = 0
        self._confidence = 0.0
        self._orient = OrientationTrack(ball)  # the stripe orientation between frames
        self._last_det: Detection | None = None
        self._kernel3 = np.ones((3, 3), np.uint8)
        self._kernel5 = np.ones((5, 5), np.uint8)
        self._next_options: deque[TrackerOptions] = deque(maxlen=1)  # atomic append / pop

    def use_options(self, options: TrackerOptions) -> None:
        """Take changed options from the next frame on (`process`; the node's dynamic rows:
        gates and acceptance thresholds, read at each frame; another thread may call it). The
        filter's noises and the detector's opening kernel, built at start, keep their values
        (those rows are read-only)."""
        self._next_options.append(options)

    # ------------------------------------------------------------------ external prior

    def set_orientation_prior(self, rotation: Any) -> None:
        """Give the ball's orientation from outside (e.g. the planner's model), body -> map.

        The next stripe fit is snapped to the symmetric solution nearest to it, which resolves
        the 8-fold symmetry of the stripes; continuity keeps it resolved afterwards.
        """
        self._orient.set_prior(rotation)

    def reset(self) -> None:
        """Forget the track (the next frame is searched in full)."""
        self.state = TrackState.LOST
        self._stamp = None
        self._misses = 0

    # ------------------------------------------------------------------ per frame

    def process(self, frame: np.ndarray, stamp: float) -> TrackResult:
        """Process one BGR frame taken at ``stamp`` (s). Raises ImageFrameError on a bad frame."""
        frame = self.detector.check_frame(frame)
        if self._next_options:  # changed by use_options: from this frame on
            options = self._next_options.pop()
            self.options, self.detector.options = options, options.detect
        opt = self.options
        stamp = float(stamp)
        text = ''
        if self.state != TrackState.LOST and self._stamp is not None:
            dt = stamp - self._stamp
            if not (0.0 <= dt <= opt.max_dt):  # a repeated stamp (dt = 0) is a repeated frame
                text = f'track restarted: {dt:.3f} s since the last frame'
                self.reset()
        det: Detection | None = None
        searched = 'full'
        dt = 0.0
        if self.state != TrackState.LOST:
            dt = stamp - self._stamp
            self.kf.predict(dt)
            det, searched = self._search_tracked(frame)
            if det is not None and not self._striped(det):
                # Tracking a blob without stripes: a ball that shows them elsewhere wins.
                better = [d for d in self.detector.detect_all(frame) if self._striped(d)]
                if better:
                    det = self._pick_new(better)
                    self.kf.init(det.center, opt.init_vel_sigma)
                    self._orient.forget()
                    text = text or 'ball found (the tracked blob shows no stripes)'
                    searched += '+full'
            if det is not None:
                self.kf.update(det.center)
                self._misses = 0
                self.state = TrackState.TRACKING
                self._confidence = det.confidence
            else:
                self._misses += 1
                if self._misses > opt.max_coast_frames:
                    self.state = TrackState.LOST
                    text = text or 'ball lost'
                else:
                    self.state = TrackState.COASTING
                    self._confidence *= 0.5
        else:
            dets = self.detector.detect_all(frame)
            if dets:
                det = self._pick_new(dets)
                self.kf.init(det.center, opt.init_vel_sigma)
                self._misses = 0
                self.state = TrackState.TRACKING
                self._confidence = det.confidence
                text = text or 'ball found'
        self._stamp = stamp
        self._last_det = det
        if self.state == TrackState.LOST:
            self._orient.forget()
            return TrackResult(
                TrackState.LOST, None, None, 0.0, None, None, 0.0, False, None, searched, text
            )
        if det is not None and not self._striped(det):
            note = 'no stripes seen: low confidence (a flat blue object?)'
            text = f'{text}; {note}' if text else note
        pos = np.array([self.kf.x[0], self.kf.x[1], self.ball.radius])
        vel = self.kf.velocity
        self._update_orientation(det, pos, vel, dt)
        orient = self._orient.orientation
        return TrackResult(
            state=self.state,
            position=pos,
            velocity=vel,
            confidence=float(self._confidence),
            detection=det,
            orientation=orient,
            orientation_confidence=float(self._orient.confidence),
            orientation_resolved=self._orient.is_resolved,
            yaw=matrix_yaw(orient) if orient is not None else None,
            searched=searched,
            text=text,
        )

    # ------------------------------------------------------------------ helpers

    def _gate_ok(self, det: Detection) -> tuple[bool, float]:
        y, _, d2 = self.kf.innovation(det.center)
        return d2 <= self.options.gate_chi2 or float(
            np.linalg.norm(y)
        ) <= self.options.gate_floor, d2

    def _search_tracked(self, frame: np.ndarray) -> tuple[Detection | None, str]:
        opt = self.options
        pred = np.array([self.kf.x[0], self.kf.x[1], self.ball.radius])
        P = self.kf.P
        # largest eigenvalue of the 2x2 position covariance, closed form
        tr, det2 = P[0, 0] + P[1, 1], P[0, 0] * P[1, 1] - P[0, 1] * P[1, 0]
        lam = 0.5 * tr + math.sqrt(max(0.25 * tr * tr - det2, 0.0))
        L = float(np.linalg.norm(pred - self.detector._origin))
        sig_px = 3.0 * math.sqrt(max(lam, 0.0)) * self.detector._focal / max(L, 1e-3)
        margin = opt.roi_margin_px + min(sig_px, 200.0)
        last = self._last_det
        if last is not None and not last.touches_border:
            # The last silhouette's box moved by the predicted motion of the centre's pixel.
            px = self.camera.project(np.vstack([last.center, pred]))
            du, dv = px[1] - px[0]
            x0, y0, x1, y1 = last.box
            box = (
                max(0, int(math.floor(x0 + du - margin))),
                max(0, int(math.floor(y0 + dv - margin))),
                min(self.detector.width, int(math.ceil(x1 + du + margin))),
                min(self.detector.height, int(math.ceil(y1 + dv + margin))),
            )
        else:
            box = self.detector.predicted_box(pred, margin)
        if box[2] > box[0] and box[3] > box[1]:
            det = self.detector.fit_box(frame, box)
            if det is not None and self._gate_ok(det)[0]:
                return det, 'roi'
        # The region of interest failed: search the whole frame for a ball inside the gate.
        best, best_d2 = None, math.inf
        for d in self.detector.detect_all(frame):
            ok, d2 = self._gate_ok(d)
            if ok and d2 < best_d2:
                best, best_d2 = d, d2
        return best, 'roi+full'

    def _pick_new(self, dets: list[Detection]) -> Detection:
        """A new track: the most confident blob (one without stripes is a decoy: its
        confidence is capped at ``detect.stripeless_confidence``)."""
        return max(dets, key=lambda d: d.confidence)

    def _striped(self, det: Detection | None) -> bool:
        return det is not None and det.stripe_fraction >= self.options.detect.min_stripe_fraction

    def _update_orientation(
        self, det: Detection | None, pos: np.ndarray, vel: np.ndarray, dt: float
    ) -> None:
        sopt = self.options.stripes
        U = None
        if sopt.enabled and det is not None and det.roi is not None:
            U = self._stripe_vectors(det)
        self._orient.update(U, vel, dt, self.detector._origin - pos, sopt)

    def _stripe_vectors(self, det: Detection) -> np.ndarray:
        roi = det.roi

        inner = cv2.erode(roi.ball, self._kernel5)
        # Inside the silhouette S and V already passed: red is the hue test alone.
        opt = self.options.detect
        hue = cv2.extractChannel(roi.hsv, 0)
        not_red = cv2.inRange(hue, opt.red_hue_low_max + 1, opt.red_hue_high_min - 1)
        red = cv2.bitwise_and(inner, cv2.bitwise_not(not_red))
        if opt.red_sat_min > opt.blue_sat_min or opt.red_val_min > opt.blue_val_min:
            red = cv2.bitwise_and(red, roi.red)  # stricter red thresholds than the shell's
        return stripe_vectors_in(
            red, (roi.x0, roi.y0), self.camera, det.center, self.ball.radius, self.options.stripes
        )
