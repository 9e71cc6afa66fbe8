"""The arena demo's pure parts (glory_bringup.demo_arena): the rotation's goals and the closest
approach of the ground truth; its usage errors (exit 2 before anything starts)."""

from __future__ import annotations

from glory_bringup.bringup_cli import graph_commands
from glory_bringup.demo import main
from glory_bringup.demo_arena import closest_approach, demo_arena, rotation_goals
from glory_sim.arena_file import load_arena_file
import numpy as np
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


def test_the_demo_s_starts_make_the_rotation_meet_in_the_middle():
    """config/arena_demo.yaml passes the arena file's checks (inside the camera's floor, 0.8 m
    apart), and the rotation's straight paths overlap in the middle: robot3's runs through
    robot2's start, against robot1's and robot2's (a triangle's sides would meet only at the
    starts). The graph gets it first, a user's ``--param`` after it."""
    arena = load_arena_file(str(demo_arena()))
    starts = {s.name: (s.x, s.y) for s in arena.starts(('robot1', 'robot2', 'robot3'))}
    goals = rotation_goals(starts)
    a, b = np.array(starts['robot3']), np.array(goals['robot3'])
    p = np.array(starts['robot2'])
    s = np.clip(np.dot(p - a, b - a) / np.dot(b - a, b - a), 0.0, 1.0)
    assert np.linalg.norm(a + s * (b - a) - p) < 0.29 and 0.2 < s < 0.8  # robot2's start
    for mover in ('robot1', 'robot2'):  # moving up the line, robot3 down it
        up = np.subtract(goals[mover], starts[mover])
        assert np.dot(up, b - a) < 0
    for user, want in (([], str(demo_arena())), (["arena_sim.arena_file:=''"], "''")):
        params = [f'arena_sim.arena_file:={demo_arena()}', *user]  # run_arena's order
        cmds, _ptys = graph_commands('arena-lockstep', params, {'robots': '3'})
        sim = next(c for c in cmds if any('arena_sim_node.py' in str(x) for x in c.argv))
        given = [x for x in map(str, sim.argv) if x.startswith('arena_file:=')]
        assert given == [f'arena_file:={want}'], given
