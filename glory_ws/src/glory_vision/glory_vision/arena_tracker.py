"""Several balls in one frame (issue 26): every ball found, each given to its robot or to none.

Per frame (:meth:`ArenaTracker.process`):

1. **Detection**: each track's predicted box first, fitted with its robot's own linear edge
   score (:class:`~glory_vision.detect.BallDetector` of its ball), kept if in its gate, and
   the boxes of the last frame's unidentified balls (so that they are reported every
   frame). When every robot is served from these (step 3), that is all: the whole frame is
   searched only when a robot is missed or LOST, and every ``full_search_period`` frames
   for balls new in view. The full search is the one-ball detector's (coarse blobs, then
   the cone fit of each), skipping the blobs found, with a silhouette of every saturated hue
   (the shell and any stripe colour) closed at full resolution and the outline refined on
   the chroma (one linear score cannot be equal on the shell and on every stripe colour); a
   ball taken by a robot is then fitted again with that robot's score. A track whose gate
   holds no ball (its ball merged with a neighbour's silhouette) is fitted again with the
   balls found painted grey. Skipping the full search does not change which ball a robot
   gets: each has one the rules below allow it within its gate, another ball cannot be
   there too (two balls are 2R apart, wider than a TRACKING gate), so a ball the search
   adds could only be reported (up to ``full_search_period`` frames later).
2. **Appearance** of each detection (:func:`~glory_vision.arena_appearance.disc_appearance`):
   the hue of its disc's stripe pixels against each robot's stripe hue: IDENTIFIED,
   AMBIGUOUS (with its candidate robots), FOREIGN or STRIPELESS (never pixel by pixel).
   Not looked at for a robot's own ball kept by continuity (:meth:`ArenaTracker._look`:
   fitted in its box, in its gate alone, the robot TRACKING and identified by its stripes
   fewer than ``appearance_period`` frames ago).
3. **Assignment**: per robot a constant-velocity Kalman filter (the one-ball tracker's) and
   its innovation gate. An IDENTIFIED detection may go to its robot only (in its gate, else
   the robot's track restarts there: re-identified by appearance); an AMBIGUOUS one only to
   a candidate robot whose gate holds it, and only when exactly one robot's gate does;
   FOREIGN and STRIPELESS ones to none. The assignment is global (an exhaustive search over
   the allowed pairs, <= 4 robots): most robots served, then the least total cost; two
   detections never go to one robot, nor one to two. What no robot takes is reported in
   :attr:`ArenaResult.unidentified`, never given.
4. **States** per robot as the one-ball tracker's: TRACKING (measured), COASTING (at most
   ``max_coast_frames`` without), LOST.
5. **Orientation** per robot from its own stripes (the silhouette's pixels of its stripe
   colour's HSV hue, within ``stripe_hue_window_deg``), by the one-ball tracker's fit and rules
   (:class:`~glory_vision.orientation_track.OrientationTrack`): its planner's prior
   (:meth:`ArenaTracker.set_orientation_prior`) resolves the stripes' symmetry; forgotten when
   the robot is LOST or its track restarts on a re-identified ball.

Units: m, m/s, s, degrees for hues. No ROS imports. Over 500 lines because the assignment,
the tracks and their orientation are one decision (each rule above refers to the others'
outcome) and their types are its result; the detection itself is :mod:`glory_vision.detect`'s,
the appearance :mod:`glory_vision.arena_appearance`'s.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Any

import cv2
from glory_common.params import setting, validate_fields
from glory_common.rotations import matrix_yaw
import numpy as np

from .arena_appearance import (
    AppearanceVerdict,
    DiscAppearance,
    disc_appearance,
    unidentified_reason,
)
from .arena_balls import ArenaBalls, hue_deg
from .detect import BallDetector, Detection, DetectOptions
from .orientation import stripe_vectors_in
from .orientation_track import OrientationTrack
from .tracker import ConstantVelocityKalman, TrackerOptions, TrackState

__all__ = [
    'ArenaResult',
    'ArenaTracker',
    'ArenaTrackerOptions',
    'RobotTrack',
    'UnidentifiedBall',
]

_KERNEL5 = np.ones((5, 5), np.uint8)

# px: the silhouette closed at full resolution (a yellow stripe's edges, blended with the blue
# shell, are nearly grey and would cut it); 4 px gaps bridged, two balls 5 cm apart are 9 px+
CLOSE_PX = 5
_BIG = 1e6  # cost of restarting a robot's track on a detection outside its gate
_NEVER = 1 << 30  # frames since a robot's stripes identified it: never (no continuity)


@dataclass(frozen=True)
class ArenaTrackerOptions:
    """Options of :class:`ArenaTracker`: the one-ball tracker's (filter, gate, states,
    detection) and those of the appearance."""

    tracker: TrackerOptions = field(
        default_factory=lambda: TrackerOptions(
            detect=DetectOptions(blue_hue=(0, 179), max_candidates=12)
        )
    )
    min_stripe_pixels: int = setting(
        25, 'fewer stripe pixels in a disc leave its robot to motion (AMBIGUOUS)', min=1
    )
    stripeless_share: float = setting(
        0.002,
        'a disc whose stripe pixels are fewer than this share of its pixels has no stripes '
        '(STRIPELESS: a blue decoy, never given to a robot)',
        min=0.0,
        max=1.0,
    )
    max_hue_error_deg: float = setting(
        30.0,
        "a disc's stripe hue within this of one robot's can be that robot's",
        unit='deg',
        min=0.0,
        max=180.0,
    )
    min_hue_margin_deg: float = setting(
        12.0,
        'IDENTIFIED: the second nearest robot hue at least this much further than the nearest',
        unit='deg',
        min=0.0,
    )
    ambiguous_hue_deg: float = setting(
        45.0,
        "AMBIGUOUS: the robots whose stripe hue is within this of the disc's are its "
        'candidates; none: FOREIGN',
        unit='deg',
        min=0.0,
        max=180.0,
    )
    stripe_min_chroma: float = setting(
        25.0, 'a stripe pixel is at least this far from grey', unit='grey levels', min=0.0
    )
    shell_hue_gap_deg: float = setting(
        40.0, "a stripe pixel's hue is at least this far from the shell's", unit='deg', min=0.0
    )
    disc_inset_px: float = setting(
        3.0, "the disc's pixels are this far inside the silhouette", unit='px', min=0.0
    )
    stripe_hue_window_deg: float = setting(
        24.0,
        "the robot's stripe orientation is fitted to the silhouette's pixels (2 px inside) "
        "whose HSV hue is within this of its stripe colour's",
        unit='deg',
        min=2.0,
        max=90.0,
    )
    appearance_period: int = setting(
        5,
        'a robot TRACKING whose ball is found in its own predicted box, in its gate and in no '
        "other robot's, away from the image's border, keeps it by continuity without its "
        'stripes being looked at, for this many frames since they last identified it (two '
        "balls' centres are 2R = 0.58 m apart, a TRACKING gate 6 cm); 1 = every frame",
        unit='frames',
        min=1,
        max=100,
    )
    full_search_period: int = setting(
        10,
        'while every robot is found in its predicted box, the whole frame is searched (for '
        'balls new in view: decoys, unknown robots) every this many frames; a robot missed '
        'or LOST: every frame; 1 = every frame',
        unit='frames',
        min=1,
        max=1000,
    )

    def __post_init__(self) -> None:
        validate_fields(self)


@dataclass(frozen=True)
class RobotTrack:
    """One robot after a frame.

    Attributes:
        name: 'robot1' ...; state: TRACKING / COASTING / LOST.
        position: (3,) centre in map (z = R), m; None when LOST. velocity: (2,) m/s or None.
        confidence: 0..1 (the detection's shape confidence, halved when motion alone
            identified it; halves per coasting frame; 0 when LOST).
        identified_by: 'appearance', 'motion', 'continuity' (its ball kept in its gate, the
            stripes not looked at this frame: ``appearance_period``) or '' (no detection).
        detection: this frame's detection or None; appearance: its DiscAppearance, None
            when none or not looked at (continuity).
        orientation: (3, 3) rotation body -> map from its stripes (the one-ball tracker's
            fit, :class:`~glory_vision.orientation_track.OrientationTrack`), None when not
            known; orientation_confidence: 0..1; orientation_resolved: the stripes' 8-fold
            symmetry resolved (by the planner's prior, then by continuity).
    """

    name: str
    state: TrackState
    position: np.ndarray | None
    velocity: np.ndarray | None
    confidence: float
    identified_by: str = ''
    detection: Detection | None = field(default=None, repr=False)
    appearance: DiscAppearance | None = None
    orientation: np.ndarray | None = field(default=None, repr=False)
    orientation_confidence: float = 0.0
    orientation_resolved: bool = False

    @property
    def yaw(self) -> float | None:
        """The yaw of :attr:`orientation`, rad (None when not known)."""
        return matrix_yaw(self.orientation) if self.orientation is not None else None


@dataclass(frozen=True)
class UnidentifiedBall:
    """A ball found that no robot took: its centre (3,) m, why, and its appearance."""

    center: np.ndarray
    reason: str
    appearance: DiscAppearance
    detection: Detection | None = field(default=None, repr=False)


@dataclass(frozen=True)
class ArenaResult:
    """One frame: every robot (in the arena's order) and the balls given to none."""

    stamp: float
    robots: tuple[RobotTrack, ...]
    unidentified: tuple[UnidentifiedBall, ...]
    text: str = ''

    def robot(self, name: str) -> RobotTrack:
        """The track of robot ``name`` ('robot2')."""
        for r in self.robots:
            if r.name == name:
                return r
        raise ValueError(
            f'{name!r}: no such robot; the robots are {[r.name for r in self.robots]}'
        )


class _Track:
    """One robot's filter and state between frames."""

    def __init__(self, opt: TrackerOptions, ball: Any) -> None:
        self.kf = ConstantVelocityKalman(opt.meas_sigma, opt.accel_sigma)
        self.orient = OrientationTrack(ball)  # the robot's stripes
        self.state = TrackState.LOST
        self.misses = 0
        self.confidence = 0.0
        self.unchecked = _NEVER  # frames since its stripes last identified its ball
        self._gate = (0.0, 0.0, 0.0, 0.0, 0.0)  # x, y and the inverse innovation covariance

    def predict(self, dt: float) -> None:
        """The filter's prediction ``dt`` s on, and its gate for this frame's detections."""
        self.kf.predict(dt)
        S = self.kf.P[:2, :2] + self.kf.r * np.eye(2)
        (a, b), (_, c) = np.linalg.inv(S)
        self._gate = (float(self.kf.x[0]), float(self.kf.x[1]), float(a), float(b), float(c))

    def gate(self, det: Detection, opt: TrackerOptions) -> tuple[bool, float]:
        """(in the gate, squared Mahalanobis distance) of ``det`` (the filter's innovation
        gate; the inverse taken in :meth:`predict`)."""
        x, y, a, b, c = self._gate
        dx, dy = float(det.center[0]) - x, float(det.center[1]) - y
        d2 = a * dx * dx + 2.0 * b * dx * dy + c * dy * dy
        return d2 <= opt.gate_chi2 or math.hypot(dx, dy) <= opt.gate_floor, d2


@dataclass
class _Found:
    """A frame's detections so far: each with the image it was fitted in and the robot whose
    edge score fitted it (None: the chroma's)."""

    dets: list[Detection] = field(default_factory=list)
    images: list[np.ndarray] = field(default_factory=list)
    owners: list[int | None] = field(default_factory=list)

    def add(self, det: Detection | None, image: np.ndarray, owner: int | None) -> bool:
        """Keep ``det`` if it is not one found already (no centre within 5 cm)."""
        if det is None or not _new(det, self.dets):
            return False
        self.dets.append(det)
        self.images.append(image)
        self.owners.append(owner)
        return True


class ArenaTracker:
    """Tracks every robot of an arena in the frames of one camera (module docstring).

    Args:
        camera: ``glory_vision.camera.CameraModel``.
        arena: the robots' appearances (``glory_vision.arena_balls.load_arena_balls()``,
            ``.first(n)`` for n robots).
        options: :class:`ArenaTrackerOptions`.
    """

    def __init__(
        self, camera: Any, arena: ArenaBalls, options: ArenaTrackerOptions | None = None
    ) -> None:
        self.camera = camera
        self.arena = arena
        self.options = options or ArenaTrackerOptions()
        ball = arena.appearances[0]
        self.radius = float(ball.radius)
        dopt = self.options.tracker.detect
        # the stripes are told by their hue (disc_appearance), not the red stripe check
        self.detector = BallDetector(
            camera, ball, dopt, chroma_edges=True, close_px=CLOSE_PX, stripe_check=False
        )
        # each robot's own linear edge score (equal on its shell and its stripes: no dip where
        # a stripe meets the limb, which the chroma has) for the final fit of its ball
        self._robot_detectors = [
            BallDetector(camera, a, dopt, close_px=CLOSE_PX, stripe_check=False)
            for a in arena.appearances
        ]
        self._stripe_hues = np.array([float(hue_deg(a.stripe_bgr)) for a in arena.appearances])
        self._stripe_hsv_hues = [  # OpenCV's HSV hue (0..179) of each robot's stripe colour
            int(cv2.cvtColor(np.uint8([[a.stripe_bgr]]), cv2.COLOR_BGR2HSV)[0, 0, 0])
            for a in arena.appearances
        ]
        self._shell_hue = float(hue_deg(ball.shell_bgr))
        self._tracks = [_Track(self.options.tracker, a) for a in arena.appearances]
        self._focal = float(math.sqrt(camera.K[0, 0] * camera.K[1, 1]))
        self._origin = np.asarray(camera.position, dtype=float).reshape(3)  # m, map
        self._stamp: float | None = None
        self._strays: list[np.ndarray] = []  # centres of the last frame's unidentified balls
        self._since_full = 0  # frames since the last full search
        self.full_searches = 0  # frames searched in full since start
        self.looks = 0  # detections whose stripes were looked at since start
        self.continued = 0  # robot-frames kept by continuity (stripes not looked at)

    def reset(self) -> None:
        """Forget every track."""
        for t in self._tracks:
            t.state, t.misses, t.confidence = TrackState.LOST, 0, 0.0
            t.unchecked = _NEVER
            t.orient.forget()
        self._stamp = None
        self._strays = []

    def set_orientation_prior(self, robot: int, rotation: Any) -> None:
        """Give robot ``robot``'s (0-based) orientation from outside (its planner's model),
        body -> map: its next stripe fit is snapped to the symmetric solution nearest it.
        ValueError when not a finite rotation matrix; IndexError for no such robot."""
        self._tracks[robot].orient.set_prior(rotation)

    def appearance_of(self, frame: np.ndarray, det: Detection) -> DiscAppearance:
        """The stripes of detection ``det``'s disc in ``frame``."""
        self.looks += 1
        out = self.camera.sphere_outline(det.center, self.radius, n=48)
        return disc_appearance(frame, out, self._stripe_hues, self._shell_hue, self.options)

    def process(self, frame: np.ndarray, stamp: float) -> ArenaResult:
        """Process one BGR frame taken at ``stamp`` (s). Raises ImageFrameError on a bad frame."""
        frame = self.detector.check_frame(frame)
        topt = self.options.tracker
        stamp = float(stamp)
        text = ''
        if self._stamp is not None:
            dt = stamp - self._stamp
            if not (0.0 <= dt <= topt.max_dt):
                text = f'tracks restarted: {dt:.3f} s since the last frame'
                self.reset()
        dt = 0.0 if self._stamp is None else stamp - self._stamp
        for t in self._tracks:
            if t.state != TrackState.LOST:
                t.predict(dt)
        found = self._search_boxes(frame)
        looks = [self._look(frame, found, j) for j in range(len(found.dets))]
        chosen = _assign(len(self._tracks), self._allowed(found, looks))
        self._since_full += 1
        if len(chosen) < len(self._tracks) or self._since_full >= self.options.full_search_period:
            n_boxes = len(found.dets)
            self._search_frame(frame, found)
            looks += [self.appearance_of(frame, d) for d in found.dets[n_boxes:]]
            chosen = _assign(len(self._tracks), self._allowed(found, looks))
            self._since_full = 0
            self.full_searches += 1
        dets, images, owners = found.dets, found.images, found.owners
        robots = []
        taken: dict[int, str] = {}
        for i, t in enumerate(self._tracks):
            j, how = chosen.get(i, (None, ''))
            det = None
            if j is not None:
                det = dets[j] if owners[j] == i else self._refit(images[j], i, dets[j])
            if det is not None:
                taken[j] = how
                restart = t.state == TrackState.LOST or how == 'restart'
                if restart:
                    t.kf.init(det.center, topt.init_vel_sigma)
                    t.orient.forget()  # a ball (re-)identified: its orientation from scratch
                else:
                    t.kf.update(det.center)
                t.state, t.misses = TrackState.TRACKING, 0
                t.confidence = det.shape_confidence * (0.5 if how == 'motion' else 1.0)
                t.unchecked = 0 if how in ('appearance', 'restart') else t.unchecked + 1
                self.continued += how == 'continuity'
            elif t.state != TrackState.LOST:
                t.misses += 1
                t.unchecked += 1
                if t.misses > topt.max_coast_frames:
                    t.state, t.confidence = TrackState.LOST, 0.0
                else:
                    t.state, t.confidence = TrackState.COASTING, t.confidence * 0.5
            look = looks[j] if j is not None else None
            if t.state == TrackState.LOST:
                t.unchecked = _NEVER
                t.orient.forget()
            else:
                self._update_orientation(i, t, det, dt)
            robots.append(self._robot_track(i, t, det, look, how))
        for j, d in enumerate(dets):  # a ball kept by continuity that its robot did not take
            if j not in taken and looks[j] is None:
                looks[j] = self.appearance_of(frame, d)
        unidentified = tuple(
            UnidentifiedBall(d.center.copy(), unidentified_reason(looks[j]), looks[j], d)
            for j, d in enumerate(dets)
            if j not in taken
        )
        self._strays = [u.center for u in unidentified]
        self._stamp = stamp
        return ArenaResult(stamp, tuple(robots), unidentified, text)

    def _look(self, frame: np.ndarray, found: _Found, j: int) -> DiscAppearance | None:
        """The appearance of ``found``'s detection ``j``; None (not looked at: its robot keeps
        it by continuity) when it was fitted in the box of a robot TRACKING in the last frame,
        whose stripes identified it fewer than ``appearance_period`` frames ago, and it lies
        in no other robot's gate and is not cut by the image's border. Another ball cannot be
        in that gate: two centres are at least 2R = 0.58 m apart and a TRACKING gate's radius
        is 6 cm at steady state (14 cm on the frame after a track starts; ``gate_chi2`` 16),
        so the robot's own ball would have to be 0.44 m or more from where it was predicted
        one frame on (13 m/s at 30 Hz). What continuity cannot see, a ball swapped for a
        look-alike in its place between two frames, lasts ``appearance_period`` - 1 frames
        at most (test_continuity_...). A ball given by continuity keeps its confidence."""
        det, i = found.dets[j], found.owners[j]
        if i is None or det.touches_border:
            return self.appearance_of(frame, det)
        t = self._tracks[i]
        if t.state != TrackState.TRACKING or t.unchecked + 1 >= self.options.appearance_period:
            return self.appearance_of(frame, det)
        topt = self.options.tracker
        for k, other in enumerate(self._tracks):
            if k != i and other.state != TrackState.LOST and other.gate(det, topt)[0]:
                return self.appearance_of(frame, det)
        return None

    def _search_boxes(self, frame: np.ndarray) -> _Found:
        """The balls near where they were: each track's predicted box fitted with its robot's
        own score (kept if in the track's gate), then the boxes of the last frame's
        unidentified balls (so that they are reported every frame) with the chroma."""
        topt = self.options.tracker
        found = _Found()
        for i, t in enumerate(self._tracks):
            if t.state == TrackState.LOST:
                continue
            box = self._track_box(t)
            if box[2] <= box[0] or box[3] <= box[1]:
                continue
            det = self._robot_detectors[i].fit_box(frame, box)
            if det is not None and t.gate(det, topt)[0]:
                found.add(det, frame, i)
        for centre in self._strays:
            box = self.detector.predicted_box(centre, 2.0 * topt.roi_margin_px)
            if box[2] > box[0] and box[3] > box[1]:
                found.add(self.detector.fit_box(frame, box), frame, None)
        return found

    def _search_frame(self, frame: np.ndarray, found: _Found) -> None:
        """Every other ball of the frame into ``found``: the full search, skipping the blobs
        already found; then, when a track's gate still holds none (its ball merged with a
        neighbour's silhouette: the full search finds one ball of a merged blob), the found
        balls are painted over with grey and the ball is fitted again in the track's
        predicted box (the cut outline is fitted as an occluded ball's)."""
        topt = self.options.tracker
        for box in self.detector.candidates(frame):
            u, v = 0.5 * (box[0] + box[2]), 0.5 * (box[1] + box[3])
            if any(d.box[0] <= u < d.box[2] and d.box[1] <= v < d.box[3] for d in found.dets):
                continue  # a ball found in its box
            found.add(self.detector.fit_box(frame, box), frame, None)
        missing = [
            t
            for t in self._tracks
            if t.state != TrackState.LOST and not any(t.gate(d, topt)[0] for d in found.dets)
        ]
        if not (missing and found.dets):
            return
        erased = frame.copy()
        for d in found.dets:
            out = self.camera.sphere_outline(d.center, self.radius, n=48)
            if np.all(np.isfinite(out)):
                c = out.mean(axis=0)
                grown = c + (out - c) * (1.0 + 3.0 / max(d.radius_px, 1.0))
                cv2.fillPoly(erased, [np.round(grown).astype(np.int32)], (128, 128, 128))
        for t in missing:
            pred = np.array([t.kf.x[0], t.kf.x[1], self.radius])
            box = self.detector.predicted_box(pred, topt.roi_margin_px)
            if box[2] > box[0] and box[3] > box[1]:
                found.add(self.detector.fit_box(erased, box), erased, None)

    def _track_box(self, t: _Track) -> tuple[int, int, int, int]:
        """The pixel box of a track's predicted silhouette grown by the ROI margin and three
        predicted standard deviations (as the one-ball tracker's after a miss)."""
        pred = np.array([t.kf.x[0], t.kf.x[1], self.radius])
        P = t.kf.P
        a, b, c = float(P[0, 0]), float(P[0, 1]), float(P[1, 1])
        lam = 0.5 * (a + c) + math.hypot(0.5 * (a - c), b)  # the larger eigenvalue
        L = float(np.linalg.norm(pred - self.camera.position))
        sig_px = 3.0 * math.sqrt(max(lam, 0.0)) * self._focal / max(L, 1e-3)
        return self.detector.predicted_box(
            pred, self.options.tracker.roi_margin_px + min(sig_px, 200.0)
        )

    def _refit(self, frame: np.ndarray, i: int, det: Detection) -> Detection:
        """``det`` fitted again with robot ``i``'s own edge score (its box grown by the ROI
        margin); ``det`` itself if that fit fails or lands more than 2 cm away."""
        m = int(self.options.tracker.detect.roi_margin_px) + 2
        x0, y0, x1, y1 = det.box
        box = (max(0, x0 - m), max(0, y0 - m), x1 + m, y1 + m)
        box = (box[0], box[1], min(self.detector.width, box[2]), min(self.detector.height, box[3]))
        again = self._robot_detectors[i].fit_box(frame, box)
        if again is None or float(np.linalg.norm(again.center - det.center)) > 0.02:
            return det
        return again

    def _update_orientation(self, i: int, t: _Track, det: Detection | None, dt: float) -> None:
        """Robot ``i``'s stripe orientation this frame: fitted to its stripe pixels
        (:meth:`_stripe_vectors`), carried with its rolling without a detection (the one-ball
        tracker's rules, :class:`OrientationTrack`)."""
        sopt = self.options.tracker.stripes
        pos = np.array([t.kf.x[0], t.kf.x[1], self.radius])
        vectors = None
        if sopt.enabled and det is not None and det.roi is not None:
            vectors = self._stripe_vectors(i, det)
        t.orient.update(vectors, t.kf.velocity, dt, self._origin - pos, sopt)

    def _stripe_vectors(self, i: int, det: Detection) -> np.ndarray:
        """Unit vectors (N, 3) from the centre to robot ``i``'s stripe points: the
        silhouette's pixels 2 px inside (its edge mixes with the floor) whose HSV hue is
        within ``stripe_hue_window_deg`` of the robot's stripe colour (the one-ball tracker's
        red test, per robot; HSV so that the shaded side's dark stripe pixels count), at most
        ``stripes.max_points`` (evenly subsampled)."""
        roi = det.roi
        sopt = self.options.tracker.stripes
        inner = cv2.erode(roi.ball, _KERNEL5)
        hue = cv2.extractChannel(roi.hsv, 0)
        h0, w = self._stripe_hsv_hues[i], self.options.stripe_hue_window_deg / 2.0  # cv: deg/2
        lo, hi = h0 - w, h0 + w
        near = cv2.inRange(hue, max(lo, 0.0), min(hi, 179.0))
        if lo < 0.0:  # the hue wraps at red
            near = cv2.bitwise_or(near, cv2.inRange(hue, 180.0 + lo, 179.0))
        if hi > 179.0:
            near = cv2.bitwise_or(near, cv2.inRange(hue, 0.0, hi - 180.0))
        stripes = cv2.bitwise_and(inner, near)
        return stripe_vectors_in(
            stripes, (roi.x0, roi.y0), self.camera, det.center, self.radius, sopt
        )

    def _robot_track(
        self, i: int, t: _Track, det: Detection | None, look: DiscAppearance | None, how: str
    ) -> RobotTrack:
        name = self.arena.names[i]
        if t.state == TrackState.LOST:
            return RobotTrack(name, TrackState.LOST, None, None, 0.0)
        pos = np.array([t.kf.x[0], t.kf.x[1], self.radius])
        by = '' if det is None else _IDENTIFIED_BY.get(how, 'appearance')
        o = t.orient
        return RobotTrack(
            name,
            t.state,
            pos,
            t.kf.velocity,
            float(t.confidence),
            by,
            det,
            look,
            o.orientation,
            float(o.confidence),
            o.is_resolved,
        )

    def _allowed(
        self, found: _Found, looks: list[DiscAppearance | None]
    ) -> dict[int, list[tuple[int, float, str]]]:
        """Per robot the detections it may take: (detection index, cost, how); a detection
        not looked at (None, :meth:`_look`) only to the robot whose box it was fitted in."""
        topt = self.options.tracker
        pairs: dict[int, list[tuple[int, float, str]]] = {i: [] for i in range(len(self._tracks))}
        for j, (det, look) in enumerate(zip(found.dets, looks, strict=True)):
            if look is None:
                i = found.owners[j]
                pairs[i].append((j, self._tracks[i].gate(det, topt)[1], 'continuity'))
                continue
            gates = {}
            for i, t in enumerate(self._tracks):
                if t.state != TrackState.LOST:
                    ok, d2 = t.gate(det, topt)
                    if ok:
                        gates[i] = d2
            if look.verdict == AppearanceVerdict.IDENTIFIED:
                i = look.robot
                if i in gates:
                    pairs[i].append((j, gates[i], 'appearance'))
                else:  # LOST, or far from its track: the appearance re-identifies it
                    pairs[i].append((j, _BIG, 'restart'))
            elif look.verdict == AppearanceVerdict.AMBIGUOUS and len(gates) == 1:
                ((i, d2),) = gates.items()
                if i in look.candidates:
                    pairs[i].append((j, d2, 'motion'))
        return pairs


#: How a robot took its detection -> RobotTrack.identified_by.
_IDENTIFIED_BY = {'motion': 'motion', 'continuity': 'continuity'}


def _new(det: Detection, dets: list[Detection]) -> bool:
    """``det`` is not one of ``dets`` (no centre within 5 cm)."""
    return all(float(np.linalg.norm(det.center - d.center)) > 0.05 for d in dets)


def _assign(
    n_robots: int, pairs: dict[int, list[tuple[int, float, str]]]
) -> dict[int, tuple[int, str]]:
    """Robot -> (detection, how): the most robots served, then the least total cost; each
    detection to one robot at most (exhaustive over the allowed pairs)."""
    best: tuple[int, float, dict[int, tuple[int, str]]] = (0, 0.0, {})

    def search(i: int, used: frozenset, served: int, cost: float, acc: dict) -> None:
        nonlocal best
        if i == n_robots:
            if served > best[0] or (served == best[0] and cost < best[1]):
                best = (served, cost, dict(acc))
            return
        search(i + 1, used, served, cost, acc)
        for j, c, how in pairs.get(i, []):
            if j not in used:
                acc[i] = (j, how)
                search(i + 1, used | {j}, served + 1, cost + c, acc)
                del acc[i]

    search(0, frozenset(), 0, 0.0, {})
    return best[2]
