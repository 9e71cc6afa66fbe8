"""The arena tracker on rendered frames (issue 26): every ball found in one frame and given to
its robot by appearance and motion, never to another; decoys and unknown balls reported; each
robot's orientation from its own stripes."""

from dataclasses import FrozenInstanceError, replace
import math

from glory_common.rotations import quat_wxyz_to_matrix, rotation_angle
from glory_sim.render import OverheadRenderer, RenderOptions, SceneBall
from glory_testing.arena_runs import (
    NEAR_GAP,
    crossing_paths,
    render_run,
    score_run,
    truth_rotations,
)
from glory_vision.arena_appearance import AppearanceVerdict
from glory_vision.arena_balls import load_arena_balls
from glory_vision.arena_tracker import ArenaTracker, ArenaTrackerOptions
from glory_vision.camera import load_camera
from glory_vision.detect import ImageFrameError
from glory_vision.orientation import snap_to_reference
from glory_vision.tracker import TrackState
import numpy as np
import pytest

R = 0.29
CAM = load_camera()
ARENA4 = load_arena_balls()
ARENA = ARENA4.first(3)
THREE = list(ARENA.appearances)
MILD = RenderOptions(noise_std=3.0, blur_ksize=3)  # bench_vision's frames
NOISY = RenderOptions(noise_std=8.0, blur_ksize=5, gain=0.4, seed=3)  # the renderer's noisiest
SHELL = THREE[0].shell_bgr
DECOY = replace(THREE[0], stripe_bgr=SHELL)  # a blue ball without stripes
ORANGE = replace(THREE[0], stripe_bgr=(20, 110, 220))  # hue 27 deg: between red and yellow
DT = 1 / 30


def rot(rng):
    q = rng.normal(size=4)
    return quat_wxyz_to_matrix(q / np.linalg.norm(q))


def spread(rng, n, gap=NEAR_GAP):
    """n centres over the image's mission area, every two at least ``gap`` apart."""
    while True:
        c = np.column_stack([rng.uniform(-0.3, 1.9, n), rng.uniform(-0.3, 2.7, n)])
        d = np.linalg.norm(c[:, None] - c[None], axis=2) + np.eye(n) * 9
        if d.min() >= gap:
            return c


# Per look the largest error of one ball (m); measured: default RMS 0.29 mm, max 0.52 mm;
# noise 3 + blur 3 RMS 0.73 mm, max 1.96 mm (the yellow ball: blue and yellow are near
# complements, so the edge score equal on both has weights 3.3x the red ball's, and its noise).
LIMITS = {'default': (RenderOptions(), 0.002), 'noise 3 + blur 3': (MILD, 0.003)}


@pytest.mark.parametrize('look', LIMITS)
def test_three_robots_in_one_frame_each_found_within_2mm(look):
    """Independent frames (a new tracker each): each ball found, identified by its stripes."""
    opt, limit = LIMITS[look]
    rend = OverheadRenderer(CAM, THREE[0], opt)
    rng = np.random.default_rng(7)
    errors = []
    for _ in range(12):
        c = spread(rng, 3)
        img = rend.render_balls([SceneBall((*c[k], R), rot(rng), THREE[k]) for k in range(3)])
        res = ArenaTracker(CAM, ARENA).process(img, 0.0)
        assert not res.unidentified
        for k, rob in enumerate(res.robots):
            assert rob.state == TrackState.TRACKING and rob.identified_by == 'appearance'
            assert rob.appearance.verdict == AppearanceVerdict.IDENTIFIED
            err = float(np.linalg.norm(rob.detection.center[:2] - c[k]))
            assert err < limit, (k, c[k], err)
            errors.append(err)
    e = np.array(errors)
    rms = float(np.sqrt(np.mean(e**2)))
    print(f'{look}: 3 robots x 12 frames: RMS {1e3 * rms:.2f} mm, max {1e3 * e.max():.2f} mm')
    assert rms < 0.5 * limit


