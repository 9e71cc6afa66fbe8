"""The arena demo's pure parts (glory_bringup.demo_arena): the rotation's goals and the closest
approach of the ground truth; its usage errors (exit 2 before anything starts)."""

from __future__ import annotations

from glory_bringup.demo import main
from glory_bringup.demo_arena import closest_approach, rotation_goals
import pytest


def test_each_robot_goes_to_the_next_one_s_start():
    starts = {'robot1': (0.2, 0.4), 'robot2': (1.4, 0.4), 'robot3': (1.4, 2.0)}
    assert rotation_goals(starts) == {
        'robot1': (1.4, 0.4),
        'robot2': (1.4, 2.0),
        'robot3': (0.2, 0.4),
    }


def test_the_closest_approach_is_at_one_stamp_of_every_robot():
    truths = {
        'robot1': [(1.0, 0.0, 0.0), (1.01, 0.5, 0.0), (1.02, 0.6, 0.0)],
        'robot2': [(1.0, 1.0, 0.0), (1.01, 1.0, 0.0), (1.02, 1.0, 0.0)],
        # robot3 has no sample at 1.02: that stamp is not compared (robot1-robot2 0.4 m)
        'robot3': [(1.0, 0.0, 3.0), (1.01, 1.0, 0.7)],
    }
    d, a, b, t = closest_approach(truths)
    assert (a, b, t) == ('robot1', 'robot2', 1.01) and d == pytest.approx(0.5)
    assert closest_approach({'robot1': [(1.0, 0.0, 0.0)], 'robot2': [(2.0, 1.0, 0.0)]}) is None


def test_usage_errors_exit_2(tmp_path, capsys):
    assert main(['--mission', 'arena', '--goal', '1', '1', '--out', str(tmp_path / 'a')]) == 2
    assert '--goal does not apply to --mission arena' in capsys.readouterr().err
    (tmp_path / 'full').mkdir()
    (tmp_path / 'full' / 'x').write_text('x')
    assert main(['--mission', 'arena', '--out', str(tmp_path / 'full')]) == 2
    assert 'exists and is not empty' in capsys.readouterr().err
    bad = ['--mission', 'arena', '--out', str(tmp_path / 'b'), '--param', 'robot9.planner.x:=1']
    assert main(bad) == 2
    assert 'robot9' in capsys.readouterr().err
