"""The arena's one camera in-process (mission_arena_camera): the tracker-fed path of
bench/eval_arena.py runs and its identity counter counts (issue 26 Proof: swaps 0,
unidentified frames counted), and a wrong assignment is counted as a swap."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
import math

from glory_common.rotations import rolling_rotation
from glory_planner.mission_arena import (
    ArenaRobotSpec,
    ArenaSpec,
    CameraLost,
    run_arena,
)
from glory_planner.mission_arena_camera import (
    ArenaCamera,
    IdentityScore,
    IdentitySpec,
    NoiseModelIdentities,
    PoseSource,
    Sighting,
    TrackerIdentities,
    TrueBall,
)
from glory_planner.mission_parts import CameraSpec
from glory_testing.arena_runs import NEAR_GAP, crossing_paths
import numpy as np
import pytest

NAMES = ('robot1', 'robot2')


class SwapOnceSource:
    """A test double of the identity hook: ``inner``'s poses, but at frame ``at`` (0-based)
    robot1 gets robot2's and robot2 robot1's."""

    def __init__(self, inner: PoseSource, at: int) -> None:
        self.inner = inner
        self.at = at
        self.count = 0

    def frame(self, stamp: float, balls: Sequence[TrueBall]) -> dict[str, Sighting]:
        given = self.inner.frame(stamp, balls)
        if self.count == self.at and 'robot1' in given and 'robot2' in given:
            given = {**given, 'robot1': given['robot2'], 'robot2': given['robot1']}
        self.count += 1
        return given

    def give_prior(self, robot: str, rotation) -> None:
        self.inner.give_prior(robot, rotation)


@dataclass(frozen=True)
class SwapOnce:
    """An IdentitySpec: ``inner``'s source, robot1 and robot2 swapped at frame ``at``."""

    inner: IdentitySpec = field(default_factory=TrackerIdentities)
    at: int = 30

    def make(self, names, seeds, camera) -> SwapOnceSource:
        return SwapOnceSource(self.inner.make(names, seeds, camera), self.at)


def _scripted_pass(seed: int, n_frames: int = 60):
    """Two balls on crossing straight paths 2R + 5 cm apart at the middle frame, rolling
    without slip: the truth per frame (TrueBall lists)."""
    c = crossing_paths(seed, n_frames=n_frames, n_balls=2)
    rots = [np.eye(3), np.eye(3)]
    frames = []
    for f in range(n_frames):
        if f > 0:
            rots = [rolling_rotation(c[f, k] - c[f - 1, k], 0.29) @ rots[k] for k in range(2)]
        frames.append([TrueBall(NAMES[k], *c[f, k], rots[k]) for k in range(2)])
    return c, frames


def _drive(source: PoseSource, truth: list[list[TrueBall]], priors: bool = False):
    """The camera over scripted frames, one tick per frame (30 Hz): every delivery; with
    ``priors`` each robot's true rotation as its planner's model (the tracker's prior)."""
    cam = ArenaCamera(CameraSpec(), source, NAMES)
    got: list[tuple[str, float, Sighting | None, float]] = []
    for f, balls in enumerate(truth):
        model = (lambda b=balls: {x.robot: x.rotation for x in b}) if priors else None
        cam.tick(f / 30.0, lambda b=balls: b, lambda *a: got.append(a), model)
    return cam, got


def test_identity_score_counts_each_kind_against_the_truth():
    """The counter can fail: a pose nearest the other ball is a swap, a missing pose an
    unidentified frame, a prediction a coasting one; errors from the robot's own centre."""
    score = IdentityScore(NAMES)
    balls = [TrueBall('robot1', 0.0, 0.0, np.eye(3)), TrueBall('robot2', 0.7, 0.0, np.eye(3))]
    assert (
        score.score(balls, {'robot1': Sighting(0.001, 0.0), 'robot2': Sighting(0.7, 0.002)}) == 0
    )
    assert score.score(balls, {'robot1': Sighting(0.69, 0.0), 'robot2': Sighting(0.7, 0.0)}) == 1
    assert score.score(balls, {'robot2': Sighting(0.7, 0.0, 0.5, measured=False)}) == 0
    f = score.figures(NoiseModelIdentities().make(NAMES, (0, 1), CameraSpec()))
    r1, r2 = f.robots
    assert (f.frames, f.swap_frames, f.swaps, f.unidentified) == (3, 1, 1, 1)
    assert (r1.swaps, r1.unidentified, r1.coasting) == (1, 1, 0)
    assert (r2.swaps, r2.unidentified, r2.coasting) == (0, 0, 1)
    assert r1.error_max == pytest.approx(0.69) and r2.error_max == pytest.approx(0.002)


