"""Tests of the camera model (glory_vision.camera) and the ball appearance (glory_vision.ball)."""

import math
from pathlib import Path

from glory_common.rotations import quat_xyzw_to_matrix
from glory_vision.ball import BallAppearance, BallConfigError, load_ball
from glory_vision.camera import (
    CameraConfigError,
    CameraModel,
    default_camera_path,
    ellipse_conic,
    load_camera,
    save_camera,
)
import numpy as np
import pytest
import yaml

R_BALL = load_ball().radius  # the ball config's, not a literal

DISTORTED = {
    'plumb_bob': [-0.25, 0.08, 0.001, -0.0015, -0.01],
    'rational_polynomial': [-0.2, 0.05, 0.0008, -0.001, 0.0, 0.02, 0.01, 0.003],
    'equidistant': [-0.02, 0.004, -0.001, 0.0002],
}


def cameras():
    """The default camera, a tilted/yawed one and distorted ones of every model."""
    cams = {'default': load_camera()}
    base = CameraModel.overhead(focal_px=430.0, yaw=0.3, position=(0.5, 1.0, 2.4))
    tilt = np.array(
        [[1, 0, 0], [0, math.cos(0.2), -math.sin(0.2)], [0, math.sin(0.2), math.cos(0.2)]]
    )
    K = np.array([[500.0, 0.0, 330.0], [0.0, 505.0, 235.0], [0.0, 0.0, 1.0]])
    cams['tilted'] = CameraModel(
        width=640,
        height=480,
        K=K,
        D=[0.0] * 5,
        distortion_model='plumb_bob',
        R=np.eye(3),
        P=np.hstack([K, np.zeros((3, 1))]),
        position=base.position,
        rotation=tilt @ base.rotation,
    )
    for model, d in DISTORTED.items():
        cams[model] = CameraModel.overhead(focal_px=430.0, D=d, distortion_model=model)
    return cams


CAMS = cameras()


def random_floor_points(cam, n, z, rng, margin=5.0):
    """Points on the plane z whose projections lie inside the image."""
    px = np.stack(
        [
            rng.uniform(margin, cam.width - 1 - margin, n),
            rng.uniform(margin, cam.height - 1 - margin, n),
        ],
        axis=1,
    )
    return px, cam.pixels_to_plane(px, z)


# ------------------------------------------------------------------------------ default file


def test_default_camera_values_and_axes():
    cam = load_camera()
    assert default_camera_path().name == 'camera.yaml'
    assert (cam.width, cam.height) == (800, 600)
    assert cam.fx == cam.fy == 430.0
    np.testing.assert_allclose(cam.position, [0.8, 1.2, 2.6])
    # Looking straight down: the point below the camera is at the principal point.
    np.testing.assert_allclose(cam.project([[0.8, 1.2, 0.0]]), [[399.5, 299.5]], atol=1e-9)
    # Map +y is image right, map +x is image down; pinhole scale f / depth.
    uv = cam.project([[0.8, 1.2 + 0.5, R_BALL], [0.8 + 0.5, 1.2, R_BALL]])
    np.testing.assert_allclose(uv[0], [399.5 + 430.0 * 0.5 / 2.31, 299.5], atol=1e-9)
    np.testing.assert_allclose(uv[1], [399.5, 299.5 + 430.0 * 0.5 / 2.31], atol=1e-9)


def test_default_camera_keeps_ball_in_view_over_mission_with_margin():
    """Ball centre anywhere in the Sec. 6.2 mission box grown by 0.4 m: whole ball in view."""
    cam = load_camera()
    worst = np.inf
    for x in np.linspace(-0.4, 2.0, 25):
        for y in np.linspace(-0.4, 2.8, 33):
            o = cam.sphere_outline([x, y, R_BALL], R_BALL, 96)
            m = min(o[:, 0].min() + 0.5, 799.5 - o[:, 0].max())
            m = min(m, o[:, 1].min() + 0.5, 599.5 - o[:, 1].max())
            worst = min(worst, m)
    assert 5.0 < worst < 20.0  # in view with a few px to spare, not wastefully wide
    # At 0.45 m beyond the ends it is about to leave the image (margin is ~0.4 m, as chosen).
    o = cam.sphere_outline([2.05, 2.85, R_BALL], R_BALL, 96)
    assert o[:, 0].max() > 797.0 or o[:, 1].max() > 597.0


