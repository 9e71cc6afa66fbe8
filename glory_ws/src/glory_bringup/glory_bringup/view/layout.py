"""The Foxglove layout of the live view (config/foxglove_layout.json), built with the SDK.

``python -m glory_bringup.view.layout > config/foxglove_layout.json`` writes it; test_viewer.py
checks that the shipped file is what this module builds. Panels: the camera (JPEG channel of
the viewer), the 3D scene following the ball (click "Publish pose" to send a goal on
/goal_pose), plots of speed, distance remaining and cross-track (PlannerStatus), of the four
weight positions (WeightState), the planner phase over time, and a Stop button (the planner's
/glory_planner/stop service).
"""

from __future__ import annotations

import json

import foxglove.layouts as fl

STATUS = '/glory/planner/status'
WEIGHTS = '/glory/weights'


def build_layout() -> fl.Layout:
    """The live-view layout (topic names of the root namespace)."""
    camera = fl.ImagePanel(
        title='camera',
        config=fl.ImageConfig(image_mode=fl.ImageModeConfig(image_topic='/camera/image_jpeg')),
    )
    scene = fl.ThreeDeePanel(
        title='3D (Publish pose = goal)',
        config=fl.ThreeDeeConfig(
            follow_tf='map',
            fixed_frame='map',
            follow_mode='follow-none',
            publish=fl.ThreeDeePublishSettings(type='pose', pose_topic='/goal_pose'),
        ),
    )
    motion = fl.PlotPanel(
        title='speed, distance remaining, cross-track',
        config=fl.PlotConfig(
            paths=[
                fl.PlotSeries(value=f'{STATUS}.speed', label='speed [m/s]'),
                fl.PlotSeries(value=f'{STATUS}.distance_remaining', label='to go [m]'),
                fl.PlotSeries(value=f'{STATUS}.cross_track', label='cross-track [m]'),
            ],
            show_legend=True,
        ),
    )
    weights = fl.PlotPanel(
        title='weight positions [m]',
        config=fl.PlotConfig(
            paths=[
                fl.PlotSeries(value=f'{WEIGHTS}.position[{i}]', label=f'spoke {i + 1}')
                for i in range(4)
            ],
            show_legend=True,
        ),
    )
    phase = fl.StateTransitionsPanel(
        title='planner phase',
        config=fl.StateTransitionsConfig(
            paths=[fl.StateTransitionsSeries(value=f'{STATUS}.phase', label='phase')]
        ),
    )
    stop = fl.ServiceCallPanel(
        title='stop',
        config=fl.ServiceCallConfig(
            service_name='/glory_planner/stop',
            request_payload='{}',
            button_text='Stop the ball',
            button_color='#d03030',
        ),
    )

    def split(direction: str, *parts: tuple[float, object]) -> fl.SplitContainer:
        items = [fl.SplitItem(proportion=p, content=c) for p, c in parts]
        return fl.SplitContainer(direction=direction, items=items)

    left = split('column', (3, camera), (2, scene))
    right = split('column', (2, motion), (2, weights), (1, phase), (1, stop))
    return fl.Layout(content=split('row', (3, left), (2, right)))


def layout_json() -> str:
    """The layout as the indented JSON of config/foxglove_layout.json."""
    return json.dumps(json.loads(build_layout().to_json()), indent=2) + '\n'


if __name__ == '__main__':
    print(layout_json(), end='')
