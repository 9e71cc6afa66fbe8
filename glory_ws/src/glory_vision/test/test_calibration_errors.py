"""Bad calibration input: a clear error naming the offenders, exit code 2, no traceback."""

from __future__ import annotations

from pathlib import Path
import subprocess
import sys

import cv2
from glory_vision import calibration as cal
from glory_vision.camera import CameraModel
import numpy as np
import pytest

SCRIPT = Path(__file__).resolve().parents[1] / 'scripts' / 'calibrate.py'
W, H = 800, 600
K = np.array([[500.0, 0.0, 399.5], [0.0, 500.0, 299.5], [0.0, 0.0, 1.0]])
D = np.array([-0.1, 0.02, 0.0, 0.0, 0.0])
BOARD = cal.BoardSpec(9, 6, 0.05)


def _camera() -> CameraModel:
    return CameraModel.overhead(width=W, height=H, focal_px=500.0, D=D)


def _pts(xyz, camera=None, names=None):
    cam = camera or _camera()
    px = cam.project(np.asarray(xyz, dtype=float))
    names = names or [f'p{i}' for i in range(len(xyz))]
    return [cal.FloorPoint(n, tuple(p), tuple(q)) for n, p, q in zip(names, xyz, px, strict=True)]


def _run(*args, timeout=120):
    r = subprocess.run(
        [sys.executable, str(SCRIPT), *map(str, args)],
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    assert 'Traceback' not in r.stderr, r.stderr
    return r


@pytest.fixture(scope='module')
def board_dir(tmp_path_factory):
    """6 good board views and 4 bad files: blank, noise, not an image, wrong size."""
    d = tmp_path_factory.mktemp('mixed')
    for i, (rvec, tvec) in enumerate(cal.board_view_poses(K, D, BOARD, (W, H), 6, seed=5)):
        img = cal.render_board_image(K, D, rvec, tvec, BOARD, (W, H))
        cv2.imwrite(str(d / f'good{i}.png'), img)
    cv2.imwrite(str(d / 'blank.png'), np.full((H, W), 128, np.uint8))
    rng = np.random.default_rng(0)
    cv2.imwrite(str(d / 'noise.png'), rng.integers(0, 256, (H, W), dtype=np.uint8))
    (d / 'notes.png').write_text('this is not an image\n')
    small = cal.render_board_image(K * [[0.8], [0.8], [1]], D, rvec, tvec, BOARD, (640, 480))
    cv2.imwrite(str(d / 'small.png'), small)
    # A board that is found but whose corners do not fit the lens of the others: the image
    # stretched by 6 % vertically about its centre (as if fy changed for this shot).
    img = cal.render_board_image(K, D, rvec, tvec, BOARD, (W, H))
    stretch = np.array([[1.0, 0.0, 0.0], [0.0, 1.06, -0.06 * (H - 1) / 2.0]])
    cv2.imwrite(str(d / 'stretched.png'), cv2.warpAffine(img, stretch, (W, H), borderValue=96))
    return d


@pytest.fixture()
def floor_yaml(tmp_path):
    xyz = [[x, y, 0.0] for x in (-0.2, 0.8, 1.8) for y in (0.0, 1.2, 2.4)]
    pts = _pts(xyz)
    path = tmp_path / 'floor.yaml'
    lines = ['points:']
    for p in pts:
        lines.append(
            f'  - {{name: {p.name}, map: [{p.map_xyz[0]}, {p.map_xyz[1]}], '
            f'pixel: [{p.pixel[0]}, {p.pixel[1]}]}}'
        )
    path.write_text('\n'.join(lines) + '\n')
    return path


def test_bad_images_are_named_and_skipped(board_dir):
    paths = cal.expand_image_paths(str(board_dir / '*.png'))
    images, unreadable = cal.load_images(paths)
    assert [Path(n).name for n, _ in unreadable] == ['notes.png']
    intr = cal.calibrate_intrinsics(images, BOARD, size=(W, H), rejected=unreadable)
    rejected = {Path(n).name: why for n, why in intr.rejected}
    assert set(rejected) == {'blank.png', 'noise.png', 'notes.png', 'small.png', 'stretched.png'}
    assert 'no 9x6 board found' in rejected['blank.png']
    assert 'not a readable image' in rejected['notes.png']
    assert '640x480' in rejected['small.png']
    assert 'corners fit the other views badly' in rejected['stretched.png']
    assert len(intr.used) == 6 and intr.rms_px < 0.2
    assert abs(intr.K[0, 0] / K[0, 0] - 1) < 0.01


@pytest.mark.slow
def test_script_names_skipped_images_and_still_writes(board_dir, floor_yaml, tmp_path):
    out = tmp_path / 'cam.yaml'
    r = _run(
        '--board',
        '9x6',
        '--square',
        '0.05',
        '--images',
        board_dir / '*.png',
        '--floor-points',
        floor_yaml,
        '--out',
        out,
    )
    assert r.returncode == 0, r.stderr
    for name in ('blank.png', 'noise.png', 'notes.png', 'small.png', 'stretched.png'):
        assert name in r.stderr
    assert out.is_file()


@pytest.mark.slow
def test_too_few_usable_images(board_dir, floor_yaml, tmp_path):
    out = tmp_path / 'cam.yaml'
    r = _run(
        '--board',
        '9x6',
        '--square',
        '0.05',
        '--images',
        board_dir / 'good[0-2].png',
        '--images',
        board_dir / 'blank.png',
        '--images',
        board_dir / 'notes.png',
        '--floor-points',
        floor_yaml,
        '--out',
        out,
    )
    assert r.returncode == 2
    assert 'only 3 of 5 images are usable (need at least 5)' in r.stderr
    assert 'blank.png: no 9x6 board found' in r.stderr
    assert 'notes.png: not a readable image' in r.stderr
    assert not out.exists()


def test_wrong_board_size_says_inner_corners(board_dir):
    images, _ = cal.load_images(cal.expand_image_paths(str(board_dir / 'good*.png')))
    with pytest.raises(cal.CalibrationError, match='INNER corners') as e:
        cal.calibrate_intrinsics(images, cal.BoardSpec(10, 7, 0.05))
    assert len(e.value.problems) == 6


def test_face_on_views_do_not_determine_the_focal_length():
    """Boards seen straight on at one distance: f and the distance trade off."""
    obj = BOARD.object_points().astype(float)
    images = []
    for i, (du, dv) in enumerate([(0, 0), (-0.1, -0.06), (0.1, -0.06), (-0.1, 0.06), (0.1, 0.06)]):
        t = np.array([du, dv, 0.9]) - obj.mean(axis=0)
        img = cal.render_board_image(K, np.zeros(5), np.zeros(3), t, BOARD, (W, H))
        images.append((f'flat{i}.png', img))
    opts = cal.CalibrationOptions(fix_tangential=True)
    with pytest.raises(cal.CalibrationError, match='cannot be told from the distance'):
        cal.calibrate_intrinsics(images, BOARD, opts)


@pytest.mark.slow
def test_no_images_match(tmp_path, floor_yaml):
    r = _run(
        '--board',
        '9x6',
        '--square',
        '0.05',
        '--images',
        tmp_path / 'none' / '*.png',
        '--floor-points',
        floor_yaml,
        '--out',
        tmp_path / 'c.yaml',
    )
    assert r.returncode == 2 and 'no image files match' in r.stderr


def test_too_few_floor_points():
    pts = _pts([[0.0, 0.0, 0.0], [1.6, 0.0, 0.0], [0.0, 2.4, 0.0]])
    intr = cal.intrinsics_from_camera(_camera())
    with pytest.raises(cal.CalibrationError, match=r'3 floor points given \(p0, p1, p2\)'):
        cal.estimate_floor_pose(intr, pts)


def test_collinear_floor_points():
    xyz = [[0.1 * i, 0.15 * i, 0.0] for i in range(6)]
    intr = cal.intrinsics_from_camera(_camera())
    with pytest.raises(cal.CalibrationError, match='collinear in the map'):
        cal.estimate_floor_pose(intr, _pts(xyz))
    # Nearly collinear: 2 mm off a 1.8 m line.
    xyz[2][0] += 0.002
    with pytest.raises(cal.CalibrationError, match='collinear'):
        cal.estimate_floor_pose(intr, _pts(xyz))


def test_duplicate_and_off_image_points():
    intr = cal.intrinsics_from_camera(_camera())
    xyz = [[0.0, 0.0, 0.0], [1.6, 0.0, 0.0], [1.6, 2.4, 0.0], [0.0, 2.4, 0.0], [1.6, 2.4, 0.0]]
    with pytest.raises(cal.CalibrationError, match='p2 and p4: same map coordinates'):
        cal.estimate_floor_pose(intr, _pts(xyz))
    pts = _pts(xyz[:4]) + [cal.FloorPoint('far', (3.0, 3.0, 0.0), (900.0, 20.0))]
    with pytest.raises(cal.CalibrationError, match=r'far: pixel \(900, 20\) outside the 800x600'):
        cal.estimate_floor_pose(intr, pts)


def test_mistyped_floor_point_is_named():
    intr = cal.intrinsics_from_camera(_camera())
    xyz = [[x, y, 0.0] for x in (-0.2, 0.8, 1.8) for y in (0.0, 1.2, 2.4)]
    names = ['a', 'b', 'c', 'd', 'e', 'f', 'g', 'h', 'i']
    pts = _pts(xyz, names=names)
    bad = pts[5]
    pts[5] = cal.FloorPoint(bad.name, bad.map_xyz, (bad.pixel[0] + 25.0, bad.pixel[1]))
    with pytest.raises(cal.CalibrationError, match='check f first') as e:
        cal.estimate_floor_pose(intr, pts)
    assert 'do not fit one camera pose' in str(e.value)
    # Swapped map x and y of one point: the same kind of message.
    pts = _pts(xyz, names=names)
    p = pts[1]
    pts[1] = cal.FloorPoint(p.name, (p.map_xyz[1], p.map_xyz[0], 0.0), p.pixel)
    with pytest.raises(cal.CalibrationError, match='check b first'):
        cal.estimate_floor_pose(intr, pts)


def test_floor_point_files_and_arguments(tmp_path):
    p = cal.parse_floor_point('goal=1.6,2.4:612.5,80.25')
    assert p == cal.FloorPoint('goal', (1.6, 2.4, 0.0), (612.5, 80.25))
    assert cal.parse_floor_point('0,0,0.29:1,2', 3).name == 'point 4'
    for text in ('1.6,2.4', '1.6:1,2', '1,2:3', 'a=x,2:3,4', '1,2:nan,4'):
        with pytest.raises(cal.CalibrationError, match='floor point'):
            cal.parse_floor_point(text)
    good = tmp_path / 'f.csv'
    good.write_text('# marks\nu,v,x,y,name\n10,20,0.0,0.5,a\n30,40,1.0,1.5,b\n')
    got = cal.load_floor_points(good)
    assert got[1] == cal.FloorPoint('b', (1.0, 1.5, 0.0), (30.0, 40.0))
    bad_header = tmp_path / 'h.csv'
    bad_header.write_text('px,py,x,y\n1,2,3,4\n')
    with pytest.raises(cal.CalibrationError, match='missing u, v'):
        cal.load_floor_points(bad_header)
    bad_row = tmp_path / 'r.csv'
    bad_row.write_text('x,y,u,v\n0,0,1,1\n0,zero,2,2\n')
    with pytest.raises(cal.CalibrationError, match=r'r.csv row 3 .*\'zero\' is not a number'):
        cal.load_floor_points(bad_row)
    bad_yaml = tmp_path / 'b.yaml'
    bad_yaml.write_text('points:\n  - {name: a, map: [0, 0]}\n')
    with pytest.raises(cal.CalibrationError, match=r'entry 1 \(a\): needs map'):
        cal.load_floor_points(bad_yaml)
    with pytest.raises(cal.CalibrationError, match='not found'):
        cal.load_floor_points(tmp_path / 'missing.yaml')


@pytest.mark.slow
def test_script_floor_point_errors_exit_2(tmp_path):
    cam = tmp_path / 'cam.yaml'
    from glory_vision.camera import save_camera

    save_camera(_camera(), cam)
    r = _run(
        '--intrinsics-from',
        cam,
        '--out',
        tmp_path / 'o.yaml',
        '--floor-point',
        '0,0:10,10',
        '--floor-point',
        '1,1:20,20',
        '--floor-point',
        '2,2:30,30',
        '--floor-point',
        '3,3:40,40',
    )
    assert r.returncode == 2 and 'collinear' in r.stderr
    r = _run('--intrinsics-from', cam, '--out', tmp_path / 'o.yaml')
    assert r.returncode == 2 and 'no floor points' in r.stderr
    r = _run(
        '--intrinsics-from',
        tmp_path / 'nope.yaml',
        '--out',
        tmp_path / 'o.yaml',
        '--floor-point',
        '0,0:10,10',
    )
    assert r.returncode == 2 and 'nope.yaml' in r.stderr
    r = _run(
        '--intrinsics-from',
        cam,
        '--size',
        '640x480',
        '--out',
        tmp_path / 'o.yaml',
        '--floor-point',
        '0,0:10,10',
    )
    assert r.returncode == 2 and 'not --size 640x480' in r.stderr
    r = _run('--images', 'x.png', '--out', tmp_path / 'o.yaml', '--floor-point', '0,0:1,1')
    assert r.returncode == 2 and '--board' in r.stderr
    assert not (tmp_path / 'o.yaml').exists()


def test_options_and_specs_are_validated():
    with pytest.raises(cal.CalibrationError, match='COLSxROWS'):
        cal.BoardSpec.parse('9by6', 0.05)
    with pytest.raises(cal.CalibrationError, match='square size'):
        cal.BoardSpec(9, 6, 0.0)
    with pytest.raises(cal.CalibrationError, match='inner corners'):
        cal.BoardSpec(1, 6, 0.05)
    with pytest.raises(cal.CalibrationError, match='WIDTHxHEIGHT'):
        cal.parse_size('800')
    with pytest.raises(cal.CalibrationError, match='k_coefficients'):
        cal.CalibrationOptions(k_coefficients=4)
    with pytest.raises(cal.CalibrationError, match='min_floor_points'):
        cal.CalibrationOptions(min_floor_points=3)
