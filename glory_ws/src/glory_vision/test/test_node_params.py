"""tracker_node.py parameters as a real process: the shipped params file, int-for-float, and
a bad value, an unknown name or a wrong choice as one line and exit 2 before anything starts."""

from __future__ import annotations

from pathlib import Path

from glory_testing import wait_for
import pytest

pytestmark = pytest.mark.slow

PKG = Path(__file__).resolve().parents[1]
NODE = PKG / 'scripts' / 'tracker_node.py'
PARAMS_FILE = PKG / 'config' / 'tracker.yaml'


def test_node_starts_with_the_shipped_params_file_and_int_for_float(start_node):
    proc = start_node(
        NODE,
        ros_args=['--params-file', str(PARAMS_FILE)],
        params={'source_rate': 30, 'detect.min_coverage': 0.5, 'meas_sigma': 1},
    )
    proc.wait_log('tracker ready', 60)
    proc.signal(2)
    wait_for(lambda: not proc.alive(), 30)
    assert proc.popen.returncode == 0, proc.log()
    assert 'Traceback' not in proc.log()


@pytest.mark.parametrize(
    ('params', 'named'),
    [
        ({'detect.min_coverage': 1.5}, 'detect.min_coverage'),
        ({'diagnostics_period': -1.0}, 'diagnostics_period'),
        ({'diagnostics_period': 0.0}, 'diagnostics_period'),
        ({'image_reliability': 'sometimes'}, 'image_reliability'),
        ({'image_reliable': True}, 'image_reliable'),  # the old name: refused, not ignored
        ({'meas_sigma': 'small'}, 'meas_sigma'),
        ({'stripes.max_incidence_deg': 95.0}, 'stripes.max_incidence_deg'),
        ({'initial_orientation_wxyz': [1.0, 0.0]}, 'initial_orientation_wxyz'),
    ],
)
def test_a_bad_parameter_is_one_line_and_exit_2(start_node, params, named):
    proc = start_node(NODE, params=params)
    wait_for(lambda: not proc.alive(), 60)
    log = proc.log()
    assert proc.popen.returncode == 2, log
    assert 'Traceback' not in log and 'tracker ready' not in log, log
    lines = [ln for ln in log.splitlines() if named in ln]
    assert len(lines) == 1, log