# ------------------------------------------------------------------------------ round trips


@pytest.mark.parametrize('name', list(CAMS))
def test_project_pixels_to_plane_round_trip(name):
    cam = CAMS[name]
    rng = np.random.default_rng(1)
    for z in (0.0, R_BALL, 0.5):
        px, pts = random_floor_points(cam, 200, z, rng)
        np.testing.assert_allclose(pts[:, 2], z, atol=1e-12)
        np.testing.assert_allclose(cam.project(pts), px, atol=1e-6)
        # The other way round: map points -> pixels -> plane.
        back = cam.pixels_to_plane(cam.project(pts), z)
        np.testing.assert_allclose(back, pts, atol=1e-8)


@pytest.mark.parametrize('name', list(CAMS))
def test_pixel_rays_pass_through_points(name):
    cam = CAMS[name]
    rng = np.random.default_rng(2)
    px, pts = random_floor_points(cam, 100, 0.1, rng)
    pts = pts + rng.uniform(-0.3, 0.3, pts.shape) * [1, 1, 0] + [0, 0, 0.2]
    ok = cam.in_image(cam.project(pts), margin=2)
    pts = pts[ok]
    o, d = cam.pixel_rays(cam.project(pts))
    np.testing.assert_allclose(o, cam.position)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-12)
    v = pts - o
    along = np.sum(v * d, axis=1)
    perp = np.linalg.norm(v - along[:, None] * d, axis=1)
    assert np.all(along > 0)
    assert perp.max() < 1e-7  # m: the ray of the projected pixel passes through the point


def test_distortion_is_really_applied():
    """The distorted camera differs from the pinhole by many pixels towards the corners."""
    ideal = CAMS['default']
    dist = CAMS['plumb_bob']
    p = np.array([[1.8, 2.9, 0.0], [0.8, 1.2, 0.0]])
    d = np.linalg.norm(ideal.project(p) - dist.project(p), axis=1)
    assert d[0] > 20.0  # corner region: barrel distortion pulls points in
    assert d[1] < 1e-9  # principal point unchanged
    # Barrel (k1 < 0): the distorted pixel is closer to the centre.
    c = np.array([ideal.cx, ideal.cy])
    assert np.linalg.norm(dist.project(p)[0] - c) < np.linalg.norm(ideal.project(p)[0] - c)


def test_points_behind_camera_and_rays_away_from_plane_are_nan():
    cam = CAMS['default']
    uv = cam.project([[0.8, 1.2, 3.0], [0.8, 1.2, 0.0]])
    assert np.all(np.isnan(uv[0])) and np.all(np.isfinite(uv[1]))
    # Plane above the camera: rays looking down never reach it.
    assert np.all(np.isnan(cam.pixels_to_plane([[400, 300]], 3.0)))
    assert cam.project(np.zeros((0, 3))).shape == (0, 2)


def test_a_zero_calibration_quaternion_is_a_camera_config_error():
    """glory_common.rotations' ValueError is wrapped: the message names the field."""
    data = load_camera().to_yaml_dict()
    data['pose_in_map']['orientation_xyzw'] = [0.0, 0.0, 0.0, 0.0]
    with pytest.raises(CameraConfigError, match='orientation_xyzw'):
        CameraModel.from_yaml_dict(data)
    data['pose_in_map']['orientation_xyzw'] = [1.0, 0.0, 0.0, 0.0]
    np.testing.assert_allclose(
        CameraModel.from_yaml_dict(data).rotation, quat_xyzw_to_matrix((1, 0, 0, 0))
    )
    np.testing.assert_allclose(CameraModel.from_yaml_dict(data).quat_xyzw, [1, 0, 0, 0])


# ------------------------------------------------------------------------------ sphere image


