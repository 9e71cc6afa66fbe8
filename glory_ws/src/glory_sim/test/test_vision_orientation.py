"""Stripe orientation: symmetry group, fit on exact points, and on rendered frames."""

import math

from glory_common.rotations import (
    quat_wxyz_to_matrix,
    rolling_rotation,
    rotation_angle,
    rotvec_to_matrix,
)
from glory_sim.render import OverheadRenderer, RenderOptions
from glory_vision.ball import load_ball
from glory_vision.camera import load_camera
from glory_vision.detect import BallDetector
from glory_vision.orientation import fit_stripes, snap_to_reference, symmetry_group
from glory_vision.tracker import Tracker, TrackState
import numpy as np
import pytest

CAM = load_camera()
BALL = load_ball()
R = BALL.radius
N = BALL.stripe_normals
G = symmetry_group(N)


def _random_rotation(rng):
    q = rng.normal(size=4)
    return quat_wxyz_to_matrix(q / np.linalg.norm(q))


def _vertical_error_deg(R_est, R_true):
    """Yaw error: the vertical component of the error rotation vector, deg."""
    E = R_est @ R_true.T
    ang = rotation_angle(E, np.eye(3))
    if ang < 1e-9:
        return 0.0
    axis = np.array([E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]])
    axis /= 2.0 * math.sin(ang)
    return math.degrees(ang * axis[2])


def test_symmetry_group_maps_the_stripes_onto_themselves():
    assert len(G) == 8
    for S in G:
        assert np.allclose(S.T @ S, np.eye(3))
        assert np.linalg.det(S) == pytest.approx(1.0)
        # every stripe normal goes to plus or minus a stripe normal
        for n in N:
            m = S @ n
            assert min(np.linalg.norm(m - s * k) for k in N for s in (1, -1)) < 1e-12
    # the 8 members are distinct
    assert min(rotation_angle(a, b) for i, a in enumerate(G) for b in G[i + 1 :]) > 1.0


def _points_on_stripes(Rt, rng, n=300, half=BALL.stripe_half_angle, view=(0, 0, 1)):
    """Random points on the two stripe bands that face ``view`` (the visible cap)."""
    out = []
    view = np.asarray(view, float)
    while len(out) < n:
        k = rng.integers(0, 2)
        m = Rt @ N[k]
        t = rng.uniform(0, 2 * math.pi)
        e1 = np.cross(m, [0.3, 0.5, 0.8])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(m, e1)
        p = math.cos(t) * e1 + math.sin(t) * e2 + rng.uniform(-half, half) * m
        p /= np.linalg.norm(p)
        if p @ view > 0.3:
            out.append(p)
    return np.array(out)


def test_fit_on_exact_points_is_exact_up_to_the_symmetry():
    rng = np.random.default_rng(5)
    for _ in range(20):
        Rt = _random_rotation(rng)
        U = _points_on_stripes(Rt, rng)
        est = fit_stripes(U, N, BALL.stripe_half_angle)
        assert est is not None
        _, ang = snap_to_reference(est.rotation, Rt, G)
        # a stripe that runs near the limb is only constrained by the limb assumption
        if est.confidence >= 0.5:
            assert math.degrees(ang) < 1.0
        assert not est.resolved


def test_reference_resolves_the_symmetry():
    rng = np.random.default_rng(6)
    Rt = rotvec_to_matrix([0.3, -0.2, 0.9])
    U = _points_on_stripes(Rt, rng)
    for S in G:
        ref = rotvec_to_matrix([0.1, 0.05, -0.15]) @ Rt @ S  # 10 deg off a symmetric twin
        est = fit_stripes(U, N, BALL.stripe_half_angle, reference=ref, group=G)
        assert est.resolved
        assert math.degrees(rotation_angle(est.rotation, Rt @ S)) < 1.0


def test_too_few_points_gives_none():
    assert fit_stripes(np.zeros((3, 3)), N, BALL.stripe_half_angle) is None


def test_rolling_rotation_is_no_slip():
    v = np.array([0.3, -0.1])
    Rr = rolling_rotation(v * 0.01, R)
    # the contact point (-R e_z from the centre) moves with velocity -v relative to the centre
    contact = np.array([0.0, 0.0, -R])
    dp = (Rr @ contact - contact) / 0.01
    assert np.allclose(dp[:2], -v, atol=1e-4)


@pytest.mark.parametrize(
    'opts',
    [
        RenderOptions(),
        RenderOptions(noise_std=5.0, blur_ksize=3, gain=0.8, light_dir=(0.4, 0.2, 0.9)),
    ],
)
def test_stripe_orientation_on_a_rolling_ball(opts):
    """A ball rolling without slip across the view; the tracker starts from a prior and
    keeps the orientation by continuity. Yaw RMS <= 5 deg where stripes are visible."""
    rend = OverheadRenderer(CAM, BALL, opts)
    tr = Tracker(CAM, BALL)
    rng = np.random.default_rng(8)
    Rt = _random_rotation(rng)
    tr.set_orientation_prior(Rt)
    p = np.array([-0.3, -0.3])
    v = np.array([0.35, 0.5])
    dt = 1 / 30
    yaw_err, rot_err, all_err = [], [], []
    for k in range(90):
        p = p + v * dt
        Rt = rolling_rotation(v * dt, R) @ Rt
        res = tr.process(rend.render([p[0], p[1], R], Rt), k * dt)
        assert res.state == TrackState.TRACKING
        assert res.orientation is not None
        all_err.append(_vertical_error_deg(res.orientation, Rt))
        if res.orientation_confidence >= 0.4:
            assert res.orientation_resolved
            yaw_err.append(_vertical_error_deg(res.orientation, Rt))
            rot_err.append(math.degrees(rotation_angle(res.orientation, Rt)))
    assert len(yaw_err) > 30
    assert math.sqrt(np.mean(np.square(all_err))) <= 5.0
    assert math.sqrt(np.mean(np.square(yaw_err))) <= 5.0
    assert math.sqrt(np.mean(np.square(rot_err))) <= 5.0


def test_single_frames_without_prior_match_up_to_the_symmetry():
    rend = OverheadRenderer(CAM, BALL, RenderOptions(noise_std=3.0))
    det = BallDetector(CAM, BALL)
    tr = Tracker(CAM, BALL)
    rng = np.random.default_rng(9)
    errs = []
    for _ in range(25):
        c = np.array([rng.uniform(-0.4, 2.0), rng.uniform(-0.4, 2.8), R])
        Rt = _random_rotation(rng)
        d = det.detect(rend.render(c, Rt))
        U = tr._stripe_vectors(d)
        est = fit_stripes(U, N, BALL.stripe_half_angle, group=G, view=CAM.position - c)
        if est is None or est.confidence < 0.4:
            continue  # one stripe only (runs along the limb): not claimed as known
        errs.append(_vertical_error_deg(snap_to_reference(est.rotation, Rt, G)[0], Rt))
    assert len(errs) >= 15
    assert math.sqrt(np.mean(np.square(errs))) <= 5.0
