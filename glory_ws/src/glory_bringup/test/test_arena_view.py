"""The live view of an arena, without ROS processes: the scene of every robot (entity ids,
colours, shared items once), the robots' names refused, and goals per robot from a client
(test_viewer_arena.py runs the node against a real client)."""

from __future__ import annotations

import json
from pathlib import Path

from glory_bringup.view.arena_goals import ArenaGoalGate, goal_topic
from glory_bringup.view.arena_scene import (
    ONE_ROBOT,
    ArenaViewOptions,
    arena_scene,
    bgr_rgba,
    robot_frame,
)
from glory_bringup.view.client_goal import ClientGoal, ClientGoalGate, GoalGateIO, goal_from_json
from glory_bringup.view.scene import STRIPE, ScenePalette, SceneState, SceneStyle
from glory_bringup.view.viewer_params import stripe_colours
from glory_common.params import ParamError
from glory_vision.arena_balls import load_arena_balls
import numpy as np
import pytest

ROBOTS = ('robot1', 'robot2', 'robot3')
FOOTPRINT = np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [2.0, 3.0, 0.0]])


def _make(palette: ScenePalette | None, shared: bool) -> SceneState:
    """A robot's scene as make_scene builds it: the shared items in the first only."""
    style = SceneStyle(arena=(0.0, 0.0, 2.0, 3.0) if shared else None)
    return SceneState(
        style=style, footprint=FOOTPRINT if shared else None, palette=palette or ScenePalette()
    )


def _three_robots():
    view = ArenaViewOptions(arena_robots=ROBOTS)
    scene = arena_scene(view.robots, _make, stripe_colours(view))
    for k, robot in enumerate(ROBOTS):
        s = scene.scene(robot)
        for step in range(3):  # a travelled path of three poses
            assert s.on_pose((0.5 + k + 0.1 * step, 1.0, 0.29), (0.0, 0.0, 0.0, 1.0))
        assert s.on_goal(1.0 + k, 2.5)
        assert s.on_ground_truth((0.5 + k, 1.0, 0.29), (0.0, 0.0, 0.0, 1.0))
    return scene


def test_scene_of_three_robots_prefixes_every_robot_item_and_shares_the_floor_once():
    items = _three_robots().items()
    names = [i.name for i in items]
    for shared in ('arena', 'floor_grid', 'camera_fov'):
        assert names.count(shared) == 1, names
    for robot in ROBOTS:
        own = {n.split('/', 1)[1] for n in names if n.startswith(f'{robot}/')}
        assert own == {
            'ball',
            'stripes',
            'spokes',
            'weights',
            'ghost',
            'goal',
            'planned_line',
            'path',
        }, (robot, own)
    unprefixed = {n for n in names if '/' not in n}
    assert unprefixed == {'arena', 'floor_grid', 'camera_fov'}
    # each robot's ball where its pose put it
    (ball2,) = [i for i in items if i.name == 'robot2/ball']
    assert ball2.shape.centres[0].tolist() == pytest.approx([1.7, 1.0, 0.29])


def test_each_robot_is_drawn_in_its_stripe_colour_of_arena_balls():
    items = _three_robots().items()
    balls = load_arena_balls()
    colours = {}
    for robot in ROBOTS:
        want = bgr_rgba(balls.appearance(robot).stripe_bgr)
        stripes = [i for i in items if i.name == f'{robot}/stripes']
        assert len(stripes) == 2 and all(i.colour == want for i in stripes)
        (path,) = [i for i in items if i.name == f'{robot}/path']
        (goal,) = [i for i in items if i.name == f'{robot}/goal']
        assert (path.colour.r, path.colour.g, path.colour.b) == (want.r, want.g, want.b)
        assert (goal.colour.r, goal.colour.g, goal.colour.b) == (want.r, want.g, want.b)
        colours[robot] = (want.r, want.g, want.b)
    assert len(set(colours.values())) == 3, colours
    # robot2 yellow ([20, 200, 230] BGR): red and green high, blue low
    r, g, b = colours['robot2']
    assert r > 0.8 and g > 0.7 and b < 0.1


