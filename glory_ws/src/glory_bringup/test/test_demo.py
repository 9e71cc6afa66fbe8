"""`make demo` end to end: demo.py --mission exp62 reaches (1.6, 2.4) m within 2 cm.

Real processes: recorder, runner with the sim-lockstep graph (simulator, rendered camera,
tracker, planner, markers), goal, live progress, report from the bag. Lockstep wall time
depends on the machine's load (17 s idle, 2-4 min on a busy 2-core machine), so this runs only
with GLORY_TEST_DEMO=1 (`make demo` is the same check).
"""

import os
from pathlib import Path
import re

from glory_testing import SRC
import pytest

DEMO = Path(__file__).parents[1] / 'scripts' / 'demo.py'
NEEDED = [SRC / p / 'scripts' / s for p, s in (('glory_sim', 'sim_node.py'),
          ('glory_vision', 'tracker_node.py'), ('glory_planner', 'planner_node.py'))]  # fmt: skip

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(not all(p.exists() for p in NEEDED), reason='graph nodes not there'),
    pytest.mark.skipif(os.environ.get('GLORY_TEST_DEMO') != '1', reason='GLORY_TEST_DEMO=1'),
]


def test_demo_exp62_reaches_the_goal_and_writes_the_report(start_node, tmp_path):
    out = tmp_path / 'demo'
    demo = start_node(DEMO, '--mission', 'exp62', '--out', str(out), name='demo')
    code = demo.popen.wait(600)
    log = demo.log()
    assert code == 0, log[-4000:]
    error = float(re.search(r'final error ([0-9.]+) cm', log).group(1))
    assert error < 2.0
    assert re.search(r'mission time [0-9.]+ s \(simulated\)', log)
    # The printed mission time agrees with the ground truth in the demo's own bag (issue 11).
    m = re.search(r"bag's ground truth entered .* ([0-9.]+) s after the goal; printed mission "
                  r'time ([0-9.]+) s', log)  # fmt: skip
    assert m, log[-2000:]
    assert abs(float(m.group(1)) - float(m.group(2))) < 0.5
    assert 'REACHED' in log and 'CRUISING' in log  # live phases were printed
    assert (out / 'report.png').stat().st_size > 50_000
    size = sum(f.stat().st_size for f in (out / 'bag').iterdir())
    assert size < 300e6
    print(f'demo: final error {error} cm, bag {size / 1e6:.1f} MB')