@pytest.mark.parametrize(
    'center', [(0.8, 1.2, R_BALL), (0.0, 0.0, R_BALL), (2.0, 2.8, R_BALL), (-0.3, 2.6, R_BALL)]
)
def test_sphere_ellipse_is_the_exact_silhouette(center):
    cam = CAMS['default']
    e = cam.sphere_ellipse(center, R_BALL)
    # The contour generator projected point by point lies on the ellipse.
    o = cam.sphere_outline(center, R_BALL, 180)
    h = np.hstack([o, np.ones((len(o), 1))])
    res = np.einsum('ni,ij,nj->n', h, e.conic, h)
    assert np.max(np.abs(res)) < 1e-9
    # Points sampled on the ellipse: their rays are tangent to the sphere.
    o2, d = cam.pixel_rays(e.points(72))
    v = np.asarray(center) - o2
    dist = np.linalg.norm(v - (d @ v)[:, None] * d, axis=1)
    np.testing.assert_allclose(dist, R_BALL, atol=1e-9)
    # The ellipse area equals the area of the projected outline polygon.
    x, y = o[:, 0], o[:, 1]
    poly = 0.5 * abs(np.dot(x, np.roll(y, 1)) - np.dot(y, np.roll(x, 1)))
    assert abs(poly - e.area) / e.area < 1e-3
    # The minor axis is the image of the sphere's apparent angular radius.
    assert e.semi_axes[0] >= e.semi_axes[1]


def test_ellipse_centre_is_not_projected_centre():
    cam = CAMS['default']
    mid = cam.sphere_ellipse((0.8, 1.2, R_BALL), R_BALL)
    np.testing.assert_allclose(mid.center, mid.center_projection, atol=1e-9)
    assert abs(mid.semi_axes[0] - mid.semi_axes[1]) < 1e-9  # a circle below the camera
    # r / sqrt(L^2 - r^2) * f is the circle's radius
    L = 2.6 - R_BALL
    assert abs(mid.semi_axes[0] - 430.0 * R_BALL / math.sqrt(L * L - R_BALL**2)) < 1e-9
    edge = cam.sphere_ellipse((2.0, 2.8, R_BALL), R_BALL)
    off = np.linalg.norm(edge.center - edge.center_projection)
    assert 5.5 < off < 6.5  # px: the silhouette centre is pushed outward by ~6 px
    assert edge.semi_axes[0] - edge.semi_axes[1] > 15.0  # visibly an ellipse
    # The major axis points radially from the principal point.
    radial = edge.center - [cam.cx, cam.cy]
    ang = math.atan2(radial[1], radial[0])
    assert abs(math.sin(ang - edge.angle)) < 1e-9


@pytest.mark.parametrize('name', ['default', 'tilted', 'plumb_bob'])
def test_sphere_from_conic_inverts_the_projection(name):
    cam = CAMS[name]
    rng = np.random.default_rng(5)
    for _ in range(20):
        px = rng.uniform([60, 60], [cam.width - 60, cam.height - 60])
        c = cam.pixels_to_plane([px], R_BALL)[0]
        e = cam.sphere_ellipse(c, R_BALL)
        np.testing.assert_allclose(cam.sphere_from_conic(e.conic, R_BALL), c, atol=1e-9)
        np.testing.assert_allclose(cam.sphere_from_conic(-3 * e.conic, R_BALL, R_BALL), c)
        # The ellipse parameters describe the same conic.
        q = ellipse_conic(e.center, e.semi_axes, e.angle)
        np.testing.assert_allclose(q / q[2, 2], e.conic / e.conic[2, 2], rtol=1e-7, atol=1e-12)
        # With distortion: undistorted outline points lie on the pinhole conic.
        o = cam.undistort_pixels(cam.sphere_outline(c, R_BALL, 32))
        h = np.hstack([o, np.ones((32, 1))])
        d = np.abs(np.einsum('ni,ij,nj->n', h, q, h)) / np.linalg.norm(2 * (h @ q)[:, :2], axis=1)
        assert d.max() < 1e-6  # px
    with pytest.raises(ValueError, match='not the image of a sphere'):
        cam.sphere_from_conic(np.diag([1.0, 1.0, 1.0]), R_BALL)


def test_sphere_errors():
    cam = CAMS['default']
    with pytest.raises(ValueError, match='inside the sphere'):
        cam.sphere_outline((0.8, 1.2, 2.5), R_BALL)
    with pytest.raises(ValueError, match='not an ellipse|not entirely in front'):
        cam.sphere_ellipse((5.0, 1.2, 2.6), R_BALL)
    with pytest.raises(ValueError, match='radius'):
        cam.sphere_ellipse((0.8, 1.2, R_BALL), 0.0)


# ------------------------------------------------------------------------------ files / ROS


