"""The report from a synthetic Sec. 6.2 bag: metrics, PNG, goal by goal (FollowWaypoints'
waypoints at their published positions), a damaged bag refused with its damaged range and
reported once reindexed (pure, no ROS).

The bag library itself (info, codecs, options, types): glory_bag/test.
"""

from dataclasses import replace
from pathlib import Path
import sys

from glory_bringup.report import load_mission, mission_metrics, plot_mission
from glory_testing.synthetic_bag import GOAL, write_mission_bag  # noqa: E402
import matplotlib.image
import numpy as np
import pytest


@pytest.fixture(scope='module')
def mission_bag(tmp_path_factory):
    return write_mission_bag(
        tmp_path_factory.mktemp('r') / 'bag', duration=6.0, images=12, images_mode='png'
    )


def test_metrics_of_a_known_track(mission_bag):
    data = load_mission(mission_bag)
    m = mission_metrics(data)
    assert m['goal_m'] == [1.6, 2.4]
    assert m['start_m'] == [0.0, 0.0]
    assert m['final_error_m'] < 1e-6
    assert m['reached'] is True
    # cosine profile reaches the goal at t = duration - 1 = 5 s: within 2 cm shortly before;
    # the planner says REACHED at the first 0.1 s status with < 1 cm left, later
    assert 4.5 < m['mission_time_s'] < m['planner_reached_s'] <= 5.0
    assert m['path_length_m'] == pytest.approx(float(np.linalg.norm(GOAL)), abs=1e-3)
    assert m['max_cross_track_m'] < 1e-6


def test_report_png_is_written(mission_bag, tmp_path):
    out = tmp_path / 'report.png'
    plot_mission(load_mission(mission_bag), out, title='synthetic')
    img = matplotlib.image.imread(out)
    assert img.shape[:2] == (1000, 1400)
    assert img[..., :3].std() > 0.05  # not blank


def test_a_bag_with_several_goals_reports_each_goal(tmp_path):
    from glory_testing.synthetic_bag import write_multi_goal_bag

    m = mission_metrics(load_mission(write_multi_goal_bag(tmp_path / 'multi')))
    first, rejected, second = m['goals']
    assert [g['source'] for g in m['goals']] == ['topic /goal_pose'] * 3
    assert first['verdict'] == 'accepted' and first['goal_m'] == [0.5, 0.5]
    assert first['outcome'] == 'reached' and second['outcome'] == 'reached'
    assert 'outside the arena' in rejected['reason']
    assert first['start_m'] == [0.0, 0.0] and first['reached'] is True
    assert 2.0 < first['mission_time_s'] <= 3.1  # the cosine leg takes 3 s
    assert rejected['verdict'] == 'rejected' and rejected['goal_m'] == [5.0, 5.0]
    assert 'mission_time_s' not in rejected
    assert second['verdict'] == 'accepted' and second['at_s'] == pytest.approx(4.5)
    assert second['start_m'] == [0.5, 0.5] and second['reached'] is True
    assert 2.0 < second['mission_time_s'] <= 3.1  # from its own arrival, not from the first
    assert second['final_error_m'] < 1e-3
    assert second['path_length_m'] == pytest.approx(float(np.hypot(0.5, 0.3)), abs=1e-3)
    # the top level describes the last accepted goal
    assert m['goal_m'] == [1.0, 0.2] and m['mission_time_s'] == second['mission_time_s']


@pytest.mark.slow
def test_report_cli_prints_each_goal(tmp_path):
    import subprocess

    from glory_testing.synthetic_bag import write_multi_goal_bag

    bag = write_multi_goal_bag(tmp_path / 'multi')
    script = Path(__file__).parents[1] / 'scripts' / 'mission.py'
    cmd = [sys.executable, str(script), 'report', str(bag), '--out', str(tmp_path / 'r.png')]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    lines = [ln for ln in res.stdout.splitlines() if ln.strip().startswith('goal ')]
    assert len(lines) == 3
    assert 'verdict rejected' in lines[1] and 'goal_m [5.0, 5.0]' in lines[1]
    assert (tmp_path / 'r.png').stat().st_size > 10_000