def test_one_robot_view_is_the_scene_of_today():
    """No arena: the names, colours and frame of the one-robot view, unchanged."""
    view = ArenaViewOptions()
    assert view.robots == ONE_ROBOT and robot_frame('') == 'base_link'
    scene = arena_scene(view.robots, _make, stripe_colours(view))
    alone = _make(None, True)
    for s in (scene.scene(''), alone):
        s.on_pose((1.0, 2.0, 0.29), (0.0, 0.0, 0.0, 1.0))
        s.on_goal(0.5, 0.5)
    got = [(i.name, i.index, i.colour) for i in scene.items()]
    assert got == [(i.name, i.index, i.colour) for i in alone.items()]
    assert [i.colour for i in scene.items() if i.name == 'stripes'] == [STRIPE, STRIPE]
    assert robot_frame('robot3') == 'robot3/base_link'


@pytest.mark.parametrize(
    ('robots', 'words'),
    [
        (('robot1', 'robot1'), "'robot1' given twice"),
        (('robot0',), "'robot0' is no robot name"),
        (('Robot2',), "'Robot2' is no robot name"),
        (('robot1', 'robot2', 'robot3', 'robot4', 'robot5'), 'at most 4'),
    ],
)
def test_bad_arena_robots_are_one_line(robots, words):
    with pytest.raises(ParamError) as err:
        ArenaViewOptions(arena_robots=robots)
    text = str(err.value)
    assert text.startswith('arena_robots') and words in text and '\n' not in text


def test_a_robot_the_appearances_do_not_describe_is_one_line():
    with pytest.raises(ParamError, match="'robot7': no such robot in the arena"):
        stripe_colours(ArenaViewOptions(arena_robots=('robot1', 'robot7')))
    with pytest.raises(ParamError, match='not found'):
        stripe_colours(ArenaViewOptions(arena_robots=('robot1',), arena_balls_file='/no/file'))


# ----------------------------------------------------------------------------- client goals


class Outlet:
    """One robot's side of the gate: its planner subscribed, what was published to it."""

    def __init__(self) -> None:
        self.published: list[ClientGoal] = []


class Clients:
    """What every gate said to the clients and the log."""

    def __init__(self) -> None:
        self.told: list[tuple[str, str]] = []
        self.warns: list[str] = []
        self.infos: list[str] = []

    def io(self, outlet: Outlet) -> GoalGateIO:
        return GoalGateIO(
            decode_cdr=lambda data: goal_from_json(data),
            subscribers=lambda: 1,
            publish=outlet.published.append,
            now_ns=lambda: 5_000_000_000,
            tell_clients=lambda text, key: self.told.append((text, key)),
            info=self.infos.append,
            warn=self.warns.append,
            warn_throttled=self.warns.append,
            monotonic=lambda: 0.0,
            sleep=lambda dt: None,
        )


def _arena_gate(robots=('robot1', 'robot2')):
    clients, outlets = Clients(), {r: Outlet() for r in robots}
    gates = {r: ClientGoalGate(goal_topic(r), clients.io(outlets[r])) for r in robots}
    return ArenaGoalGate(gates, clients.io(outlets[robots[0]])), outlets, clients


POSE = 'geometry_msgs/msg/PoseStamped'


def test_a_goal_per_robot_reaches_that_robot_only():
    gate, outlets, _ = _arena_gate()
    assert goal_topic('robot2') == '/robot2/goal_pose'
    assert gate.advertise(1, 1, '/robot1/goal_pose', POSE, 'json')
    assert gate.advertise(1, 2, '/robot2/goal_pose', POSE, 'json')
    g2 = gate.message(1, 2, b'{"pose": {"position": {"x": 1.5, "y": 0.5}}}')
    g1 = gate.message(1, 1, b'{"pose": {"position": {"x": 0.25, "y": 2.0}}}')
    assert g2 == ClientGoal('map', 5_000_000_000, (1.5, 0.5, 0.0))
    assert outlets['robot2'].published == [g2] and outlets['robot1'].published == [g1]
    assert gate.snapshot() == {'goals_published': 2, 'goals_refused': 0, 'publish_refused': 0}
    gate.unadvertise(1, 2)
    assert gate.message(1, 2, b'{"pose": {}}') is None
    assert len(outlets['robot2'].published) == 1 and gate.snapshot()['publish_refused'] == 1