@pytest.mark.parametrize(
    'seed, look',
    [
        (0, 'clean'),
        pytest.param(1, 'noise 3 + blur 3', marks=pytest.mark.slow),
        pytest.param(2, 'noise 3 + blur 3', marks=pytest.mark.slow),
        pytest.param(3, 'noise 3 + blur 3', marks=pytest.mark.slow),
    ],
)
def test_near_pass_2r_plus_5cm_crossing_paths_without_a_swap(seed, look):
    c = crossing_paths(seed, n_frames=60, n_balls=3)
    d01 = np.linalg.norm(c[:, 0] - c[:, 1], axis=1)
    assert abs(d01.min() - NEAR_GAP) < 1e-3  # the closest approach is the 5 cm
    opt = RenderOptions(shadow=0.0) if look == 'clean' else MILD  # clean: fast to render
    frames = render_run(OverheadRenderer(CAM, THREE[0], opt), THREE, c, seed)
    score = score_run(ArenaTracker(CAM, ARENA), frames, c)
    print(
        f'{look} seed {seed}: swaps {score.swaps}, unidentified frames '
        f'{score.unidentified_frames}, '
        f'TRACKING {score.tracking}/{score.robot_frames}, RMS {1e3 * score.rms:.2f} mm'
    )
    assert score.swaps == 0
    assert score.unidentified_frames == 0
    assert score.tracking == score.robot_frames
    assert score.rms < 0.002


@pytest.mark.slow
def test_noisiest_options_no_swap_over_seeded_crossings():
    swaps = unid = tracking = total = 0
    for seed in (10, 11):
        c = crossing_paths(seed, n_frames=40, n_balls=3)
        frames = render_run(OverheadRenderer(CAM, THREE[0], replace(NOISY, seed=seed)), THREE, c)
        s = score_run(ArenaTracker(CAM, ARENA), frames, c)
        swaps, unid = swaps + s.swaps, unid + s.unidentified_frames
        tracking, total = tracking + s.tracking, total + s.robot_frames
    print(f'noisy: swaps {swaps}, unidentified frames {unid}, TRACKING {tracking}/{total}')
    assert swaps == 0
    assert tracking >= 0.95 * total  # measured: 240/240 (not only "nothing given")
    assert unid <= 0.1 * 80  # measured: 0


def test_ball_leaves_the_image_coasts_is_lost_and_is_reidentified_by_appearance():
    """robot2 leaves the view (y > 3.6 m is out) for 15 frames while robot3 rolls into the
    place it left: robot2 COASTING, then LOST, never robot3's ball; back: robot2 at once."""
    rend = OverheadRenderer(CAM, THREE[0], MILD)
    tracker = ArenaTracker(CAM, ARENA)
    rng = np.random.default_rng(3)
    rots = [rot(rng) for _ in range(3)]
    states = []
    for f in range(45):
        out = 10 <= f < 25
        p2 = (1.0, 4.6 if out else 2.4)
        p3 = (1.0, 1.5 + min(f, 20) * 0.03) if f < 25 else (0.2, 1.5)  # to 2.1 m, then aside
        pos = [(0.1, 0.3), p2, p3]
        balls = [SceneBall((*p, R), rots[k], THREE[k]) for k, p in enumerate(pos)]
        res = tracker.process(rend.render_balls(balls), f * DT)
        r1, r2, r3 = res.robots
        states.append(r2.state)
        assert not res.unidentified, f
        assert r1.state == r3.state == TrackState.TRACKING, f
        assert np.linalg.norm(r3.position[:2] - p3) < 0.01, f
        if r2.position is not None:
            assert np.linalg.norm(r2.position[:2] - (1.0, 2.4)) < 0.02, (f, r2.position)
        if not out:  # by its stripes on its first frame and on its first frame back
            assert r2.state == TrackState.TRACKING, f
            assert r2.identified_by == ('appearance' if f in (0, 25) else r2.identified_by), f
            assert r2.identified_by in ('appearance', 'continuity'), f
    assert states[10] == TrackState.COASTING
    assert all(s == TrackState.LOST for s in states[11:25])
    assert states[25] == TrackState.TRACKING


