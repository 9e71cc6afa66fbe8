"""The one camera of the in-process arena (mission_arena.py): who gets which pose, frame by frame.

Every ``1 / rate`` s the camera captures the true state of every ball (`TrueBall`); a
`PoseSource` (the identity hook, made by the `ArenaSpec.identify` spec) turns that frame into
the pose each robot is given (`Sighting`; a robot it gives none is absent). Two sources:

- `NoiseModelIdentities` -> `NoiseModelSource`: every robot its own true centre plus the
  camera model's noise (CameraSpec.pos_noise per axis, robot ``seed + 1000``'s generator: the
  figures of the one-robot missions); identities from the truth, never wrong;
- `TrackerIdentities` -> `TrackerSource`: the arena graph's camera path without ROS: glory_sim's
  `OverheadRenderer.render_balls` draws every ball in one real-size image, each in its robot's
  appearance (glory_vision config/arena_balls.yaml), with image noise and blur; glory_vision's
  `ArenaTracker` (the core arena_tracker_node.py wraps) finds every ball and gives each to its
  robot or to none. A robot TRACKING or COASTING gets the tracked centre with the tracker's
  confidence (as /robotK/glory/pose with its TrackerStatus); a LOST one gets none.

`ArenaCamera` holds the frames in flight (``latency_frames`` frames, as the graph's one frame)
and the camera-lost blackout (no frame is captured, those in flight are lost), and scores every
frame against the truth of its capture (`IdentityScore`): per robot the frames without a pose
(unidentified), the COASTING ones, the **swaps** (a pose given to robot i nearest the true
centre of robot j != i) and the largest distance of a robot's pose from its own true centre.
`CameraFigures` is the frozen result. Orientation as in the graph: `TrackerSource` gives each
robot its stripe orientation when resolved (the arena tracker's, its symmetry resolved by the
planner's model: `ArenaCamera.tick`'s ``priors``, every ``PRIOR_FRAMES`` frames as the
one-robot mission's tracker prior); `NoiseModelSource` gives positions only. Units: m, s; CPU
in s (``time.thread_time``).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
import math
import time
from typing import Protocol

import numpy as np

from .mission_parts import CameraSpec


@dataclass(frozen=True)
class TrueBall:
    """One ball at a capture: its robot, true centre (m, map) and rotation (3x3, body -> map)."""

    robot: str
    x: float
    y: float
    rotation: np.ndarray = field(repr=False)


@dataclass(frozen=True)
class Sighting:
    """The pose a frame gives one robot: centre (m), confidence 0..1 (the TrackerStatus's),
    ``measured``: found in this frame (False: COASTING, the tracker's prediction); its stripe
    orientation body -> map (w, x, y, z) when known and resolved, with its confidence 0..1."""

    x: float
    y: float
    confidence: float = 1.0
    measured: bool = True
    quat_wxyz: tuple[float, float, float, float] | None = None
    orientation_confidence: float = 0.0


class PoseSource(Protocol):
    """The identity hook: one frame's truth -> the pose given to each robot (absent: none)."""

    def frame(self, stamp: float, balls: Sequence[TrueBall]) -> dict[str, Sighting]: ...

    def give_prior(self, robot: str, rotation: np.ndarray) -> None:
        """Robot ``robot``'s model orientation (3x3, body -> map; its planner's), which
        resolves its stripes' symmetry: the `/robotK/glory/tracker/orientation_prior` of the
        graph. A source without orientations ignores it."""


class IdentitySpec(Protocol):
    """A frozen spec of a `PoseSource` (ArenaSpec.identify): ``make`` builds the source of one
    arena mission from its robots' names and seeds and its camera spec."""

    def make(
        self, names: Sequence[str], seeds: Sequence[int], camera: CameraSpec
    ) -> PoseSource: ...


class NoiseModelSource:
    """Every robot its true centre plus Gaussian noise (module docstring)."""

    def __init__(self, names: Sequence[str], seeds: Sequence[int], pos_noise: float) -> None:
        self.rngs = {n: np.random.default_rng(s + 1000) for n, s in zip(names, seeds, strict=True)}
        self.pos_noise = float(pos_noise)

    def frame(self, stamp: float, balls: Sequence[TrueBall]) -> dict[str, Sighting]:
        out = {}
        for b in balls:
            rng = self.rngs[b.robot]
            zx = b.x + rng.normal(0.0, self.pos_noise)
            zy = b.y + rng.normal(0.0, self.pos_noise)
            out[b.robot] = Sighting(float(zx), float(zy))
        return out

    def give_prior(self, robot: str, rotation: np.ndarray) -> None:
        """Positions only: nothing to resolve."""


@dataclass(frozen=True)
class NoiseModelIdentities:
    """The truth's identities with the camera model's noise (`NoiseModelSource`)."""

    def make(
        self, names: Sequence[str], seeds: Sequence[int], camera: CameraSpec
    ) -> NoiseModelSource:
        return NoiseModelSource(names, seeds, camera.pos_noise)


class TrackerSource:
    """Rendered frames through the arena tracker (module docstring). ``render_cpu`` and
    ``track_cpu``: this thread's CPU seconds in the renderer and in the tracker."""

    def __init__(self, names: Sequence[str], spec: TrackerIdentities) -> None:
        from glory_sim.render import OverheadRenderer, RenderOptions
        from glory_vision.arena_balls import load_arena_balls
        from glory_vision.arena_tracker import ArenaTracker, ArenaTrackerOptions
        from glory_vision.camera import load_camera

        camera = load_camera()
        arena = load_arena_balls().select(tuple(names))
        self.looks = {n: arena.appearance(n) for n in names}
        options = RenderOptions(
            noise_std=spec.image_noise, blur_ksize=spec.image_blur, seed=spec.seed
        )
        self.renderer = OverheadRenderer(camera, arena.appearances[0], options)
        self.tracker = ArenaTracker(camera, arena, ArenaTrackerOptions())
        self.index = {n: i for i, n in enumerate(arena.names)}
        self.radius = float(arena.appearances[0].radius)
        self.render_cpu = 0.0
        self.track_cpu = 0.0
        self.unidentified_frames = 0  # frames with a ball given to no robot

    def give_prior(self, robot: str, rotation: np.ndarray) -> None:
        """Robot ``robot``'s model orientation into the tracker (its symmetry's reference)."""
        self.tracker.set_orientation_prior(self.index[robot], rotation)

    def frame(self, stamp: float, balls: Sequence[TrueBall]) -> dict[str, Sighting]:
        from glory_common.rotations import matrix_to_quat_wxyz
        from glory_sim.render import SceneBall
        from glory_vision.tracker import TrackState

        t0 = time.thread_time()
        image = self.renderer.render_balls(
            [SceneBall((b.x, b.y, self.radius), b.rotation, self.looks[b.robot]) for b in balls]
        )
        t1 = time.thread_time()
        res = self.tracker.process(image, stamp)
        self.track_cpu += time.thread_time() - t1
        self.render_cpu += t1 - t0
        self.unidentified_frames += bool(res.unidentified)
        out = {}
        for track in res.robots:
            if track.position is None or track.state == TrackState.LOST:
                continue
            measured = track.state == TrackState.TRACKING
            x, y = float(track.position[0]), float(track.position[1])
            q, oc = None, 0.0
            if track.orientation is not None and track.orientation_resolved:
                q = tuple(float(v) for v in matrix_to_quat_wxyz(track.orientation))
                oc = float(track.orientation_confidence)
            out[track.name] = Sighting(x, y, float(track.confidence), measured, q, oc)
        return out


@dataclass(frozen=True)
class TrackerIdentities:
    """The arena graph's camera path in-process (`TrackerSource`): image noise (grey levels,
    std), blur kernel (px, odd, 0 = none) and the renderer's noise seed."""

    image_noise: float = 3.0
    image_blur: int = 3
    seed: int = 0

    def make(
        self, names: Sequence[str], seeds: Sequence[int], camera: CameraSpec
    ) -> TrackerSource:
        return TrackerSource(names, self)


@dataclass(frozen=True)
class RobotIdentity:
    """One robot's identity figures over a mission (module docstring): frames captured while
    the camera ran, frames it got no pose (unidentified), COASTING frames, swaps (frames its
    pose was nearest another robot's true centre) and the largest distance of its pose from
    its own true centre (m; 0 without a pose)."""

    robot: str
    frames: int
    unidentified: int
    coasting: int
    swaps: int
    error_max: float


@dataclass(frozen=True)
class CameraFigures:
    """The camera's figures of an arena mission: per robot (arena order), the frames with a
    swap, the tracker's frames with a ball given to no robot (0 for the noise model) and the
    CPU s of rendering and of tracking (0 for the noise model)."""

    robots: tuple[RobotIdentity, ...]
    frames: int
    swap_frames: int
    unidentified_ball_frames: int = 0
    render_cpu: float = 0.0
    track_cpu: float = 0.0

    @property
    def swaps(self) -> int:
        """Robot-frames whose pose was another robot's (the Proof's identity swaps)."""
        return sum(r.swaps for r in self.robots)

    @property
    def unidentified(self) -> int:
        """Robot-frames without a pose."""
        return sum(r.unidentified for r in self.robots)

    @property
    def error_max(self) -> float:
        return max((r.error_max for r in self.robots), default=0.0)


class IdentityScore:
    """Frame by frame, each robot's pose against the truth of the capture (module docstring)."""

    def __init__(self, names: Sequence[str]) -> None:
        self.names = tuple(names)
        self.frames = 0
        self.swap_frames = 0
        self.unidentified = dict.fromkeys(self.names, 0)
        self.coasting = dict.fromkeys(self.names, 0)
        self.swaps = dict.fromkeys(self.names, 0)
        self.error_max = dict.fromkeys(self.names, 0.0)

    def score(self, balls: Sequence[TrueBall], given: dict[str, Sighting]) -> int:
        """Count one frame; return its swaps (robots given another robot's ball)."""
        self.frames += 1
        truth = np.array([(b.x, b.y) for b in balls])
        order = [b.robot for b in balls]
        swaps = 0
        for name in self.names:
            s = given.get(name)
            if s is None:
                self.unidentified[name] += 1
                continue
            self.coasting[name] += not s.measured
            d = np.hypot(truth[:, 0] - s.x, truth[:, 1] - s.y)
            own = d[order.index(name)]
            self.error_max[name] = max(self.error_max[name], float(own))
            if order[int(np.argmin(d))] != name:
                self.swaps[name] += 1
                swaps += 1
        self.swap_frames += swaps > 0
        return swaps

    def figures(self, source: PoseSource) -> CameraFigures:
        robots = tuple(
            RobotIdentity(
                n,
                self.frames,
                self.unidentified[n],
                self.coasting[n],
                self.swaps[n],
                self.error_max[n],
            )
            for n in self.names
        )
        return CameraFigures(
            robots,
            self.frames,
            self.swap_frames,
            int(getattr(source, 'unidentified_frames', 0)),
            float(getattr(source, 'render_cpu', 0.0)),
            float(getattr(source, 'track_cpu', 0.0)),
        )


#: the delivery of one robot's pose: (robot, stamp s, sighting, now s)
Deliver = Callable[[str, float, Sighting | None, float], None]
#: every robot's model orientation now (3x3 body -> map, by robot): the sources' priors
Priors = Callable[[], Mapping[str, np.ndarray]]
#: frames between two priors (1 s at 30 Hz, as the one-robot mission's tracker prior)
PRIOR_FRAMES = 30


class ArenaCamera:
    """The arena's one camera: captures, frames in flight, blackout, score (module docstring)."""

    def __init__(self, spec: CameraSpec, source: PoseSource, names: Sequence[str]) -> None:
        if not (math.isfinite(spec.rate) and spec.rate > 0):
            raise ValueError(f'arena camera rate {spec.rate!r} Hz: must be > 0')
        self.source = source
        self.names = tuple(names)
        self.frame_dt = 1.0 / spec.rate
        self.latency = spec.latency_frames * self.frame_dt
        self.next_frame = 0.0
        self.blackout_until = -math.inf
        self.flight: deque[tuple[float, float, dict[str, Sighting]]] = deque()
        self.score = IdentityScore(names)
        self.captured = 0  # frames captured

    def blackout(self, t: float, seconds: float) -> None:
        """No frame is captured in [t, t + seconds); the frames in flight are lost."""
        self.blackout_until = t + seconds
        self.flight.clear()

    def tick(
        self,
        t: float,
        balls: Callable[[], Sequence[TrueBall]],
        deliver: Deliver,
        priors: Priors | None = None,
    ) -> None:
        """Capture a frame when one is due (``balls()``: the truth now; ``priors()``: each
        robot's model orientation, given to the source before the first frame and every
        ``PRIOR_FRAMES`` frames); deliver every frame whose latency has passed: each robot its
        sighting, or None (LOST)."""
        if t >= self.next_frame - 1e-9:
            self.next_frame += self.frame_dt
            if t >= self.blackout_until - 1e-9:
                if priors is not None and self.captured % PRIOR_FRAMES == 0:
                    for robot, rotation in priors().items():
                        self.source.give_prior(robot, rotation)
                self.captured += 1
                truth = balls()
                given = self.source.frame(t, truth)
                self.score.score(truth, given)
                self.flight.append((t + self.latency, t, given))
        while self.flight and self.flight[0][0] <= t + 1e-9:
            _, stamp, given = self.flight.popleft()
            for name in self.names:
                deliver(name, stamp, given.get(name), t)

    def figures(self) -> CameraFigures:
        return self.score.figures(self.source)
