"""Tests of scripts/render_frames.py: trajectory CSV -> PNG frames + ground truth."""

import csv
import importlib.util
import math
from pathlib import Path
import subprocess
import sys

import cv2
from glory_sim.scenario import CSV_COLUMNS
import numpy as np
import pytest

SCRIPT = Path(__file__).resolve().parent.parent / 'scripts' / 'render_frames.py'
R = 0.29


def load_script():
    spec = importlib.util.spec_from_file_location('render_frames', SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def write_traj(path, duration=0.5, dt=0.01, v=(0.4, 0.3)):
    """A no-slip straight roll from (0.2, 0.3): omega = (-vy, vx, 0) / R."""
    speed = math.hypot(*v)
    axis = np.array([-v[1], v[0], 0.0]) / speed
    with open(path, 'w', newline='') as fh:
        w = csv.writer(fh)
        w.writerow(CSV_COLUMNS)
        for k in range(int(round(duration / dt)) + 1):
            t = k * dt
            ang = speed * t / R
            q = [math.cos(ang / 2), *(math.sin(ang / 2) * axis)]
            row = [t, 0.2 + v[0] * t, 0.3 + v[1] * t, *q, *(axis * speed / R)]
            row += [0.1, 0.1, 0.1, 0.1, 0.0]
            w.writerow([f'{x:.10g}' for x in row])


@pytest.mark.slow
def test_renders_frames_with_ground_truth(tmp_path):
    traj = tmp_path / 'traj.csv'
    write_traj(traj)
    out = tmp_path / 'frames'
    res = subprocess.run(
        [
            sys.executable,
            str(SCRIPT),
            '--trajectory',
            str(traj),
            '--out',
            str(out),
            '--fps',
            '20',
            '--noise',
            '2',
            '--marker',
            '1.0',
            '1.5',
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 0, res.stderr
    rows = list(csv.DictReader(open(out / 'frames.csv')))
    assert len(rows) == 11  # 0.5 s at 20 Hz: t = 0, 0.05, ..., 0.5
    np.testing.assert_allclose([float(r['t']) for r in rows], np.arange(11) * 0.05, atol=1e-9)
    # Interpolated pose: x at t = 0.05 s is 0.2 + 0.4 * 0.05 (the CSV has 0.01 s rows).
    assert abs(float(rows[1]['x']) - 0.22) < 1e-6 and abs(float(rows[1]['z']) - R) < 1e-12
    for r in (rows[0], rows[-1]):
        img = cv2.imread(str(out / r['file']))
        # The floor marker at (1.0, 1.5): a black and a white quarter around its pixel.
        mu, mv = 399.5 + 430 * 0.3 / 2.6, 299.5 + 430 * 0.2 / 2.6
        g = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY).astype(int)
        q1, q2 = g[int(mv) + 4, int(mu) + 4], g[int(mv) + 4, int(mu) - 4]
        assert q1 < 60 and q2 > 200
        assert img.shape == (600, 800, 3)
        hsv = cv2.cvtColor(img, cv2.COLOR_BGR2HSV)
        blue = cv2.inRange(hsv, (100, 120, 40), (130, 255, 255))
        m = cv2.moments(blue, binaryImage=True)
        cu, cv_ = m['m10'] / m['m00'], m['m01'] / m['m00']
        # The blue blob's centroid sits near the silhouette centre (stripes remove a few px).
        assert math.hypot(cu - float(r['eu']), cv_ - float(r['ev'])) < 3.0


@pytest.mark.slow
def test_help():
    res = subprocess.run(
        [sys.executable, str(SCRIPT), '--help'], capture_output=True, text=True, timeout=60
    )
    assert res.returncode == 0 and '--trajectory' in res.stdout


def test_slerp_interpolation():
    mod = load_script()
    q0 = np.array([1.0, 0.0, 0.0, 0.0])
    q1 = np.array([math.cos(0.5), 0.0, 0.0, math.sin(0.5)])  # 1 rad about z
    q = mod.slerp(q0, q1, 0.25)
    np.testing.assert_allclose(q, [math.cos(0.125), 0, 0, math.sin(0.125)], atol=1e-12)


@pytest.mark.parametrize(
    'content,msg',
    [
        ('', 'empty file'),
        ('t,x,y,qw,qx,qy\n0,0,0,1,0,0\n', "missing column(s) ['qz']"),
        ('t,x,y,qw,qx,qy,qz\n0,0,0,1,0,0,0\n0.01,0,abc,1,0,0,0\n', 'line 3: bad or missing'),
        ('t,x,y,qw,qx,qy,qz\n0,0,0,1,0,0,0\n0,0,0,1,0,0,0\n', 'time must increase strictly'),
        ('t,x,y,qw,qx,qy,qz\n0,0,nan,1,0,0,0\n', 'line 2: non-finite'),
        ('t,x,y,qw,qx,qy,qz\n0,0,0,0,0,0,0\n', 'line 2: zero quaternion'),
        ('t,x,y,qw,qx,qy,qz\n', 'no data rows'),
        ('t,x,y,qw,qx,qy,qz\n0,0,0,1,0\n', 'line 2: bad or missing'),
    ],
)
def test_bad_csv_exit_2(tmp_path, capsys, content, msg):
    mod = load_script()
    p = tmp_path / 'bad.csv'
    p.write_text(content)
    rc = mod.main(['--trajectory', str(p), '--out', str(tmp_path / 'o')])
    err = capsys.readouterr().err
    assert rc == 2
    assert msg in err and str(p) in err
    assert not (tmp_path / 'o').exists()  # nothing written for bad input


def test_bad_camera_and_missing_files_exit_2(tmp_path, capsys):
    mod = load_script()
    traj = tmp_path / 'traj.csv'
    write_traj(traj, duration=0.05)
    cam = tmp_path / 'cam.yaml'
    cam.write_text('image_width: 800\nimage_height: 600\n')
    rc = mod.main(['--trajectory', str(traj), '--out', str(tmp_path / 'o'), '--camera', str(cam)])
    assert rc == 2 and 'missing field' in capsys.readouterr().err
    rc = mod.main(['--trajectory', str(tmp_path / 'nope.csv'), '--out', str(tmp_path / 'o')])
    assert rc == 2 and 'not found' in capsys.readouterr().err
    rc = mod.main(['--trajectory', str(traj), '--out', str(tmp_path / 'o'), '--blur', '4'])
    assert rc == 2 and 'blur_ksize' in capsys.readouterr().err
    rc = mod.main(['--trajectory', str(traj), '--out', str(tmp_path / 'o'), '--fps', '0'])
    assert rc == 2 and '--fps' in capsys.readouterr().err
