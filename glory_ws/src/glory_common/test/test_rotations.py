"""glory_common.rotations: the one home of the rotation conversions."""

from __future__ import annotations

import math

from glory_common import rotations as rot
import numpy as np
import pytest


def _random_quat_wxyz(rng: np.random.Generator) -> tuple[float, float, float, float]:
    q = rng.normal(size=4)
    return tuple(q / np.linalg.norm(q))


def test_matrix_round_trips_in_both_orders():
    rng = np.random.default_rng(1)
    for _ in range(200):
        q = _random_quat_wxyz(rng)
        R = rot.quat_wxyz_to_matrix(q)
        assert np.allclose(R @ R.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0)
        back = np.array(rot.matrix_to_quat_wxyz(R))
        assert np.allclose(back, q) or np.allclose(back, -np.array(q))
        assert back[0] >= 0
        xyzw = rot.quat_wxyz_to_xyzw(q)
        assert np.allclose(rot.quat_xyzw_to_matrix(xyzw), R)
        assert rot.quat_xyzw_to_wxyz(xyzw) == pytest.approx(q)


def test_rotvec_round_trip_and_near_pi():
    rng = np.random.default_rng(2)
    for angle in [0.0, 1e-10, 0.3, 2.0, math.pi - 1e-7, math.pi]:
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        R = rot.rotvec_to_matrix(axis * angle)
        v = rot.matrix_to_rotvec(R)
        assert np.allclose(rot.rotvec_to_matrix(v), R, atol=1e-6)
        assert np.linalg.norm(v) == pytest.approx(angle, abs=1e-6)


def test_quaternion_from_rotvec_matches_rodrigues():
    theta = (0.2, -0.5, 0.9)
    q = rot.quat_wxyz_from_rotvec(theta)
    assert np.allclose(rot.quat_wxyz_to_matrix(q), rot.rotvec_to_matrix(theta))
    q2 = rot.quat_wxyz_from_axis_angle(theta, float(np.linalg.norm(theta)))
    assert np.allclose(q, q2)


def test_hamilton_product_applies_right_factor_first():
    a = rot.quat_wxyz_from_axis_angle((0, 0, 1), 0.7)
    b = rot.quat_wxyz_from_axis_angle((1, 0, 0), -1.1)
    lhs = rot.quat_wxyz_to_matrix(rot.quat_wxyz_multiply(a, b))
    assert np.allclose(lhs, rot.quat_wxyz_to_matrix(a) @ rot.quat_wxyz_to_matrix(b))
    v = (0.1, 0.2, 0.3)
    w = rot.quat_wxyz_rotate(a, v)
    assert np.allclose(rot.quat_wxyz_rotate_inverse(a, w), v)


@pytest.mark.parametrize('bad', [(0, 0, 0, 0), (math.nan, 0, 0, 1), (math.inf, 0, 0, 0)])
def test_zero_or_non_finite_quaternion_is_a_value_error(bad):
    with pytest.raises(ValueError, match='norm'):
        rot.quat_xyzw_to_matrix(bad)
    with pytest.raises(ValueError, match='norm'):
        rot.quat_wxyz_normalize(bad)


def test_yaw_and_rolling_follow_rep103_and_no_slip():
    R = rot.quat_xyzw_to_matrix(rot.yaw_to_quat_xyzw(0.8))
    assert rot.matrix_yaw(R) == pytest.approx(0.8)
    # Rolling +x by a quarter circumference turns the ball +pi/2 about +y: the point that
    # was on top (+z) is now in front (+x).
    radius = 0.29
    Rr = rot.rolling_rotation((radius * math.pi / 2, 0.0), radius)
    assert np.allclose(Rr @ [0, 0, 1], [1, 0, 0], atol=1e-12)
    assert rot.rotation_angle(np.eye(3), Rr) == pytest.approx(math.pi / 2)


def test_each_rotation_function_is_defined_once_in_the_tree():
    """No second definition of these names anywhere in glory_ws (grep, as the issue asks)."""
    from pathlib import Path
    import re

    src = Path(__file__).resolve().parents[2]
    names = [n for n in dir(rot) if n.startswith(('quat_', 'matrix_', 'rotvec_', 'rolling_'))]
    names += ['yaw_to_quat_xyzw', 'rotation_angle']
    pattern = re.compile(r'^\s*def (' + '|'.join(names) + r')\b', re.M)
    found: dict[str, list[str]] = {}
    for path in src.rglob('*.py'):
        for m in pattern.finditer(path.read_text()):
            found.setdefault(m.group(1), []).append(str(path.relative_to(src)))
    home = 'glory_common/glory_common/rotations.py'
    twice = {n: f for n, f in found.items() if len(f) > 1 or f[0] != home}
    assert not twice, twice
