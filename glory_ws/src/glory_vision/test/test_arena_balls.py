"""The arena's ball appearances (config/arena_balls.yaml, glory_vision.arena_balls)."""

from __future__ import annotations

from pathlib import Path

from glory_vision.arena_balls import (
    chroma,
    hue_deg,
    hue_distance_deg,
    load_arena_balls,
)
from glory_vision.ball import BallConfigError, load_ball
import numpy as np
import pytest

CONFIG = Path(__file__).resolve().parents[1] / 'config'


def test_the_default_file_four_robots_told_apart():
    arena = load_arena_balls()
    assert arena.names == ('robot1', 'robot2', 'robot3', 'robot4')
    one = load_ball()
    r1 = arena.appearance('robot1')
    assert r1.to_yaml_dict() == one.to_yaml_dict()  # robot 1 is the one-robot ball
    for a in arena.appearances:  # the geometry and the shell are the shared ball's
        assert a.radius == one.radius and a.stripe_width == one.stripe_width
        assert np.array_equal(a.stripe_normals, one.stripe_normals)
        assert a.shell_bgr == one.shell_bgr
    hues = [float(hue_deg(a.stripe_bgr)) for a in arena.appearances]
    np.testing.assert_allclose(hues, [0.0, 52.4, 123.7, 300.0], atol=0.1)
    shell = float(hue_deg(one.shell_bgr))
    for i, h in enumerate(hues):
        assert hue_distance_deg(h, shell) >= 60
        for g in hues[:i]:
            assert hue_distance_deg(h, g) >= 52
    assert arena.first(3).names == ('robot1', 'robot2', 'robot3')
    with pytest.raises(ValueError, match=r"'robot5': no such robot in the arena; the robots"):
        arena.appearance('robot5')
    with pytest.raises(ValueError, match='5 asked, the file describes 1..4'):
        arena.first(5)


def test_hue_is_the_colour_angle_unchanged_by_gain_and_offset():
    pure = {0: (0, 0, 255), 60: (0, 255, 255), 120: (0, 255, 0), 180: (255, 255, 0)}
    pure.update({240: (255, 0, 0), 300: (255, 0, 255)})
    for want, bgr in pure.items():
        assert float(hue_deg(bgr)) == pytest.approx(want % 360, abs=1e-9)
    rng = np.random.default_rng(0)
    c = rng.uniform(20, 120, (50, 3))
    h = hue_deg(c)
    np.testing.assert_allclose(hue_distance_deg(hue_deg(1.9 * c + 17.0), h), 0.0, atol=1e-9)
    np.testing.assert_allclose(chroma(1.9 * c), 1.9 * chroma(c))
    assert float(chroma((128, 128, 128))) == 0.0
    assert float(hue_distance_deg(350.0, 10.0)) == 20.0


def write(tmp_path: Path, text: str) -> Path:
    (tmp_path / 'ball.yaml').write_text((CONFIG / 'ball.yaml').read_text())
    p = tmp_path / 'arena_balls.yaml'
    p.write_text(text)
    return p


GOOD = """ball: ball.yaml
robots:
  robot1: {stripe_bgr: [30, 30, 210]}
  robot2: {stripe_bgr: [20, 200, 230]}
"""


@pytest.mark.parametrize(
    'text, words',
    [
        (
            GOOD.replace('[20, 200, 230]', '[300, 200, 230]'),
            ['robots.robot2: stripe_bgr: expected [b, g, r] with values in 0..255'],
        ),
        (
            GOOD.replace('230]}', '230], radius: 1}'),
            ["robots.robot2: unknown field(s) ['radius']", "only ['shell_bgr', 'stripe_bgr']"],
        ),
        (GOOD + 'colours: 4\n', ["unknown field(s) ['colours']"]),
        (
            GOOD.replace('[20, 200, 230]', '[30, 60, 210]'),
            ['robots.robot1 and robot2: stripe hues 0 and 9 deg', 'choose colours further'],
        ),
        (
            GOOD.replace('[20, 200, 230]', '[230, 120, 40]'),
            ['robots.robot2.stripe_bgr: hue 215 deg is 6 deg from the shell [200, 80, 20]'],
        ),
        (
            GOOD.replace('[20, 200, 230]', '[120, 130, 140]'),
            ['robots.robot2.stripe_bgr: [120, 130, 140] is too grey', 'saturated colour'],
        ),
        (GOOD.replace('robot2:', 'robot3:'), ['robot1 .. robotN', "['robot1', 'robot3']"]),
        (
            GOOD + ''.join(f'  robot{k}: {{stripe_bgr: [30, 30, 210]}}\n' for k in (3, 4, 5)),
            ['robot1 .. robotN (N = 1..4)'],
        ),
        (GOOD.replace('ball: ball.yaml', 'ball: 3'), ['ball: expected the path of the shared']),
        (GOOD.replace('ball.yaml', 'nowhere.yaml'), ['nowhere.yaml']),
        ('robots: [robot1]\nball: ball.yaml\n', ['robots: expected a mapping robot1:']),
        ('robots: {robot1: [1, 2]}\nball: ball.yaml\n', ['robots.robot1: expected a mapping']),
        ('ball: ball.yaml\nrobots: {robot1: {stripe_bgr: [1, 2]\n', ['not valid YAML']),
        ('- 1\n', ['top level must be a mapping']),
    ],
)
def test_bad_files_are_refused_with_one_line(tmp_path, text, words):
    p = write(tmp_path, text)
    with pytest.raises(BallConfigError) as exc:
        load_arena_balls(p)
    msg = str(exc.value)
    assert msg.startswith(str(p)) and '\n' not in msg, msg
    for w in words:
        assert w in msg, msg


def test_a_bad_shared_ball_file_names_both_files(tmp_path):
    p = write(tmp_path, GOOD)
    (tmp_path / 'ball.yaml').write_text((CONFIG / 'ball.yaml').read_text() + 'shine: 1\n')
    with pytest.raises(BallConfigError) as exc:
        load_arena_balls(p)
    assert str(exc.value).startswith(f'{p}: {tmp_path / "ball.yaml"}: unknown field(s)')
    assert load_arena_balls(write(tmp_path, GOOD)).names == ('robot1', 'robot2')
    with pytest.raises(FileNotFoundError, match='arena ball appearances file not found'):
        load_arena_balls(tmp_path / 'none.yaml')
