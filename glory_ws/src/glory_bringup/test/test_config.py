"""Each glory_bringup node's parameter table agrees with its shipped params YAML and core."""

from pathlib import Path

from glory_bringup.view import markers_node, viewer_node
from glory_bringup.view.camera_feed import CameraFeedSettings
from glory_bringup.view.foxglove_server import ViewerServerOptions
from glory_bringup.view.markers import MarkerOptions
from glory_common.params import dataclass_disagreements, table_disagreements
import pytest

CONFIG = Path(__file__).parents[1] / 'config'


@pytest.mark.parametrize(
    ('module', 'yaml_name', 'node_name'),
    [
        (markers_node, 'markers.yaml', 'glory_markers'),
        (viewer_node, 'viewer.yaml', 'glory_viewer'),
    ],
)
def test_table_agrees_with_yaml_and_core(module, yaml_name, node_name):
    assert table_disagreements(module.PARAMS, CONFIG / yaml_name, node_name) == []
    for core in (MarkerOptions, CameraFeedSettings, ViewerServerOptions):
        assert dataclass_disagreements(module.PARAMS, core) == []


def test_a_relayed_stop_waits_longer_than_the_planner_takes_to_answer():
    """ci28: the viewer gave up after 5 s on a stop the planner answered (at rest) after 8 s of
    wall time on a loaded machine. The planner answers failure itself at its
    ``stop_answer_timeout``; the viewer must wait past that by a margin."""
    from glory_planner.node_params import PARAMS as PLANNER_PARAMS

    planner = next(p.default for p in PLANNER_PARAMS if p.name == 'stop_answer_timeout')
    viewer = ViewerServerOptions().stop_answer_wait
    assert viewer >= planner + 2.0, (viewer, planner)
