"""A shipped params file applies to its node under a namespace (the arena's /robotK, --ns).

The files are keyed ``/**/<node name>`` (glory_common.params.node_key); with the bare name
rcl gives the section to ``/glory_planner`` only and a node under ``/robot2`` silently runs
on its built-in defaults. Here a copy of the planner's shipped file with one value changed is
given to a planner under ``/robot2``, and ``ros2 param get`` reads the value back.
"""

from __future__ import annotations

from pathlib import Path

from glory_testing import script_path
import pytest

PLANNER_YAML = Path(script_path('glory_planner', 'planner_node.py')).parents[1] / 'config'


@pytest.mark.slow
def test_a_namespaced_planner_takes_its_shipped_params_file(start_node, ros2, tmp_path):
    text = (PLANNER_YAML / 'planner.yaml').read_text()
    assert '\n    pose_timeout: 0.15 ' in text, 'the shipped value this test changes moved'
    changed = tmp_path / 'planner.yaml'
    changed.write_text(text.replace('\n    pose_timeout: 0.15 ', '\n    pose_timeout: 0.25 '))
    planner = start_node(
        script_path('glory_planner', 'planner_node.py'),
        ros_args=['--params-file', str(changed), '-r', '__ns:=/robot2'],
        name='planner_robot2',
    )
    planner.wait_log('planner ready', 120)
    res = ros2('param', 'get', '/robot2/glory_planner', 'pose_timeout', '--timeout', '30')
    assert res.stdout == 'Double value is: 0.25\n', (res.stdout, res.stderr)
    assert planner.alive(), planner.log()[-2000:]
