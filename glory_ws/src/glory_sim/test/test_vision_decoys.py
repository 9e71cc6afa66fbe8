"""The tracker's decoys (issue 13 §6) in rendered scenes.

- A flat, stripeless blue disc of the ball's size (glory_sim's renderer draws it as an
  occluder of the shell's colour): from above the stripes are always partly visible, so a blob
  without them is at best ``detect.stripeless_confidence`` (0.2), reported as such, and a real
  ball in view wins.
- A ball touching another blue object (a box, a flat disc, a larger disc): one merged blob;
  the ball's arc is found within the merged outline, at the accuracy of a free ball.
"""

from __future__ import annotations

from dataclasses import replace
import math

from glory_common.rotations import rotvec_to_matrix
from glory_sim.render import Occluder, OverheadRenderer, RenderOptions
from glory_vision.ball import load_ball
from glory_vision.camera import load_camera
from glory_vision.detect import BallDetector
from glory_vision.tracker import Tracker, TrackState
import numpy as np
import pytest

CAM = load_camera()
BALL = load_ball()
R = BALL.radius
OPTS = RenderOptions(noise_std=3.0, blur_ksize=3, seed=1)
AWAY = np.array([20.0, 20.0, R])  # the ball out of view: only the decoy is in the frame
STRIPELESS = BallDetector(CAM, BALL).options.stripeless_confidence


def _render(centre, rotation, occluder=None, opts=OPTS) -> np.ndarray:
    return OverheadRenderer(CAM, BALL, replace(opts, occluder=occluder)).render(centre, rotation)


def _flat_disc(centre_map, scale: float = 1.0, offset_px=(0.0, 0.0)) -> Occluder:
    """A flat blue disc drawn where the ball's silhouette at ``centre_map`` would be."""
    e = CAM.sphere_ellipse(np.asarray(centre_map, dtype=float), R)
    return Occluder(
        shape='ellipse',
        center=(e.center[0] + offset_px[0], e.center[1] + offset_px[1]),
        size=(2 * e.semi_axes[0] * scale, 2 * e.semi_axes[1] * scale),
        angle_deg=math.degrees(e.angle),
        bgr=BALL.shell_bgr,
    )


@pytest.mark.parametrize(
    'opts',
    [OPTS, RenderOptions(), RenderOptions(noise_std=5.0, blur_ksize=5, gain=0.6, seed=2)],
)
def test_a_flat_stripeless_disc_alone_is_at_best_low_confidence(opts):
    rng = np.random.default_rng(3)
    for _ in range(8):
        c = np.array([rng.uniform(0.0, 1.6), rng.uniform(0.0, 2.4), R])
        frame = _render(AWAY, np.eye(3), _flat_disc(c), opts)
        res = Tracker(CAM, BALL).process(frame, 0.0)
        # the disc is round and of the ball's size: found, but reported at low confidence
        assert res.state == TrackState.TRACKING
        assert res.confidence <= STRIPELESS
        assert 'no stripes' in res.text
        det = res.detection
        assert det.shape_confidence > 0.9 and det.stripe_fraction < 0.01


def test_the_real_ball_always_shows_its_stripes():
    """The other side of the rule: every rendered ball, whatever its orientation, lighting,
    blur and noise, keeps its full confidence (none falls to the stripeless cap)."""
    rng = np.random.default_rng(4)
    variants = [OPTS, RenderOptions(noise_std=8.0, blur_ksize=5, gain=0.4, seed=3)]
    det = BallDetector(CAM, BALL)
    n = 0
    for opts in variants:
        rend = OverheadRenderer(CAM, BALL, opts)
        for _ in range(60):
            c = np.array([rng.uniform(-0.2, 1.8), rng.uniform(-0.2, 2.6), R])
            if not CAM.in_image(CAM.sphere_outline(c, R, 32)).all():
                continue
            d = det.detect(rend.render(c, rotvec_to_matrix(rng.normal(size=3) * 2.0)))
            assert d is not None
            assert d.stripe_fraction >= det.options.min_stripe_fraction, d.stripe_fraction
            assert d.confidence == d.shape_confidence
            n += 1
    assert n > 80