def test_save_load_round_trip(tmp_path):
    for name in ('default', 'rational_polynomial', 'equidistant'):
        cam = CAMS[name]
        p = tmp_path / f'{name}.yaml'
        save_camera(cam, p)
        back = load_camera(p)
        np.testing.assert_allclose(back.K, cam.K)
        np.testing.assert_allclose(back.D, cam.D)
        np.testing.assert_allclose(back.rotation, cam.rotation, atol=1e-12)
        np.testing.assert_allclose(back.position, cam.position)
        assert back.distortion_model == cam.distortion_model
        data = yaml.safe_load(p.read_text())
        assert data['camera_matrix']['rows'] == 3 and len(data['camera_matrix']['data']) == 9
        assert data['projection_matrix']['cols'] == 4


def test_camera_info_fields():
    f = CAMS['default'].camera_info_fields()
    assert set(f) == {'width', 'height', 'distortion_model', 'd', 'k', 'r', 'p'}
    assert (f['width'], f['height'], f['distortion_model']) == (800, 600, 'plumb_bob')
    assert f['d'] == [0.0] * 5 and len(f['k']) == 9 and len(f['r']) == 9 and len(f['p']) == 12
    assert f['k'][0] == 430.0 and f['k'][2] == 399.5 and f['p'][6] == 299.5
    assert all(isinstance(v, float) for v in f['k'] + f['p'] + f['r'])
    none = CameraModel.overhead(D=[], distortion_model='none')
    assert none.camera_info_fields()['d'] == [0.0] * 5


def _write(tmp_path: Path, mutate) -> Path:
    data = yaml.safe_load(default_camera_path().read_text())
    mutate(data)
    p = tmp_path / 'bad.yaml'
    p.write_text(yaml.safe_dump(data))
    return p


BAD = {
    'missing_field': (lambda d: d.pop('camera_matrix'), 'missing field camera_matrix'),
    'missing_pose': (lambda d: d.pop('pose_in_map'), 'missing field pose_in_map'),
    'missing_position': (
        lambda d: d['pose_in_map'].pop('position'),
        'missing field pose_in_map.position',
    ),
    'wrong_size': (
        lambda d: d['camera_matrix'].update(data=[430.0, 0, 399.5, 0, 430.0, 299.5]),
        'camera_matrix: rows x cols = 3x3 but data has 6',
    ),
    'wrong_rows': (
        lambda d: d['projection_matrix'].update(rows=3, cols=3),
        'projection_matrix: rows x cols = 3x3, expected 3x4',
    ),
    'negative_focal': (
        lambda d: d['camera_matrix']['data'].__setitem__(0, -430.0),
        r'focal length must be > 0 px, got fx = -430.0',
    ),
    'zero_focal': (
        lambda d: d['camera_matrix']['data'].__setitem__(4, 0.0),
        r'fy = 0.0',
    ),
    'non_orthonormal_rect': (
        lambda d: d['rectification_matrix']['data'].__setitem__(0, 1.1),
        'rectification_matrix: not orthonormal',
    ),
    'non_unit_quaternion': (
        lambda d: d['pose_in_map'].update(orientation_xyzw=[0.7, 0.7, 0.3, 0.0]),
        r'orientation_xyzw: \[0.7, 0.7, 0.3, 0.0\] is not a unit quaternion',
    ),
    'bad_model': (
        lambda d: d.update(distortion_model='fisheye62'),
        "distortion_model: 'fisheye62' is not supported",
    ),
    'coeff_count': (
        lambda d: d['distortion_coefficients'].update(rows=1, cols=4, data=[0.0] * 4),
        "model 'plumb_bob' needs 5 coefficients, got 4",
    ),
    'bad_width': (lambda d: d.update(image_width=-800), 'image_width: must be a positive'),
    'nan_entry': (
        lambda d: d['camera_matrix']['data'].__setitem__(2, float('nan')),
        'camera_matrix: non-finite',
    ),
    'text_entry': (
        lambda d: d['pose_in_map'].update(position=[0.8, 'up', 2.6]),
        'pose_in_map.position: not a numeric matrix',
    ),
}


@pytest.mark.parametrize('case', list(BAD))
def test_bad_calibration_files(tmp_path, case):
    mutate, msg = BAD[case]
    p = _write(tmp_path, mutate)
    with pytest.raises(CameraConfigError, match=msg) as info:
        load_camera(p)
    assert str(p) in str(info.value)  # the message names the file


