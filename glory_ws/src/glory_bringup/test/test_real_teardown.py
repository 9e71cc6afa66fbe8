"""Issue 27: ``bringup.py real`` without hardware, 20 times: never a traceback at teardown,
and the closing line names every node that failed and why.

Without a camera the tracker fails (device 0), without a radio key the bridge fails; the
runner then stops the planner and the markers, which may still be importing. Before, one run
of two printed a 20-line ``Fatal Python error: init_import_site ... KeyboardInterrupt`` and
the closing line named only one of the two causes. Each run is a fresh runner on the test's
domain (its HOME has no radio key).
"""

from __future__ import annotations

from pathlib import Path

from glory_testing import wait_for
import pytest

BRINGUP = Path(__file__).parents[1] / 'scripts' / 'bringup.py'
RUNS = 20
BAD = ('Traceback', 'Fatal Python error', 'KeyboardInterrupt', 'Exception ignored')


@pytest.mark.slow
@pytest.mark.timeout(1500)
@pytest.mark.skipif(Path('/dev/video0').exists(), reason='a camera is connected')
def test_real_without_hardware_20_times_never_a_traceback(start_node):
    for k in range(RUNS):
        runner = start_node(BRINGUP, 'real', name=f'real-{k}')
        wait_for(lambda r=runner: not r.alive(), 120, 0.1)
        log = runner.log()
        assert runner.popen.returncode == 1, f'run {k + 1}:\n{log}'
        bad = [ln for ln in log.splitlines() if any(b in ln for b in BAD)]
        assert not bad, f'run {k + 1}: {bad}\n{log}'
        last = log.strip().splitlines()[-1]
        assert 'tracker: exit code 2 (tracker_node.py: ' in last, f'run {k + 1}: {last}'
        assert 'radio_bridge: exit code 2 (radio_bridge_node.py: ' in last, f'run {k + 1}: {last}'
        assert 'key_file' in last and 'could not be opened' in last, f'run {k + 1}: {last}'
        for node in ('planner', 'markers'):
            assert f'bringup: {node}: exit code 0' in log, f'run {k + 1}: {node}\n{log}'