@pytest.mark.slow
@pytest.mark.parametrize('seed', [0, 1])
def test_tracker_on_a_scripted_near_pass_no_swap_one_frame_late(seed):
    """Two balls passing 2R + 5 cm apart, rendered with noise through the arena tracker:
    0 swaps, every frame identified, each pose within 3 mm of its ball, delivered one frame
    after its capture."""
    c, truth = _scripted_pass(seed)
    d = np.linalg.norm(c[:, 0] - c[:, 1], axis=1)
    assert abs(d.min() - NEAR_GAP) < 1e-3
    cam, got = _drive(TrackerIdentities(3.0, 3, seed).make(NAMES, (0, 1), CameraSpec()), truth)
    f = cam.figures()
    print(f)
    assert f.frames == 60 and f.swaps == 0 and f.unidentified == 0
    assert 0 < f.error_max < 0.003
    assert f.render_cpu > 0 and f.track_cpu > 0
    assert len(got) == 2 * 59  # the last frame still in flight
    for robot, stamp, seen, now in got:
        assert now == pytest.approx(stamp + 1 / 30)
        k = NAMES.index(robot)
        assert np.hypot(*(c[round(stamp * 30), k] - (seen.x, seen.y))) < 0.003


@pytest.mark.slow
def test_a_wrong_assignment_for_one_frame_is_counted_as_a_swap():
    """The same pass through the tracker with robot1 and robot2 swapped at frame 30 (the
    closest approach): both robots' swap counted once, in one frame."""
    _, truth = _scripted_pass(0)
    source = SwapOnce(TrackerIdentities(3.0, 3, 0), at=30).make(NAMES, (0, 1), CameraSpec())
    cam, got = _drive(source, truth)
    f = cam.figures()
    assert f.swap_frames == 1 and [r.swaps for r in f.robots] == [1, 1]
    assert f.error_max == pytest.approx(NEAR_GAP, abs=0.01)  # the other ball's centre
    at30 = [(r, s) for r, stamp, s, _ in got if round(stamp * 30) == 30]
    assert len(at30) == 2 and at30[0][1].x != at30[1][1].x


def _two_robot_spec(identify: IdentitySpec, events=(), duration: float = 6.0) -> ArenaSpec:
    """robot1 and robot2 1.2 m apart, each sent a goal 0.4 m on at 1 s."""
    robots = (
        ArenaRobotSpec('robot1', (0.3, 1.0), (0.3, 1.4), seed=1),
        ArenaRobotSpec('robot2', (1.5, 1.0), (1.5, 0.6), seed=2),
    )
    return ArenaSpec(robots, duration=duration, events=events, identify=identify)


@pytest.mark.slow
def test_tracker_fed_arena_mission_counts_frames_swaps_and_the_camera_loss():
    """run_arena with the tracker: 30 frames a second captured (none while the camera is
    lost), 0 swaps, none unidentified, the planners driven by the tracker's poses (the
    robots move towards their goals); with the camera lost and the SwapOnce double: 45
    frames fewer, its one frame counted as two swaps."""
    r = run_arena(_two_robot_spec(TrackerIdentities(3.0, 3, 5)))
    cam = r.camera
    assert cam.frames == math.ceil(6.0 * 30) and cam.swaps == 0 and cam.unidentified == 0
    assert cam.error_max < 0.004
    for rr in r.robots:  # rolled towards the goal: the planner used the tracker's poses
        d0 = np.hypot(*(np.asarray(rr.true_xy[0]) - rr.goal))
        assert np.hypot(*(np.asarray(rr.final_xy) - rr.goal)) < d0 - 0.05, rr.name
    # the camera lost 1.5 s from 3 s, and the double swapping the two at frame 60 (2 s)
    spec = _two_robot_spec(SwapOnce(TrackerIdentities(3.0, 3, 5), at=60), (CameraLost(3.0, 1.5),))
    lost = run_arena(spec).camera
    assert lost.frames == cam.frames - 45
    assert lost.swap_frames == 1 and lost.swaps == 2 and lost.unidentified == 0


@pytest.mark.slow
def test_the_tracker_s_orientation_reaches_the_planner_once_its_prior_resolves_it():
    """As in the graph: each robot's stripe orientation is given with its pose once the
    planner's model (here the truth, every 30 frames) resolves the stripes' symmetry; the
    ones confident enough for the planner's estimator (its orientation_min_confidence) within
    3 deg of the true rotation (the others, carried along the rolling at a decaying
    confidence, it does not use); without a prior, positions only (an unresolved rotation is
    never given)."""
    from glory_common.rotations import quat_wxyz_to_matrix, rotation_angle
    from glory_planner.estimator import EstimatorConfig

    least = EstimatorConfig().orientation_min_confidence
    _, truth = _scripted_pass(1)
    source = TrackerIdentities(3.0, 3, 1).make(NAMES, (0, 1), CameraSpec())
    _, got = _drive(source, truth)
    assert got and all(seen.quat_wxyz is None for _, _, seen, _ in got if seen is not None)
    source = TrackerIdentities(3.0, 3, 1).make(NAMES, (0, 1), CameraSpec())
    _, got = _drive(source, truth, priors=True)
    angles = []
    for robot, stamp, seen, _ in got:
        if (
            seen is not None
            and seen.quat_wxyz is not None
            and seen.orientation_confidence >= least
        ):
            want = truth[round(stamp * 30)][NAMES.index(robot)].rotation
            angles.append(math.degrees(rotation_angle(quat_wxyz_to_matrix(seen.quat_wxyz), want)))
    print(
        f'{len(angles)} of {len(got)} poses with a usable orientation, worst {max(angles):.2f} deg'
    )
    assert len(angles) >= 0.5 * len(got) and max(angles) < 3.0
