"""glory_sim.arena_file: the arena file's starts, checked (names, numbers, the camera's floor,
0.8 m apart, robots asked for), each refusal one line naming the file, the robot, the key."""

from __future__ import annotations

import math
from pathlib import Path

from glory_common.arena_names import check_robot_names
from glory_common.params import ParamError
from glory_sim.arena_file import (
    EDGE_MARGIN,
    MIN_START_SEPARATION,
    ArenaFileError,
    load_arena_file,
)
from glory_vision.camera import load_camera
import numpy as np
import pytest
import yaml

R = 0.29


def _write(tmp_path: Path, robots, name: str = 'arena.yaml') -> Path:
    p = tmp_path / name
    p.write_text(yaml.safe_dump({'robots': robots}))
    return p


def _one_line(exc: BaseException) -> str:
    text = str(exc)
    assert '\n' not in text, text
    return text


def test_the_shipped_file_has_four_robots_spread_in_the_view_and_apart():
    arena = load_arena_file()
    assert arena.names == ('robot1', 'robot2', 'robot3', 'robot4')
    pts = np.array([(r.x, r.y) for r in arena.robots])
    d = np.hypot(*(pts[:, None, :] - pts[None, :, :]).transpose(2, 0, 1))
    np.fill_diagonal(d, np.inf)
    assert d.min() >= MIN_START_SEPARATION
    # spread: they span most of the floor, not a cluster in one corner
    assert np.ptp(pts[:, 0]) > 1.0 and np.ptp(pts[:, 1]) > 1.0
    assert all(r.robot_file == '' and r.scenario_file == '' for r in arena.robots)
    # the first N are the arena of N robots, in the order asked
    assert [s.name for s in arena.starts(['robot1', 'robot2'])] == ['robot1', 'robot2']
    assert [s.name for s in arena.starts(['robot3', 'robot1'])] == ['robot3', 'robot1']


def test_yaw_and_files_are_read_relative_to_the_file(tmp_path):
    robot = tmp_path / 'heavy.yaml'
    robot.write_text('robot:\n  rolling_resistance: 1.0\n')
    p = _write(
        tmp_path,
        {
            'robot1': {'x': 0.5, 'y': 0.5, 'yaw': 1.5, 'robot_file': 'heavy.yaml'},
            'robot2': {'x': 1.5, 'y': 0.5, 'robot_file': '', 'scenario_file': ''},
        },
    )
    a = load_arena_file(p)
    r1, r2 = a.robots
    assert (r1.x, r1.y, r1.yaw) == (0.5, 0.5, 1.5) and r1.robot_file == str(robot)
    assert r2.yaw == 0.0 and r2.robot_file == ''


@pytest.mark.parametrize(
    ('robots', 'words'),
    [
        ({'robotA': {'x': 0.5, 'y': 0.5}}, ['robots.robotA', 'robot1 .. robot9']),
        ({'robot1': {'x': 0.5}}, ['robots.robot1.y', 'missing']),
        ({'robot1': {'x': 'left', 'y': 0.5}}, ['robots.robot1.x', 'not a number']),
        ({'robot1': {'x': math.nan, 'y': 0.5}}, ['robots.robot1.x', 'not finite']),
        ({'robot1': {'x': 0.5, 'y': math.inf}}, ['robots.robot1.y', 'not finite']),
        ({'robot1': {'x': 0.5, 'y': 0.5, 'yaw': math.nan}}, ['robots.robot1.yaw', 'finite']),
        ({'robot1': {'x': 0.5, 'y': 0.5, 'z': 1}}, ['robots.robot1', "unknown key(s) ['z']"]),
        ({'robot1': [0.5, 0.5]}, ['robots.robot1', 'expected a mapping']),
        ({'robot1': {'x': 9.0, 'y': 0.5}}, ['robots.robot1', 'outside the arena']),
        ({'robot1': {'x': 0.5, 'y': -1.0}}, ['robots.robot1', 'outside the arena']),
        (
            {'robot1': {'x': 0.5, 'y': 0.5}, 'robot2': {'x': 1.2, 'y': 0.6}},
            ['robots.robot1 and robot2', '0.707 m apart', '0.8 m'],
        ),
        (
            {'robot1': {'x': 0.5, 'y': 0.5, 'robot_file': 'nope.yaml'}},
            ['robots.robot1.robot_file', 'nope.yaml not found'],
        ),
        ({}, ['robots: expected']),
    ],
)
def test_each_bad_entry_is_one_line_naming_the_file_robot_and_key(tmp_path, robots, words):
    p = _write(tmp_path, robots)
    with pytest.raises(ArenaFileError) as err:
        load_arena_file(p)
    text = _one_line(err.value)
    assert text.startswith(str(p)), text
    for w in words:
        assert w in text, text