@pytest.mark.parametrize(
    ('topic', 'why'),
    [('/robot7/goal_pose', 'is no robot of it'), ('/goal_pose', 'names no robot in an arena')],
)
def test_a_goal_for_no_robot_of_the_arena_is_refused_naming_the_robots(topic, why):
    gate, outlets, clients = _arena_gate()
    assert not gate.advertise(3, 4, topic, POSE, 'json')
    assert gate.message(3, 4, b'{"pose": {"position": {"x": 1.0, "y": 1.0}}}') is None
    assert not any(o.published for o in outlets.values())
    assert gate.snapshot() == {'goals_published': 0, 'goals_refused': 0, 'publish_refused': 2}
    (text, key) = clients.told[0]
    assert key == 'refused-(3, 4)' and '\n' not in text
    assert f'may not publish {topic}' in text and why in text
    assert 'robot1, robot2' in text and '/robot1/goal_pose or /robot2/goal_pose' in text


def test_a_robots_goal_is_checked_as_for_one_robot():
    gate, outlets, clients = _arena_gate()
    assert not gate.advertise(1, 1, '/robot2/goal_pose', 'geometry_msgs/msg/Pose', 'json')
    assert gate.advertise(1, 2, '/robot2/goal_pose', POSE, 'json')
    assert gate.message(1, 2, b'{"pose": {"position": {"x": NaN, "y": 1}}}') is None
    assert gate.message(1, 2, b'{not json') is None
    assert not outlets['robot2'].published
    assert gate.snapshot() == {'goals_published': 0, 'goals_refused': 2, 'publish_refused': 1}
    texts = [t for t, k in clients.told if k == 'goal']
    assert 'not finite' in texts[0] and 'not JSON' in texts[1]


# ----------------------------------------------------------------------------- layouts


@pytest.mark.parametrize('robot', ['robot1', 'robot2', 'robot3', 'robot4'])
def test_each_robots_shipped_layout_drives_that_robot(robot):
    """config/foxglove_layout_robotK.json: what layout.py builds; its 3D panel publishes robot
    K's goals, its plots and Stop are robot K's, and it reads no other robot's topic."""
    from glory_bringup.view.layout import layout_file_name, layout_json, layout_topics

    config = Path(__file__).parents[1] / 'config'
    text = (config / layout_file_name(robot)).read_text()
    assert text == layout_json(robot), (
        f'regenerate: python -m glory_bringup.view.layout --robot {robot}'
    )
    app = json.loads(text)
    (scene,) = [c for i, c in app['configById'].items() if i.startswith('3D!')]
    assert scene['publish'] == {'type': 'pose', 'poseTopic': f'/{robot}/goal_pose'}
    (stop,) = [c for i, c in app['configById'].items() if i.startswith('CallService!')]
    assert stop['serviceName'] == f'/{robot}/glory_planner/stop'
    assert layout_topics(app) == {
        '/camera/image_jpeg',
        '/scene',
        f'/{robot}/goal_pose',
        f'/{robot}/glory/planner/status',
        f'/{robot}/glory/weights',
    }


# ----------------------------------------------------------------------------- the profile


def test_the_arena_profile_runs_one_viewer_of_every_robot_and_markers_per_robot_on_demand():
    from glory_bringup.command_lines import LaunchOptions, build_commands
    from glory_bringup.profiles import load_profiles, parse_variables

    arena = load_profiles()['arena']

    def commands(*sets):
        options = LaunchOptions(variables=parse_variables(list(sets), arena))
        return {c.name: c for c in build_commands(arena, options, check_files=False)}

    off = commands('robots=2')
    assert not any(n == 'viewer' or n.endswith('.markers') for n in off), list(off)
    on = commands('robots=2', 'viewer=on', 'markers=on')
    viewer = on['viewer']
    argv = ' '.join(viewer.argv)
    assert viewer.argv[1].endswith('glory_bringup/scripts/viewer_node.py')
    assert "arena_robots:=['robot1', 'robot2']" in argv and 'use_sim_time:=true' in argv
    assert '__ns:=' not in argv and viewer.on_exit == 'ignore'  # shared: no namespace
    assert viewer.scheduling.nice == 10 and viewer.node == '/glory_viewer'
    for robot in ('robot1', 'robot2'):
        markers = on[f'{robot}.markers']
        assert f'__ns:=/{robot}' in markers.argv and markers.node == f'/{robot}/glory_markers'
        assert markers.scheduling.nice == 10