def test_a_decoy_and_an_unknown_ball_are_reported_never_given():
    """A blue ball without stripes and a magenta (robot4's) ball in a 3-robot arena, each
    0.63 m from a robot, one of them where robot1 was: reported every frame, given to none."""
    rend = OverheadRenderer(CAM, THREE[0], MILD)
    tracker = ArenaTracker(CAM, ARENA)
    rng = np.random.default_rng(4)
    rots = [rot(rng) for _ in range(5)]
    for f in range(20):
        pos = [(0.2 + 0.01 * f, 0.4), (1.2, 1.0), (0.6, 2.2)]
        balls = [SceneBall((*p, R), rots[k], THREE[k]) for k, p in enumerate(pos)]
        if f >= 5:  # robot1 leaves its place to the decoy ... (robot1 away at the image edge)
            balls[0] = SceneBall((1.8, -0.2, R), rots[0], THREE[0])
            balls.append(SceneBall((0.25, 0.4, R), rots[3], DECOY))
        balls.append(SceneBall((1.2, 1.0 + NEAR_GAP, R), rots[4], ARENA4.appearance('robot4')))
        res = tracker.process(rend.render_balls(balls), f * DT)
        got = {u.appearance.verdict for u in res.unidentified}
        want = {AppearanceVerdict.FOREIGN} | ({AppearanceVerdict.STRIPELESS} if f >= 5 else set())
        assert got == want, f
        assert len(res.unidentified) == len(want)
        for rob, b in zip(res.robots, balls, strict=False):
            if rob.detection is not None:  # each robot has its own ball, none the decoy's
                assert np.linalg.norm(rob.detection.center[:2] - b.center_map[:2]) < 0.01, f
        if f >= 5:
            assert res.robots[0].state != TrackState.COASTING or f == 5
            assert res.robots[0].identified_by in ('appearance', 'continuity', '')
    assert res.robots[0].state == TrackState.TRACKING  # found again where it went
    reasons = sorted(u.reason for u in res.unidentified)
    assert 'no stripes' in reasons[0] and "no robot's" in reasons[1]


def test_an_ambiguous_ball_goes_by_motion_only_to_the_one_robot_whose_gate_holds_it():
    """robot1's stripes turn orange (27 deg: between robot1's red and robot2's yellow) on its
    path: it keeps it by motion (its gate alone holds the ball). An orange ball elsewhere, or in
    robot3's (green) gate, is unidentified. Stripes that change colour on a ball are no real
    ball's: looked at every frame (``appearance_period`` 1; the default's bound is
    test_continuity_...)."""
    rend = OverheadRenderer(CAM, THREE[0], MILD)
    tracker = ArenaTracker(CAM, ARENA, ArenaTrackerOptions(appearance_period=1))
    rng = np.random.default_rng(5)
    rots = [rot(rng) for _ in range(4)]
    for f in range(16):
        pos = [(0.3 + 0.01 * f, 0.5), (1.4, 0.6), (0.9, 2.0 - 0.01 * f)]
        looks = [ORANGE if f >= 4 else THREE[0], THREE[1], ORANGE if f >= 10 else THREE[2]]
        balls = [SceneBall((*p, R), rots[k], looks[k]) for k, p in enumerate(pos)]
        balls.append(SceneBall((1.5, 1.5, R), rots[3], ORANGE))
        res = tracker.process(rend.render_balls(balls), f * DT)
        r1, r2, r3 = res.robots
        assert r2.identified_by == 'appearance'
        if f >= 4:
            assert r1.appearance.verdict == AppearanceVerdict.AMBIGUOUS, f
            assert set(r1.appearance.candidates) == {0, 1}
            assert r1.identified_by == 'motion' and r1.state == TrackState.TRACKING, f
            assert r1.confidence <= 0.5
        if f >= 10:  # robot3's ball now orange: its gate holds it, but its hue excludes robot3
            assert r3.state != TrackState.TRACKING, f
        n_unid = 1 + (f >= 10)
        assert len(res.unidentified) == n_unid, f
        assert all(u.appearance.verdict == AppearanceVerdict.AMBIGUOUS for u in res.unidentified)