def test_a_bad_robot_file_is_refused_at_load_naming_the_robot(tmp_path):
    (tmp_path / 'bad.yaml').write_text('robot:\n  shell_radius: -1.0\n')
    p = _write(tmp_path, {'robot2': {'x': 0.5, 'y': 0.5, 'robot_file': 'bad.yaml'}})
    with pytest.raises(ArenaFileError) as err:
        load_arena_file(p)
    assert 'robots.robot2.robot_file' in _one_line(err.value) and 'shell_radius' in str(err.value)


def test_the_arena_edge_is_the_cameras_floor_less_r_and_the_margin(tmp_path):
    """Walk a start out along x from the middle of the floor: the last accepted start's
    footprint circle (R + margin) just touches the image border, as projected by the camera."""
    cam = load_camera()
    accepted = []
    for x in np.arange(0.8, 3.0, 0.01):
        p = _write(tmp_path, {'robot1': {'x': float(x), 'y': 1.2}})
        try:
            load_arena_file(p)
            accepted.append(float(x))
        except ArenaFileError:
            break
    x_edge = max(accepted)
    ring = lambda x: np.array(  # noqa: E731
        [
            [x + (R + EDGE_MARGIN) * math.cos(a), 1.2 + (R + EDGE_MARGIN) * math.sin(a), 0.0]
            for a in np.linspace(0, 2 * math.pi, 32, endpoint=False)
        ]
    )
    assert cam.in_image(cam.project(ring(x_edge))).all()
    assert not cam.in_image(cam.project(ring(x_edge + 0.01))).all()
    # the floor point itself is well inside the view there: the margin is what refuses
    assert cam.in_image(cam.project(np.array([[x_edge + 0.01, 1.2, 0.0]]))).all()


def test_asking_for_a_robot_the_file_lacks_names_it(tmp_path):
    p = _write(tmp_path, {'robot1': {'x': 0.5, 'y': 0.5}, 'robot2': {'x': 1.5, 'y': 0.5}})
    a = load_arena_file(p)
    with pytest.raises(ArenaFileError) as err:
        a.starts(['robot1', 'robot2', 'robot3'])
    text = _one_line(err.value)
    assert 'robot3' in text and '3 robots asked' in text and str(p) in text


def test_an_unreadable_or_invalid_file_is_one_line(tmp_path):
    with pytest.raises(ArenaFileError, match='cannot read arena file'):
        load_arena_file(tmp_path / 'none.yaml')
    bad = tmp_path / 'bad.yaml'
    bad.write_text('robots: [\n')
    with pytest.raises(ArenaFileError) as err:
        load_arena_file(bad)
    assert 'not valid YAML' in _one_line(err.value)
    other = tmp_path / 'params.yaml'
    other.write_text('glory_sim:\n  ros__parameters: {dt: 0.01}\n')
    with pytest.raises(ArenaFileError, match='expected one key robots'):
        load_arena_file(other)


@pytest.mark.parametrize(
    ('names', 'words'),
    [
        (['robot1', 'robot0'], ["'robot0' is no robot name"]),
        (['robot10'], ["'robot10' is no robot name"]),
        (['Robot1'], ["'Robot1'"]),
        (['robot2', 'robot2'], ["'robot2' given twice"]),
    ],
)
def test_robot_names_are_checked(names, words):
    with pytest.raises(ParamError) as err:
        check_robot_names(names)
    text = _one_line(err.value)
    assert text.startswith('arena_robots:') and all(w in text for w in words), text
    assert check_robot_names(['robot3', 'robot1']) == ('robot3', 'robot1')