def test_the_ball_wins_over_a_disc_and_takes_over_a_tracked_disc():
    c_ball = np.array([0.4, 0.6, R])
    c_disc = np.array([1.3, 1.9, R])
    rot = rotvec_to_matrix([0.4, -0.3, 0.2])
    both = _render(c_ball, rot, _flat_disc(c_disc))
    res = Tracker(CAM, BALL).process(both, 0.0)
    assert np.linalg.norm(res.position[:2] - c_ball[:2]) < 0.002 and res.confidence > 0.9
    # the tracker follows the disc (nothing else in view), then the ball comes into view
    tr = Tracker(CAM, BALL)
    res = tr.process(_render(AWAY, rot, _flat_disc(c_disc)), 0.0)
    assert res.confidence <= STRIPELESS
    res = tr.process(both, 1 / 30)
    assert np.linalg.norm(res.position[:2] - c_ball[:2]) < 0.002, res.text
    assert res.confidence > 0.9


def _touching(kind: str, c: np.ndarray, angle: float) -> Occluder:
    e = CAM.sphere_ellipse(c, R)
    r_px = math.sqrt(e.semi_axes[0] * e.semi_axes[1])
    d = np.array([math.cos(angle), math.sin(angle)])
    if kind == 'box':
        w, h = 60.0, 160.0
        ctr = e.center + d * (r_px + w / 2 - 2)
        return Occluder('rect', tuple(ctr), (w, h), math.degrees(angle), BALL.shell_bgr)
    s = {'disc': 1.0, 'large disc': 1.6}[kind]
    ctr = e.center + d * (r_px * (1 + s) - 2)  # overlapping the ball's outline by 2 px
    return Occluder('ellipse', tuple(ctr), (2 * r_px * s, 2 * r_px * s), 0.0, BALL.shell_bgr)


@pytest.mark.parametrize('kind', ['box', 'disc', 'large disc'])
def test_a_ball_touching_another_blue_object_is_found(kind):
    rng = np.random.default_rng(5)
    errors = []
    for _ in range(10):
        c = np.array([rng.uniform(0.2, 1.4), rng.uniform(0.3, 2.1), R])
        rot = rotvec_to_matrix(rng.normal(size=3))
        frame = _render(c, rot, _touching(kind, c, rng.uniform(0.0, 2.0 * math.pi)))
        res = Tracker(CAM, BALL).process(frame, 0.0)
        assert res.position is not None, f'{kind}: ball at {c[:2]} not found'
        assert res.confidence > 0.5
        errors.append(float(np.linalg.norm(res.position[:2] - c[:2])))
    print(f'{kind}: position error max {1000 * max(errors):.2f} mm')
    assert max(errors) < 0.003


def test_a_rolling_ball_is_tracked_into_and_along_a_blue_box():
    """Tracked frames (the region of interest) while the ball rolls up to a blue box (1 s)
    and then along it, touching (1 s): never lost, never off by more than 3 mm."""
    c = np.array([0.8, 0.6, R])
    v1, v2 = np.array([0.0, 0.45]), np.array([0.3, 0.0])
    contact = c[:2] + v1  # where the ball touches the box, after 30 frames
    c1 = np.append(contact, R)
    e = CAM.sphere_ellipse(c1, R)
    r_px = math.sqrt(e.semi_axes[0] * e.semi_axes[1])
    du = CAM.project(np.vstack([c1, c1 + [0.0, 0.01, 0.0]]))
    du = (du[1] - du[0]) / np.linalg.norm(du[1] - du[0])  # the motion in the image
    box = Occluder(
        'rect',
        tuple(e.center + du * (r_px + 30.0 - 1.0)),
        (60.0, 500.0),
        math.degrees(math.atan2(du[1], du[0])),
        BALL.shell_bgr,
    )
    rend = OverheadRenderer(CAM, BALL, replace(OPTS, occluder=box))
    tr = Tracker(CAM, BALL)
    rot = np.eye(3)
    worst = 0.0
    for k in range(60):
        res = tr.process(rend.render(c, rot), k / 30)
        assert res.state == TrackState.TRACKING, f'frame {k}: {res.text}'
        worst = max(worst, float(np.linalg.norm(res.position[:2] - c[:2])))
        v = v1 if k < 29 else v2
        c = c + np.append(v / 30, 0.0)
    assert worst < 0.003, worst
