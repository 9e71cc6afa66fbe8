"""The Foxglove layout of the live view (config/foxglove_layout.json).

One definition, :func:`build_layout`, with the SDK's ``foxglove.layouts`` (that object is what
the SDK's notebook integration takes); :func:`app_layout` turns it into the JSON the Foxglove
app itself exports and reads back with **Layouts -> Import from file** (Lichtblick reads the
same): ``configById`` (each panel's config under an id ``Type!name``, its title as
``foxglovePanelTitle``), ``layout`` (the react-mosaic tree: a panel id, or ``first``,
``second``, ``direction`` and ``splitPercentage``), ``globalVariables``, ``userNodes``,
``playbackConfig``. ``python -m glory_bringup.view.layout > config/foxglove_layout.json`` writes
the file; test_viewer.py checks that the shipped file is what this module builds, and its
structure against that format.

Panels: the camera (JPEG channel of the viewer), the 3D scene (click "Publish pose" to send a
goal on /goal_pose), plots of speed, distance remaining and cross-track (PlannerStatus), of the
four weight positions (WeightState), the planner phase over time, and a Stop button (the
planner's /glory_planner/stop service).

An arena (the viewer with ``arena_robots``): one layout per robot,
``config/foxglove_layout_robotK.json`` (``python -m glory_bringup.view.layout --robot robot2``):
its 3D panel shows every robot and publishes robot K's goals (``/robot2/goal_pose``), its plots,
phase and Stop button are robot K's. A 3D panel's "Publish pose" names one topic, so the robot a
click drives is chosen by the layout: switching robots is one click in Foxglove's Layouts list,
and the plots and the Stop button always belong to the robot the clicks drive (one arena
layout whose publish topic is edited in the panel's settings would leave them another's).
"""

from __future__ import annotations

import argparse
from collections.abc import Iterator
import json
import re
from typing import Any

import foxglove.layouts as fl
from glory_common.arena_names import MAX_ROBOTS, robot_names, robot_topic

from .foxglove_server import STOP_SERVICE

STATUS = '/glory/planner/status'
WEIGHTS = '/glory/weights'
SCENE = '/scene'
GOAL = '/goal_pose'
#: The SDK's panel types and the app's names for them (the ``Type`` of a panel id).
APP_PANEL_TYPES = {
    'Image': 'Image',
    'ThreeDee': '3D',
    'Plot': 'Plot',
    'StateTransitions': 'StateTransitions',
    'ServiceCall': 'CallService',
}
#: What the app writes for a layout without variables, scripts or playback settings.
APP_DEFAULTS = {
    'globalVariables': {},
    'userNodes': {},
    'playbackConfig': {'speed': 1.0},
}


def _topic(robot: str, topic: str) -> str:
    return robot_topic(robot, topic) if robot else topic


def build_layout(robot: str = '') -> fl.Layout:
    """The live-view layout (topic names of the root namespace; ``robot``: an arena robot's,
    ``/robot2/glory/planner/status``, its goals and its stop)."""
    status, weights = _topic(robot, STATUS), _topic(robot, WEIGHTS)
    camera = fl.ImagePanel(
        title='camera',
        config=fl.ImageConfig(image_mode=fl.ImageModeConfig(image_topic='/camera/image_jpeg')),
    )
    scene = fl.ThreeDeePanel(
        title=f'3D (Publish pose = {robot} goal)' if robot else '3D (Publish pose = goal)',
        config=fl.ThreeDeeConfig(
            follow_tf='map',
            fixed_frame='map',
            follow_mode='follow-none',
            publish=fl.ThreeDeePublishSettings(type='pose', pose_topic=_topic(robot, GOAL)),
        ),
    )
    motion = fl.PlotPanel(
        title='speed, distance remaining, cross-track',
        config=fl.PlotConfig(
            paths=[
                fl.PlotSeries(value=f'{status}.speed', label='speed [m/s]'),
                fl.PlotSeries(value=f'{status}.distance_remaining', label='to go [m]'),
                fl.PlotSeries(value=f'{status}.cross_track', label='cross-track [m]'),
            ],
            show_legend=True,
        ),
    )
    weights = fl.PlotPanel(
        title='weight positions [m]',
        config=fl.PlotConfig(
            paths=[
                fl.PlotSeries(value=f'{weights}.position[{i}]', label=f'spoke {i + 1}')
                for i in range(4)
            ],
            show_legend=True,
        ),
    )
    phase = fl.StateTransitionsPanel(
        title='planner phase',
        config=fl.StateTransitionsConfig(
            paths=[fl.StateTransitionsSeries(value=f'{status}.phase', label='phase')]
        ),
    )
    stop = fl.ServiceCallPanel(
        title='stop',
        config=fl.ServiceCallConfig(
            service_name=_topic(robot, STOP_SERVICE),
            request_payload='{}',
            button_text=f'Stop {robot}' if robot else 'Stop the ball',
            button_color='#d03030',
        ),
    )

    def split(direction: str, *parts: tuple[float, object]) -> fl.SplitContainer:
        items = [fl.SplitItem(proportion=p, content=c) for p, c in parts]
        return fl.SplitContainer(direction=direction, items=items)

    left = split('column', (3, camera), (2, scene))
    right = split('column', (2, motion), (2, weights), (1, phase), (1, stop))
    return fl.Layout(content=split('row', (3, left), (2, right)))


