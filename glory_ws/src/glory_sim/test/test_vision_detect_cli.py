"""scripts/detect.py: one JSON line per image, errors as lines, exit codes."""

import json
from pathlib import Path
import subprocess
import sys

import cv2
from glory_common.rotations import rotvec_to_matrix
from glory_sim.render import OverheadRenderer
from glory_vision.ball import load_ball
from glory_vision.camera import default_camera_path, load_camera
import numpy as np
import pytest

pytestmark = pytest.mark.slow

SCRIPT = Path(__file__).parents[2] / 'glory_vision' / 'scripts' / 'detect.py'


def _run(*args):
    return subprocess.run(
        [sys.executable, str(SCRIPT), *map(str, args)], capture_output=True, text=True, timeout=60
    )


def test_detect_cli_lines_and_exit_codes(tmp_path):
    cam, ball = load_camera(), load_ball()
    rend = OverheadRenderer(cam, ball)
    c = np.array([1.3, 0.4, ball.radius])
    yaw = 0.3
    cv2.imwrite(str(tmp_path / 'ball.png'), rend.render(c, rotvec_to_matrix([0, 0, yaw])))
    cv2.imwrite(str(tmp_path / 'empty.png'), rend.floor)
    (tmp_path / 'broken.png').write_bytes(b'\x89PNG broken')
    cv2.imwrite(str(tmp_path / 'small.png'), np.zeros((10, 10, 3), np.uint8))
    files = [tmp_path / n for n in ('ball.png', 'empty.png', 'broken.png', 'small.png')]
    out = _run('--camera', default_camera_path(), *files)
    assert out.returncode == 1
    lines = [json.loads(line) for line in out.stdout.splitlines()]
    assert [Path(d['file']).name for d in lines] == [f.name for f in files]
    ball_line, empty, broken, small = lines
    assert ball_line['found'] is True
    assert abs(ball_line['x'] - c[0]) < 0.003 and abs(ball_line['y'] - c[1]) < 0.003
    u, v = cam.project(c.reshape(1, 3))[0]
    assert abs(ball_line['u'] - u) < 0.5 and abs(ball_line['v'] - v) < 0.5
    assert 45 < ball_line['radius_px'] < 70
    assert 0.5 < ball_line['confidence'] <= 1.0
    # one image, no prior: the yaw is known up to the stripes' quarter turns
    d = (ball_line['yaw'] - yaw + np.pi / 4) % (np.pi / 2) - np.pi / 4
    assert abs(d) < np.radians(3)
    assert empty == {'file': str(files[1]), 'found': False}
    assert broken['found'] is False and 'cannot read' in broken['error']
    assert small['found'] is False and 'calibration' in small['error']
    assert _run('--camera', default_camera_path(), files[0]).returncode == 0
    bad = _run('--camera', tmp_path / 'none.yaml', files[0])
    assert bad.returncode == 2 and 'none.yaml' in bad.stderr