@pytest.mark.parametrize('period', [5, 1])
def test_continuity_keeps_a_robots_own_ball_and_its_stripes_are_looked_at_every_period(period):
    """Three robots rolling apart: each robot's ball is identified by its stripes on the first
    frame, then kept by continuity (not looked at: no appearance, full confidence) for
    ``period`` - 1 frames, then looked at again. At frame 12 robot1's ball is swapped for a
    stripeless decoy in its place (no real ball does that; it bounds what continuity can
    carry): robot1 keeps it for at most ``period`` - 1 frames, then the stripes say it is no
    robot's: robot1 is let go and the decoy is reported from then on, every frame."""
    rend = OverheadRenderer(CAM, THREE[0], MILD)
    tracker = ArenaTracker(CAM, ARENA, ArenaTrackerOptions(appearance_period=period))
    rng = np.random.default_rng(8)
    rots = [rot(rng) for _ in range(3)]
    kinds, reported = {k: [] for k in range(3)}, []
    for f in range(24):
        pos = [(0.2 + 0.01 * f, 0.4), (1.3, 0.9 + 0.01 * f), (0.7 - 0.005 * f, 2.1)]
        looks = [DECOY if f >= 12 else THREE[0], THREE[1], THREE[2]]
        balls = [SceneBall((*p, R), rots[k], looks[k]) for k, p in enumerate(pos)]
        res = tracker.process(rend.render_balls(balls), f * DT)
        for k, rob in enumerate(res.robots):
            kinds[k].append(rob.identified_by)
            if rob.identified_by == 'continuity':
                assert rob.appearance is None and rob.confidence > 0.5, (f, k)
            elif rob.identified_by == 'appearance':
                assert rob.appearance.verdict == AppearanceVerdict.IDENTIFIED, (f, k)
        reported.append([u.appearance.verdict for u in res.unidentified])
    want = ['appearance' if f % period == 0 else 'continuity' for f in range(24)]
    assert kinds[1] == kinds[2] == want
    kept = sum(k.count('continuity') for k in kinds.values())
    assert tracker.continued == kept and (kept > 0) == (period > 1)
    assert kinds[0][:12] == want[:12]
    caught = 12 + (-12 % period)  # the first frame robot1's stripes are looked at again
    assert kinds[0][12:caught] == ['continuity'] * (caught - 12)
    assert 'continuity' not in kinds[0][caught:] and 'appearance' not in kinds[0][caught:]
    assert reported[:caught] == [[]] * caught
    assert all(r == [AppearanceVerdict.STRIPELESS] for r in reported[caught:]), reported


def test_two_balls_of_one_robot_get_one_detection_the_other_is_reported():
    rend = OverheadRenderer(CAM, THREE[0], MILD)
    tracker = ArenaTracker(CAM, ARENA)
    for f in range(6):
        balls = [
            SceneBall((0.3 + 0.01 * f, 0.5, R), np.eye(3), THREE[0]),
            SceneBall((1.3, 2.0, R), np.eye(3), THREE[0]),  # a second red ball
        ]
        res = tracker.process(rend.render_balls(balls), f * DT)
        r1 = res.robots[0]
        assert r1.state == TrackState.TRACKING and len(res.unidentified) == 1
        if f > 0:  # the track keeps the one in its gate
            assert np.linalg.norm(r1.detection.center[:2] - (0.3 + 0.01 * f, 0.5)) < 0.005
        assert res.robots[1].state == res.robots[2].state == TrackState.LOST
    assert 'better detection' in res.unidentified[0].reason