def _slug(text: str) -> str:
    return re.sub(r'[^a-z0-9]+', '-', text.lower()).strip('-')


def _app_config(panel: dict[str, Any]) -> dict[str, Any]:
    """A panel's config as the app stores it: its title inside, every plotted path enabled and
    timed by receive time (the app's defaults), the 3D panel showing the scene topic."""
    config = json.loads(json.dumps(panel.get('config', {})))
    if panel.get('title'):
        config['foxglovePanelTitle'] = panel['title']
    for path in config.get('paths', []):
        path.setdefault('timestampMethod', 'receiveTime')
        if panel['panelType'] == 'Plot':
            path.setdefault('enabled', True)
    if panel['panelType'] == 'ThreeDee':
        config.setdefault('topics', {SCENE: {'visible': True}})
    return config


def app_layout(layout: fl.Layout) -> dict[str, Any]:
    """The SDK layout as the app's layout export (module docstring)."""
    config_by_id: dict[str, dict[str, Any]] = {}

    def node(content: dict[str, Any]) -> Any:
        if content['type'] == 'panel':
            kind = APP_PANEL_TYPES[content['panelType']]
            name = _slug(content.get('title') or kind) or 'panel'
            panel_id = f'{kind}!{name}'
            n = 2
            while panel_id in config_by_id:
                panel_id, n = f'{kind}!{name}-{n}', n + 1
            config_by_id[panel_id] = _app_config(content)
            return panel_id
        if content['type'] != 'split':
            raise ValueError(f'layout: a {content["type"]!r} container has no app form here')
        return split(content['direction'], content['items'])

    def split(direction: str, items: list[dict[str, Any]]) -> Any:
        if len(items) == 1:
            return node(items[0]['content'])
        total = sum(float(i['proportion']) for i in items)
        return {
            'first': node(items[0]['content']),
            'second': split(direction, items[1:]),
            'direction': direction,
            'splitPercentage': round(100.0 * float(items[0]['proportion']) / total, 3),
        }

    tree = node(json.loads(layout.to_json())['content'])
    return {'configById': config_by_id, 'layout': tree, **json.loads(json.dumps(APP_DEFAULTS))}


def mosaic_ids(tree: Any) -> Iterator[str]:
    """The panel ids of a react-mosaic tree, left to right."""
    if isinstance(tree, str):
        yield tree
        return
    yield from mosaic_ids(tree['first'])
    yield from mosaic_ids(tree['second'])


def layout_topics(app: dict[str, Any]) -> set[str]:
    """Every topic the app layout's panels read or publish (message paths cut at the field)."""
    topics: set[str] = set()
    for config in app['configById'].values():
        for path in config.get('paths', []):
            topics.add(re.match(r'(/[^.\[]+)', path['value']).group(1))
        if 'imageMode' in config:
            topics.add(config['imageMode']['imageTopic'])
        topics.update(config.get('topics', {}))
        if 'publish' in config:
            topics.add(config['publish']['poseTopic'])
    return topics


def layout_json(robot: str = '') -> str:
    """The app layout as the indented JSON of config/foxglove_layout.json (``robot``:
    config/foxglove_layout_robotK.json)."""
    return json.dumps(app_layout(build_layout(robot)), indent=2) + '\n'


def layout_file_name(robot: str = '') -> str:
    """The shipped layout's file name in config/: ``foxglove_layout_robot2.json``."""
    return f'foxglove_layout_{robot}.json' if robot else 'foxglove_layout.json'


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description='print the Foxglove layout of the live view')
    parser.add_argument(
        '--robot',
        default='',
        choices=robot_names(MAX_ROBOTS),
        help="an arena robot's layout (its goals, plots and stop); default: one robot",
    )
    print(layout_json(parser.parse_args(argv).robot), end='')


if __name__ == '__main__':
    main()