def test_a_damaged_bag_is_refused_with_its_range_then_reported_once_reindexed(tmp_path, capsys):
    from glory_bag import reindex_bag
    from glory_bringup.mission_cli import main
    from mcap.reader import make_reader

    bag = write_mission_bag(tmp_path / 'bag', duration=20.0)  # two chunks
    mcap = bag / 'bag.mcap'
    with open(mcap, 'rb') as f:
        hit = make_reader(f).get_summary().chunk_indexes[1]
    data = bytearray(mcap.read_bytes())
    at = hit.chunk_start_offset + hit.chunk_length // 2
    data[at : at + 4096] = bytes(4096)
    mcap.write_bytes(bytes(data))
    out = tmp_path / 'r.png'
    assert main(['report', str(bag), '--out', str(out)]) == 2
    err = capsys.readouterr().err
    lo, hi = (hit.message_start_time * 1e-9 - 1.7e9), (hit.message_end_time * 1e-9 - 1.7e9)
    assert f'messages logged {lo:.3f} .. {hi:.3f} s into the bag' in err, err
    assert 'messages lost (/glory/motor_cmd ' in err and 'ros2 bag reindex' in err
    assert not out.exists()
    kept = sum(reindex_bag(bag).messages.values())
    assert main(['report', str(bag), '--out', str(out)]) == 0
    assert out.stat().st_size > 10_000 and kept > 0
    assert 'final_error_m' in capsys.readouterr().out


def test_a_bag_cut_after_its_metadata_is_refused_with_how_to_recover(tmp_path, capsys):
    from glory_bringup.mission_cli import main

    bag = write_mission_bag(tmp_path / 'cut', duration=6.0)
    mcap = bag / 'cut.mcap'
    mcap.write_bytes(mcap.read_bytes()[:-2000])  # a partial copy: the summary is gone
    assert main(['report', str(bag), '--out', str(tmp_path / 'r.png')]) == 2
    err = capsys.readouterr().err
    assert err.startswith('mission report: ') and err.count('\n') == 1
    assert f'run `mission.py reindex {bag}`' in err and 'cut.mcap.unindexed' in err


def _series(t, values):
    from glory_bringup.report import Series

    t = np.asarray(t, dtype=float)
    return Series(t + 100.0, t + 100.0, np.asarray(values, dtype=float))


def test_the_time_panels_share_one_axis_a_lone_early_fix_does_not_stretch_it():
    from glory_bringup.report import LEAD_IN_S, MissionData, Series, mission_figure, time_span
    import matplotlib.pyplot as plt

    t = np.arange(0.0, 4.0, 0.01)
    odom = _series(t, np.column_stack([0.1 * t, 0 * t, 0.1 + 0 * t, 0 * t, 0 * t]))
    pose_t = np.concatenate([[-5.3], t[::3]])  # a tracker fix 5.3 s before the goal
    pose = _series(pose_t, np.column_stack([0.1 * np.maximum(pose_t, 0), 0 * pose_t]))
    motor = _series(t, np.ones((len(t), 4)))
    weights = _series(t, np.full((len(t), 4), 0.1))
    goal = _series([0.0], [[0.4, 0.0]])
    data = MissionData(Path('b'), odom, pose, goal, weights, motor, Series(), t0=100.0)
    assert time_span(data) == (pytest.approx(0.0), pytest.approx(3.99))
    data.odom = _series(t - 2.0, odom.values)  # ground truth from 2 s before the goal
    assert time_span(data)[0] == pytest.approx(-LEAD_IN_S)
    fig, m = mission_figure(data, title='axes')
    try:
        d, v, xy, w, motors = (fig.axes[i] for i in (0, 1, 3, 2, 4))
        for ax in (v, w, motors):
            assert ax.get_xlim() == pytest.approx(d.get_xlim()), ax.get_title()
        assert d.get_xlim() == pytest.approx(time_span(data))
        assert xy.get_title().startswith('path')
        title = fig._suptitle.get_text()
        assert f'final error {m["final_error_m"] * 100:.2f} cm (last sample)' in title
        assert f'mission time {m["mission_time_s"]:.2f} s (goal to within 2 cm)' in title
    finally:
        plt.close(fig)