def test_result_is_frozen_and_bad_frames_are_refused():
    tracker = ArenaTracker(CAM, ARENA)
    res = tracker.process(np.zeros((CAM.height, CAM.width, 3), np.uint8), 0.0)
    assert [r.name for r in res.robots] == ['robot1', 'robot2', 'robot3']
    assert all(r.state == TrackState.LOST and r.position is None for r in res.robots)
    assert res.robot('robot2').name == 'robot2'
    with pytest.raises(ValueError, match='no such robot'):
        res.robot('robot9')
    with pytest.raises(FrozenInstanceError):
        res.stamp = 1.0
    with pytest.raises(ImageFrameError, match='calibration'):
        tracker.process(np.zeros((10, 10, 3), np.uint8), 0.1)
    assert math.isfinite(res.stamp)


@pytest.mark.parametrize('period', [10, 1])
def test_full_search_only_when_needed_a_new_ball_reported_within_the_period(period):
    """Every robot found in its box: the whole frame is searched every ``period`` frames
    only; a decoy new in view is reported from the next full search on, every frame."""
    rend = OverheadRenderer(CAM, THREE[0], MILD)
    tracker = ArenaTracker(CAM, ARENA, ArenaTrackerOptions(full_search_period=period))
    rng = np.random.default_rng(6)
    rots = [rot(rng) for _ in range(4)]
    first_seen = None
    for f in range(26):
        pos = [(0.2 + 0.01 * f, 0.4), (1.3, 0.9 + 0.01 * f), (0.7, 2.1)]
        balls = [SceneBall((*p, R), rots[k], THREE[k]) for k, p in enumerate(pos)]
        if f >= 12:
            balls.append(SceneBall((1.6, 2.4, R), rots[3], DECOY))
        res = tracker.process(rend.render_balls(balls), f * DT)
        assert all(r.state == TrackState.TRACKING for r in res.robots), f
        if res.unidentified and first_seen is None:
            first_seen = f
        if first_seen is not None:  # from then on every frame (its box is searched)
            assert [u.appearance.verdict for u in res.unidentified] == [
                AppearanceVerdict.STRIPELESS
            ], f
        else:
            assert not res.unidentified, f
    if period == 10:
        assert first_seen == 20  # full searches at frames 0, 10, 20
        assert tracker.full_searches == 3
    else:
        assert first_seen == 12
        assert tracker.full_searches == 26


def test_each_robot_s_orientation_from_its_own_stripes_resolved_by_its_prior():
    """Three robots rolling on crossing paths (2R + 5 cm at the closest): each robot's
    rotation fitted to its own stripe colour's pixels, by the one-ball tracker's rules. With
    its planner's prior (the truth at frame 0) the stripes' 8-fold symmetry is resolved and
    stays resolved by continuity: the rotation itself is right; without a prior it is right up
    to the symmetry and said to be unresolved."""
    c = crossing_paths(1, n_frames=60, n_balls=3)
    truth = truth_rotations(c, 1)
    frames = render_run(OverheadRenderer(CAM, THREE[0], MILD), THREE, c, 1)
    least = ArenaTrackerOptions().tracker.stripes.min_confidence
    for prior in (True, False):
        tracker = ArenaTracker(CAM, ARENA)
        group = tracker._tracks[0].orient.group
        if prior:
            for k in range(3):
                tracker.set_orientation_prior(k, truth[0, k])
        full, worst = [0, 0, 0], [0.0, 0.0, 0.0]
        for f, img in enumerate(frames):
            for k, rob in enumerate(tracker.process(img, f * DT).robots):
                if rob.orientation_confidence < least:
                    continue
                full[k] += 1
                assert rob.orientation_resolved == prior, (f, k)
                if prior:
                    angle = rotation_angle(rob.orientation, truth[f, k])
                else:
                    angle = snap_to_reference(rob.orientation, truth[f, k], group)[1]
                worst[k] = max(worst[k], math.degrees(angle))
        print(f'prior {prior}: confident frames {full} of 60, worst {np.round(worst, 2)} deg')
        assert min(full) >= 50, full  # measured: 56 to 60 of 60
        assert max(worst) < 3.0, worst  # measured: 1.05 deg at most
    with pytest.raises(ValueError, match='rotation'):
        tracker.set_orientation_prior(0, np.zeros((3, 3)))