def test_unreadable_files(tmp_path):
    with pytest.raises(FileNotFoundError, match='not found'):
        load_camera(tmp_path / 'nope.yaml')
    p = tmp_path / 'broken.yaml'
    p.write_text('image_width: [800\n')
    with pytest.raises(CameraConfigError, match='not valid YAML'):
        load_camera(p)
    p.write_text('- just a list\n')
    with pytest.raises(CameraConfigError, match='top level must be a mapping'):
        load_camera(p)


def test_non_orthonormal_pose_rotation_in_code():
    cam = CAMS['default']
    bad = np.array(cam.rotation) * 1.01
    with pytest.raises(CameraConfigError, match=r'pose_in_map rotation.*not orthonormal'):
        CameraModel(
            width=800,
            height=600,
            K=cam.K,
            D=cam.D,
            distortion_model='plumb_bob',
            R=np.eye(3),
            P=cam.P,
            position=cam.position,
            rotation=bad,
        )
    mirror = np.diag([1.0, 1.0, -1.0]) @ np.eye(3)
    with pytest.raises(CameraConfigError, match='reflection'):
        CameraModel(800, 600, cam.K, cam.D, 'plumb_bob', np.eye(3), cam.P, cam.position, mirror)


def test_model_is_immutable():
    cam = CAMS['default']
    with pytest.raises(ValueError):
        cam.K[0, 0] = 1.0
    with pytest.raises(AttributeError):
        cam.width = 10


# ------------------------------------------------------------------------------ ball


def test_default_ball():
    ball = load_ball()
    assert ball.radius == 0.29 and ball.stripe_width == 0.03
    np.testing.assert_allclose(ball.stripe_normals, [[1, 0, 0], [0, 1, 0]])
    b, g, r = ball.shell_bgr
    assert b > r + 100 and b > g + 50  # blue
    b, g, r = ball.stripe_bgr
    assert r > b + 100 and r > g + 100  # red
    assert abs(ball.stripe_half_angle - 0.015 / 0.29) < 1e-12
    # Spoke s1 = +z body lies on both stripes; s2 on stripe b only; a generic point on none.
    s2 = [2 * math.sqrt(2) / 3, 0.0, -1 / 3]
    assert ball.stripe_mask_body([[0, 0, 1], s2, [1, 1, 1]]).tolist() == [True, True, False]
    # Edge of the stripe: 0.014 m off the great circle is on it, 0.016 m is not.
    a_in, a_out = 0.014 / 0.29, 0.016 / 0.29
    pts = [[math.sin(a_in), math.cos(a_in) * 0.6, math.cos(a_in) * 0.8]]
    pts.append([math.sin(a_out), math.cos(a_out) * 0.6, math.cos(a_out) * 0.8])
    assert ball.stripe_mask_body(pts).tolist() == [True, False]


@pytest.mark.parametrize(
    'change,msg',
    [
        ({'radius': -0.29}, 'radius: must be > 0'),
        ({'shell_bgr': [200, 80]}, 'shell_bgr: expected'),
        ({'stripe_bgr': [30, 30, 300]}, 'stripe_bgr: expected'),
        ({'stripe_normals': [[1, 0, 0], [0, 2, 0]]}, 'must be unit vectors'),
        ({'stripe_normals': [[1, 0, 0], [0.6, 0.8, 0]]}, 'must be perpendicular'),
        ({'stripe_normals': [[1, 0, 0]]}, 'expected two 3-vectors'),
        ({'stripe_width': 0.0}, 'stripe_width: must be in'),
        ({'colour': 'blue'}, 'unknown field'),
    ],
)
def test_bad_ball_files(tmp_path, change, msg):
    data = load_ball().to_yaml_dict()
    data.update(change)
    p = tmp_path / 'ball.yaml'
    p.write_text(yaml.safe_dump(data))
    with pytest.raises(BallConfigError, match=msg):
        load_ball(p)
    data = load_ball().to_yaml_dict()
    data.pop('radius')
    p.write_text(yaml.safe_dump(data))
    with pytest.raises(BallConfigError, match=r"missing field\(s\) \['radius'\]"):
        load_ball(p)


def test_ball_dataclass_defaults_match_file():
    a, b = BallAppearance(), load_ball()
    assert a.to_yaml_dict() == b.to_yaml_dict()