def test_the_default_title_names_the_bag_once(mission_bag):
    from glory_bringup.report import mission_figure
    import matplotlib.pyplot as plt

    data = load_mission(mission_bag)
    fig, _ = mission_figure(data)
    try:
        first = fig._suptitle.get_text().splitlines()[0]
        assert first == f'Glory mission report: {mission_bag}'
    finally:
        plt.close(fig)


def test_waypoints_are_judged_at_their_published_positions_and_the_end_against_the_route():
    """A FollowWaypoints goal of two waypoints (its route as the planner published it): the
    first judged by its closest approach and where the ball was when the planner moved on,
    the last by the track's end, its cross-track to the route (10 mm off it on the second
    leg), not to the straight line from the start (24 cm at the corner)."""
    from glory_bringup.report import MissionData, Series
    from glory_common.mission_goals import MissionGoal

    t = np.arange(0.0, 8.0, 0.01)
    x = np.minimum(0.1 * t, 0.4) + 0.01 * np.sin(np.pi * np.clip(t - 4.0, 0.0, 3.0) / 3.0)
    y = np.clip(0.1 * (t - 4.0), 0.0, 0.3)
    odom = _series(t, np.column_stack([x, y, 0 * t, 0 * t, 0 * t]))
    route = ((0.4, 0.0), (0.4, 0.3))
    base = MissionGoal(
        'follow_waypoints', 100 * 10**9, verdict='accepted', waypoints=2, route=route
    )
    goals = (
        replace(base, x=0.4, y=0.0, outcome='passed', end_ns=int(104.1e9), waypoint=0),
        replace(base, x=0.4, y=0.3, outcome='reached', waypoint=1, route_cross_track_m=0.005),
    )
    goal = _series([0.0, 0.0], list(route))
    data = MissionData(Path('b'), odom, Series(), goal, Series(), Series(), Series(), t0=100.0)
    data.goals = goals
    m = mission_metrics(data)
    first, last = m['goals']
    assert first['source'] == 'follow_waypoints waypoint 1/2' and first['goal_m'] == [0.4, 0.0]
    assert first['final_error_m'] < 1e-6 and first['reached'] is True
    assert first['mission_time_s'] == pytest.approx(3.81, abs=0.011)
    assert first['passed_s'] == pytest.approx(4.1)
    assert first['passed_error_m'] == pytest.approx(
        np.hypot(0.01, 0.01 * np.sin(np.pi / 30)), abs=2e-4
    )
    assert 'max_cross_track_m' not in first
    assert last['goal_m'] == [0.4, 0.3] and last['final_error_m'] < 1e-6
    assert last['max_cross_track_m'] == pytest.approx(0.01, abs=1e-4)
    assert last['planner_cross_track_m'] == 0.005
    assert m['goal_m'] == [0.4, 0.3] and m['max_cross_track_m'] == last['max_cross_track_m']


def test_the_cross_track_to_a_route_continues_beyond_its_ends():
    from glory_bringup.goal_metrics import route_cross_track

    route = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    # inside, outside the corner, overshooting the end, before the start, on a vertex
    pts = np.array([[0.5, 0.2], [1.3, 0.5], [1.2, 2.0], [-0.3, -0.4], [1.0, 0.0]])
    want = [0.2, 0.3, 0.2, 0.4, 0.0]
    assert route_cross_track(pts, route, chunk=2) == pytest.approx(want)
    assert route_cross_track(pts[:1], route[:1]) == pytest.approx([np.hypot(0.5, 0.2)])
