"""Tests of the overhead camera renderer (glory_sim.render) against the camera model."""

from dataclasses import replace
import math

import cv2
from glory_common.rotations import quat_wxyz_to_matrix
from glory_sim.render import Occluder, OverheadRenderer, RenderOptions
from glory_vision.ball import load_ball
from glory_vision.camera import CameraModel, ellipse_conic, load_camera
import numpy as np
import pytest

R = 0.29
BALL = load_ball()
# Flat look for the geometric tests: one colour, no shading, uniform floor, no shadow, so that
# a pixel's coverage can be read back from its colour exactly.
FLAT_BALL = replace(BALL, stripe_bgr=BALL.shell_bgr)
FLAT = RenderOptions(ambient=1.0, diffuse=0.0, floor_contrast=0.0, shadow=0.0)
DIST = CameraModel.overhead(
    focal_px=430.0, D=[-0.25, 0.08, 0.001, -0.0015, -0.01], distortion_model='plumb_bob'
)


def rot_z(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rot_x(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def random_rotation(rng):
    q = rng.normal(size=4)
    return quat_wxyz_to_matrix(q / np.linalg.norm(q))


@pytest.fixture(scope='module')
def cam():
    return load_camera()


@pytest.fixture(scope='module')
def flat(cam):
    return OverheadRenderer(cam, FLAT_BALL, FLAT)


@pytest.fixture(scope='module')
def default(cam):
    return OverheadRenderer(cam, BALL, RenderOptions(shadow=0.0))


def coverage(renderer, img):
    """Per-pixel ball coverage 0..1 read back from a FLAT rendering."""
    floor = renderer.floor.astype(float)
    shell = np.array(FLAT_BALL.shell_bgr, float)
    diff = np.abs(shell - floor).sum(axis=2)
    return np.abs(img.astype(float) - floor).sum(axis=2) / diff


def edge_points(cov):
    """Sub-pixel points where the coverage crosses 0.5 along rows and columns."""
    pts = []
    for axis in (0, 1):
        c = cov if axis == 1 else cov.T
        a, b = c[:, :-1], c[:, 1:]
        i, j = np.nonzero((a - 0.5) * (b - 0.5) < 0)
        f = (0.5 - a[i, j]) / (b[i, j] - a[i, j])
        x = j + f
        pts.append(np.stack([x, i], 1) if axis == 1 else np.stack([i, x], 1))
    return np.concatenate(pts).astype(float)


def conic_distance(e, pts):
    """Geometric distance (px, first order) of points from the ellipse's conic."""
    h = np.hstack([pts, np.ones((len(pts), 1))])
    val = np.einsum('ni,ij,nj->n', h, e.conic, h)
    grad = 2 * (h @ e.conic)[:, :2]
    return np.abs(val) / np.linalg.norm(grad, axis=1)


# ---------------------------------------------------------------------------- silhouette


@pytest.mark.parametrize(
    'center',
    [(0.8, 1.2), (0.0, 0.0), (1.6, 2.4), (2.0, 2.8), (-0.4, -0.4), (-0.3, 2.7), (1.95, 0.1)],
)
def test_silhouette_matches_projected_sphere_ellipse(cam, flat, center):
    c = (center[0], center[1], R)
    img = flat.render(c, rot_z(0.7))
    cov = coverage(flat, img)
    e = cam.sphere_ellipse(c, R)
    pts = edge_points(cov)
    d = conic_distance(e, pts)
    assert len(pts) > 150
    assert d.max() < 0.15, d.max()  # px, every edge crossing
    assert d.mean() < 0.05, d.mean()
    # Area = coverage sum (the anti-aliasing is a faithful box filter of the silhouette).
    a, b = e.semi_axes
    perim = math.pi * (3 * (a + b) - math.sqrt((3 * a + b) * (a + 3 * b)))
    assert abs(cov.sum() - e.area) < 0.03 * perim
    # An ellipse fit to the rendered edge recovers the model's centre and axes.
    (fu, fv), (fa, fb), ang = cv2.fitEllipse(pts.astype(np.float32))
    assert np.hypot(fu - e.center[0], fv - e.center[1]) < 0.05
    assert abs(max(fa, fb) / 2 - a) < 0.1 and abs(min(fa, fb) / 2 - b) < 0.1
    # ... and through the camera model the fitted ellipse gives back the ball centre.
    q = ellipse_conic((fu, fv), (fa / 2, fb / 2), math.radians(ang))
    np.testing.assert_allclose(cam.sphere_from_conic(q, R, plane_z=R), c, atol=5e-4)
    if center == (2.0, 2.8):
        assert a - b > 15  # near the corner the silhouette is clearly an ellipse
        # ... and its centre is ~6 px from the projection of the ball centre.
        assert np.linalg.norm(np.array([fu, fv]) - e.center_projection) > 5.5


DISTORTED = {
    'plumb_bob': DIST,
    'rational_polynomial': CameraModel.overhead(
        focal_px=430.0,
        D=[-0.2, 0.05, 0.0008, -0.001, 0.0, 0.02, 0.01, 0.003],
        distortion_model='rational_polynomial',
    ),
    'equidistant': CameraModel.overhead(
        focal_px=430.0, D=[-0.02, 0.004, -0.001, 0.0002], distortion_model='equidistant'
    ),
}
_DIST_RENDERERS = {}


@pytest.mark.parametrize(
    'model,center',
    [
        ('plumb_bob', (0.8, 1.2)),
        ('plumb_bob', (1.9, 2.7)),
        ('plumb_bob', (-0.3, -0.2)),
        ('rational_polynomial', (1.9, 2.7)),
        ('equidistant', (-0.3, -0.2)),
    ],
)
def test_silhouette_with_lens_distortion(model, center):
    cam = DISTORTED[model]
    if model not in _DIST_RENDERERS:
        _DIST_RENDERERS[model] = OverheadRenderer(cam, FLAT_BALL, FLAT)
    r = _DIST_RENDERERS[model]
    c = (center[0], center[1], R)
    cov = coverage(r, r.render(c, np.eye(3)))
    outline = cam.sphere_outline(c, R, 720).astype(np.float32)
    pts = edge_points(cov)
    d = np.array([abs(cv2.pointPolygonTest(outline, (float(u), float(v)), True)) for u, v in pts])
    assert d.max() < 0.2, d.max()
    assert d.mean() < 0.06
    assert abs(cov.sum() - cv2.contourArea(outline)) < 0.03 * cv2.arcLength(outline, True)
    # Undistorted edge points -> pinhole ellipse -> ball centre within 0.5 mm.
    und = cam.undistort_pixels(pts)
    (fu, fv), (fa, fb), ang = cv2.fitEllipse(und.astype(np.float32))
    q = ellipse_conic((fu, fv), (fa / 2, fb / 2), math.radians(ang))
    np.testing.assert_allclose(cam.sphere_from_conic(q, R, plane_z=R), c, atol=5e-4)
    if center != (0.8, 1.2):
        # Distortion moved the ball by pixels from where an ideal pinhole puts it.
        ideal = CameraModel.overhead(focal_px=430.0).sphere_ellipse(c, R)
        assert np.linalg.norm(outline.mean(axis=0) - ideal.center) > 3


def test_no_antialias_is_a_hard_edge(cam):
    r = OverheadRenderer(cam, FLAT_BALL, replace(FLAT, antialias=False))
    cov = coverage(r, r.render((0.8, 1.2, R), np.eye(3)))
    assert set(np.unique(np.round(cov, 6))) <= {0.0, 1.0}
    e = cam.sphere_ellipse((0.8, 1.2, R), R)
    assert abs(cov.sum() - e.area) < 0.2 * 2 * math.pi * e.semi_axes[0]  # area within 0.2 px


def test_pixels_away_from_the_outline(cam, default):
    """Default look: pixels > 1.5 px inside are ball colours, > 1.5 px outside untouched."""
    rng = np.random.default_rng(4)
    for c in [(0.8, 1.2, R), (1.7, 2.6, R), (0.1, 2.5, R)]:
        img = default.render(c, random_rotation(rng))
        e = cam.sphere_ellipse(c, R)
        vv, uu = np.mgrid[0 : cam.height, 0 : cam.width]
        pts = np.stack([uu.ravel(), vv.ravel()], 1).astype(float)
        h = np.hstack([pts, np.ones((len(pts), 1))])
        val = np.einsum('ni,ij,nj->n', h, e.conic, h)
        sd = val / np.linalg.norm(2 * (h @ e.conic)[:, :2], axis=1)  # < 0 inside, px
        flat_img = img.reshape(-1, 3).astype(int)
        inside = sd < -1.5
        outside = sd > 1.5
        np.testing.assert_array_equal(flat_img[outside], default.floor.reshape(-1, 3)[outside])
        b, g, r = flat_img[inside].T
        assert np.all(np.maximum(b, r) > g + 15)  # saturated blue or red, never grey floor


# ---------------------------------------------------------------------------- stripes


def test_stripes_for_identity_orientation(cam, default):
    """Body = map: stripe a (normal x) is the map line along y through the top of the ball,
    i.e. horizontal in the image; stripe b (normal y) is vertical; they cross at the top."""
    c = np.array([0.8, 1.2, R])
    img = default.render(c, np.eye(3))
    top = cam.project([c + [0, 0, R]])[0]
    np.testing.assert_allclose(top, [399.5, 299.5])

    def colour(u, v):
        b, g, r = img[int(round(v)), int(round(u))].astype(int)
        return 'red' if r > b + 60 else 'blue' if b > r + 60 else 'other'

    assert colour(*top) == 'red'
    for k in (10, 25, 40):
        assert colour(399.5 + k, 299.5) == 'red'  # along map +y: stripe a
        assert colour(399.5 - k, 299.5) == 'red'
        assert colour(399.5, 299.5 + k) == 'red'  # along map +x: stripe b
        d = 0.8 * k  # diagonal, between the stripes (inside the 54 px radius)
        assert colour(399.5 + d, 299.5 + d) == 'blue'
        assert colour(399.5 - d, 299.5 + d) == 'blue'
    # Stripe width: 0.03 m at the top, 2.02 m from the camera -> 430 * 0.03 / 2.02 = 6.4 px.
    col = img[250:350, 420].astype(int)
    red = (col[:, 2] - col[:, 0]).clip(0, None) / (BALL.stripe_bgr[2] - BALL.stripe_bgr[0])
    width = red.sum()  # coverage-weighted width in px (shading scales both channels)
    assert 5.0 < width < 7.0
    # Turning the ball 30 deg about the vertical turns the cross by 30 deg in the image.
    img2 = default.render(c, rot_z(math.radians(30)))
    u = 399.5 + 30 * math.cos(math.radians(30))
    v = 299.5 - 30 * math.sin(math.radians(30))  # body y -> map (-sin, cos): image (cos, -sin)
    b, g, r = img2[int(round(v)), int(round(u))].astype(int)
    assert r > b + 60
    b, g, r = img2[300, 430].astype(int)  # where stripe a was before: now blue
    assert b > r + 60


def test_stripes_for_random_orientations(cam, default):
    """Pixels on the projected stripe great circles are red; far from both, blue."""
    rng = np.random.default_rng(7)
    ha = BALL.stripe_half_angle
    n_red = n_blue = 0
    for k in range(6):
        c = np.array([rng.uniform(-0.3, 1.9), rng.uniform(-0.3, 2.7), R])
        rot = random_rotation(rng)
        img = default.render(c, rot)
        to_cam = cam.position - c
        # Points on the great circles.
        phi = np.linspace(0, 2 * np.pi, 90, endpoint=False)
        for n in BALL.stripe_normals:
            a = np.cross(n, [0.3, 0.5, 0.7])
            a /= np.linalg.norm(a)
            b = np.cross(n, a)
            p_body = np.cos(phi)[:, None] * a + np.sin(phi)[:, None] * b
            n_map = p_body @ rot.T
            pts = c + R * n_map
            view = pts - cam.position
            cosi = -np.sum(view * n_map, 1) / np.linalg.norm(view, axis=1)
            # Facing the camera; and the circle's tangent not along the view (a foreshortened
            # stripe seen edge-on is thinner than a pixel).
            tang = np.cross(n @ rot.T, n_map)
            vhat = view / np.linalg.norm(view, axis=1, keepdims=True)
            across = np.linalg.norm(np.cross(tang, vhat), axis=1)
            ok = (cosi > 0.5) & (across > 0.5)
            px = cam.project(pts[ok])
            for u, v in px:
                b_, g_, r_ = img[int(round(v)), int(round(u))].astype(int)
                assert r_ > b_ + 40, (k, u, v, b_, g_, r_)
                n_red += 1
        # Random shell points far from both circles.
        p_body = rng.normal(size=(400, 3))
        p_body /= np.linalg.norm(p_body, axis=1, keepdims=True)
        far = np.all(np.abs(p_body @ BALL.stripe_normals.T) > math.sin(4 * ha), axis=1)
        n_map = p_body @ rot.T
        cosi = np.sum(n_map * to_cam, 1) / np.linalg.norm(to_cam)
        sel = far & (cosi > 0.4)
        px = cam.project(c + R * n_map[sel])
        for u, v in px:
            b_, g_, r_ = img[int(round(v)), int(round(u))].astype(int)
            assert b_ > r_ + 40, (k, u, v, b_, g_, r_)
            n_blue += 1
    assert n_red > 100 and n_blue > 300


# ---------------------------------------------------------------------------- out of view


def test_ball_out_of_view(cam, flat):
    for c in [(10.0, 10.0, R), (0.8, 1.2, 5.0), (-3.0, 1.2, R), (0.8, 1.2, 2.6)]:
        img = flat.render(c, np.eye(3))
        np.testing.assert_array_equal(img, flat.floor)
    assert flat.ball_bbox((10.0, 10.0, R)) is None


@pytest.mark.parametrize('center', [(0.8, 3.7), (0.8, -1.05), (2.7, 1.2), (-0.9, -1.0)])
def test_ball_partly_out_of_view(cam, flat, center):
    c = (center[0], center[1], R)
    img = flat.render(c, np.eye(3))
    cov = coverage(flat, img)
    outline = cam.sphere_outline(c, R, 720).astype(np.float32)
    frame = np.array(
        [[-0.5, -0.5], [799.5, -0.5], [799.5, 599.5], [-0.5, 599.5]], dtype=np.float32
    )
    area, _ = cv2.intersectConvexConvex(outline, frame)
    assert 200 < area < 0.9 * cv2.contourArea(outline)  # really partly visible
    assert abs(cov.sum() - area) < 0.03 * cv2.arcLength(outline, True)


# ---------------------------------------------------------------------------- options


def test_noise_blur_gain_and_determinism(cam):
    clean = OverheadRenderer(cam, BALL, RenderOptions(shadow=0.0))
    c, rot = (0.8, 1.2, R), np.eye(3)
    ref = clean.render(c, rot).astype(float)
    noisy = OverheadRenderer(cam, BALL, RenderOptions(shadow=0.0, noise_std=5.0, seed=3))
    a = noisy.render(c, rot).astype(float)
    b = noisy.render(c, rot).astype(float)
    diff = (a - ref)[:, :250]  # floor only (grey 130..170, far from clipping)
    assert abs(diff.std() - 5.0) < 0.15 and abs(diff.mean()) < 0.1
    assert np.abs(a - b).mean() > 3  # a new noise draw each frame
    again = OverheadRenderer(cam, BALL, RenderOptions(shadow=0.0, noise_std=5.0, seed=3))
    np.testing.assert_array_equal(again.render(c, rot), a.astype(np.uint8))  # seeded
    blur = OverheadRenderer(cam, BALL, RenderOptions(shadow=0.0, blur_ksize=5, blur_sigma=1.2))
    expect = cv2.GaussianBlur(ref.astype(np.uint8), (5, 5), 1.2)
    np.testing.assert_array_equal(blur.render(c, rot), expect)
    gain = OverheadRenderer(cam, BALL, RenderOptions(shadow=0.0, gain=1.5, brightness=-20))
    expect = np.clip(np.rint(ref * 1.5 - 20), 0, 255)
    assert np.abs(gain.render(c, rot).astype(float) - expect).max() <= 1


def test_light_direction_and_shadow(cam):
    c = np.array([0.8, 1.2, R])
    side = OverheadRenderer(cam, BALL, RenderOptions(light_dir=(0.0, 1.0, 1.0), shadow=1.0))
    img = side.render(c, rot_x(math.pi / 2) @ rot_z(math.pi / 4))  # stripes off the centre
    e = cam.sphere_ellipse(c, R)
    u0, v0 = e.center
    # Light from map +y (image right): the right half of the ball is brighter.
    right = img[int(v0) - 20 : int(v0) + 20, int(u0) + 15 : int(u0) + 40, 0].mean()
    left = img[int(v0) - 20 : int(v0) + 20, int(u0) - 40 : int(u0) - 15, 0].mean()
    assert right > left * 1.3
    # Shadow towards map -y: floor centre of the footprint at y - R, darkened to
    # (ambient) / (ambient + diffuse l_z) of its lit value (full strength shadow).
    light = np.array([0, 1, 1]) / math.sqrt(2)
    far = c + [0, -R / light[2] * light[1] - 0.3, 0]
    far[2] = 0.0
    u, v = cam.project([far])[0]
    ratio = img[int(round(v)), int(round(u)), 1] / side.floor[int(round(v)), int(round(u)), 1]
    expect = 0.35 / (0.35 + 0.65 * light[2])
    assert abs(ratio - expect) < 0.03
    # Away from the shadow the floor is untouched.
    u, v = cam.project([[0.8, 2.5, 0.0]])[0]
    assert np.array_equal(img[int(v), int(u)], side.floor[int(v), int(u)])


def test_occluder_hides_the_ball(cam):
    c = (0.8, 1.2, R)
    e = cam.sphere_ellipse(c, R)
    for shape in ('rect', 'ellipse'):
        occ = Occluder(shape=shape, center=tuple(e.center), size=(50.0, 160.0), bgr=(40, 50, 60))
        r = OverheadRenderer(cam, BALL, RenderOptions(occluder=occ, shadow=0.0))
        img = r.render(c, np.eye(3))
        u, v = int(round(e.center[0])), int(round(e.center[1]))
        assert img[v, u].tolist() == [40, 50, 60]
        assert img[v + 60, u].tolist() == [40, 50, 60]
        assert img[v + 30, u + 30][0] > 100  # beside the occluder: blue ball again


def test_bad_inputs(cam, flat):
    with pytest.raises(ValueError, match='not a rotation matrix'):
        flat.render((0.8, 1.2, R), np.eye(3) * 2)
    with pytest.raises(ValueError, match='det -1'):
        flat.render((0.8, 1.2, R), np.diag([1.0, 1.0, -1.0]))
    # Small drift is accepted (re-orthonormalised): same image as the exact rotation.
    drift = rot_z(0.3) + 1e-5 * np.random.default_rng(1).normal(size=(3, 3))
    np.testing.assert_array_equal(
        flat.render((0.8, 1.2, R), drift), flat.render((0.8, 1.2, R), rot_z(0.3))
    )
    RenderOptions(noise_std=np.float32(2.0), blur_ksize=np.int64(3))  # numpy numbers are fine
    with pytest.raises(ValueError, match='gain'):
        RenderOptions(gain='bright')
    with pytest.raises(ValueError, match='non-finite'):
        flat.render((np.nan, 1.2, R), np.eye(3))
    with pytest.raises(ValueError, match='blur_ksize'):
        RenderOptions(blur_ksize=4)
    with pytest.raises(ValueError, match='noise_std'):
        RenderOptions(noise_std=-1.0)
    with pytest.raises(ValueError, match='light_dir'):
        RenderOptions(light_dir=(0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match='Occluder.shape'):
        Occluder(shape='star')
    with pytest.raises(ValueError, match='quaternion'):
        quat_wxyz_to_matrix((0, 0, 0, 0))


def test_tilted_camera_sees_the_horizon():
    """A camera looking sideways: rays above the horizon get the wall colour, no crash."""
    base = CameraModel.overhead(width=160, height=120, focal_px=100.0)
    tilt = rot_x(math.radians(80))
    cam = replace(base, rotation=tilt @ base.rotation)
    r = OverheadRenderer(cam, BALL, RenderOptions())
    img = r.render((0.8, 1.2 + 1.0, R), np.eye(3))
    assert img.shape == (120, 160, 3) and img.dtype == np.uint8


def test_specular_highlight_and_vignette(cam, default):
    c = (0.8, 1.2, R)
    rot = rot_z(math.pi / 4)
    rot = rot_x(0.6) @ rot  # the stripes crossing (body +z) tilted away from the top
    glossy = OverheadRenderer(cam, BALL, RenderOptions(shadow=0.0, specular=0.8))
    img = glossy.render(c, rot).astype(int)
    ref = default.render(c, rot).astype(int)
    # Camera and light above: the highlight is at the top of the ball (the image centre).
    top = img[300, 400]
    assert top.min() > 200  # near white
    assert np.abs(img[300, 440] - ref[300, 440]).max() < 10  # 40 px off: highlight gone
    vig = OverheadRenderer(cam, BALL, RenderOptions(shadow=0.0, vignette=0.3))
    v_img = vig.render(c, rot).astype(float)
    ratio = v_img[0, 0, 0] / ref[0, 0, 0]
    assert abs(ratio - 0.7) < 0.01  # the corner pixel gets 1 - vignette
    np.testing.assert_allclose(v_img[300, 400], ref[300, 400], atol=1)  # centre unchanged
    with pytest.raises(ValueError, match='vignette'):
        RenderOptions(vignette=1.0)


def test_floor_markers_give_back_the_camera_pose(cam):
    """Quadrant targets on the floor: their X-corners are where the camera model projects
    them, and solvePnP on them recovers the camera position (the calibration of issue 8)."""
    pts = [(0.0, 0.0), (1.6, 2.4), (1.6, 0.0), (0.0, 2.4), (0.8, 1.2), (-0.6, 3.2), (2.3, -0.7)]
    r = OverheadRenderer(cam, BALL, RenderOptions(floor_markers=pts, shadow=0.0))
    img = r.render((0.8, 2.0, R), np.eye(3))  # the ball elsewhere in the picture
    grey = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
    obj = np.array([[x, y, 0.0] for x, y in pts])
    expect = cam.project(obj)
    start = (expect + np.random.default_rng(0).uniform(-1.5, 1.5, expect.shape)).astype(np.float32)
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 100, 1e-4)
    found = cv2.cornerSubPix(grey, start.reshape(-1, 1, 2), (5, 5), (-1, -1), crit).reshape(-1, 2)
    err = np.linalg.norm(found - expect, axis=1)
    assert err.max() < 0.1, err
    ok, rvec, tvec = cv2.solvePnP(obj, found.astype(np.float64), cam.K, cam.D)
    assert ok
    rot, _ = cv2.Rodrigues(rvec)
    position = -rot.T @ tvec.reshape(3)
    assert np.linalg.norm(position - cam.position) < 0.01
    with pytest.raises(ValueError, match='floor_markers'):
        RenderOptions(floor_markers=[(0.0, 'a')])


def test_silhouette_with_a_tilted_camera_of_another_size():
    """Not the default: 640x480, fx != fy, off-centre principal point, tilted 20 deg, yawed."""
    base = CameraModel.overhead(width=640, height=480, focal_px=380.0, yaw=0.4)
    K = np.array([[380.0, 0.0, 331.0], [0.0, 372.0, 228.0], [0.0, 0.0, 1.0]])
    cam = replace(
        base, K=K, P=np.hstack([K, np.zeros((3, 1))]), rotation=rot_x(0.35) @ base.rotation
    )
    r = OverheadRenderer(cam, FLAT_BALL, FLAT)
    for px in [(320.0, 240.0), (80.0, 70.0), (560.0, 400.0)]:
        c = cam.pixels_to_plane([px], R)[0]
        cov = coverage(r, r.render(c, np.eye(3)))
        e = cam.sphere_ellipse(c, R)
        d = conic_distance(e, edge_points(cov))
        assert d.max() < 0.15 and abs(cov.sum() - e.area) < 0.03 * 2 * math.pi * e.semi_axes[0]


def test_renderers_of_one_camera_share_its_geometry_and_floors():
    """The per-camera precompute (pixel rays, coarse grid) is made once per camera model, the
    lit floor once per look; what differs from frame to frame (occluder, noise) is not part of
    it; a renderer made from the cache draws what a first one draws, and the cache keeps the
    last FLOORS_PER_CAMERA floors."""
    from glory_sim import render

    # a small camera no other test has rendered with (the ball fills a quarter of its view)
    cam = CameraModel.overhead(width=200, height=150, focal_px=110.0)
    look = RenderOptions(vignette=0.3, floor_markers=((0.4, 0.2),), floor_seed=7)
    first = OverheadRenderer(cam, BALL, look)
    pose = (np.array([0.4, 0.3, R]), random_rotation(np.random.default_rng(2)))
    a = first.render(*pose)
    ball_px = (np.abs(a.astype(int) - first.floor).sum(axis=2) > 30).sum()
    assert ball_px > 200  # the ball is in view
    other = replace(look, occluder=Occluder(center=(20.0, 20.0), size=(10.0, 30.0)), seed=4)
    second = OverheadRenderer(cam, BALL, other)
    assert second._rays is first._rays and second.floor is first.floor
    assert np.array_equal(OverheadRenderer(cam, BALL, look).render(*pose), a)
    assert not first.floor.flags.writeable and not first._rays.flags.writeable
    # another look is another floor; the oldest of more than FLOORS_PER_CAMERA is recomputed
    seeds = range(100, 100 + render.FLOORS_PER_CAMERA)
    floors = [OverheadRenderer(cam, BALL, replace(look, floor_seed=s)).floor for s in seeds]
    assert all(f is not first.floor for f in floors)
    again = OverheadRenderer(cam, BALL, look)
    assert again.floor is not first.floor and np.array_equal(again.floor, first.floor)
    assert np.array_equal(again.render(*pose), a)
