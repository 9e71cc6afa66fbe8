#!/usr/bin/env python3
"""Run a Glory dynamic-model scenario headless (no ROS): CSV trajectory and optional plot.

Usage: simulate.py --scenario FILE.yaml --out traj.csv [--plot out.png]
CSV columns: t, x, y, qw, qx, qy, qz, wx, wy, wz, w1, w2, w3, w4 (m), energy (J).
Exit code 2 (with a one-line error, no traceback) for a bad scenario or robot file.
"""

import argparse
import math
from pathlib import Path
import sys

from glory_sim.scenario import ScenarioError, load_scenario, plot, run_scenario, write_csv


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--scenario', required=True, help='scenario YAML file')
    ap.add_argument('--out', required=True, help='output trajectory CSV')
    ap.add_argument('--plot', default=None, help='optional PNG: distance, speed, xy path')
    a = ap.parse_args(argv)
    try:
        scn = load_scenario(a.scenario)
    except ScenarioError as exc:
        print(f'simulate.py: error: {exc}', file=sys.stderr)
        return 2
    traj = run_scenario(scn)
    try:
        for out in (a.out, a.plot):  # out/ of a fresh clone does not exist yet
            if out:
                Path(out).parent.mkdir(parents=True, exist_ok=True)
        write_csv(a.out, traj.rows)
        if a.plot:
            plot(a.plot, traj.rows, title=f'{scn.name} ({scn.level})')
    except OSError as exc:
        print(f'simulate.py: error: cannot write output: {exc}', file=sys.stderr)
        return 2
    last = traj.rows[-1]
    x0, y0 = traj.rows[0][1:3]
    print(
        f'{scn.name}: {len(traj.rows) - 1} steps, {scn.duration} s, level {scn.level}; '
        f'final centre ({last[1]:.4f}, {last[2]:.4f}) m, travelled '
        f'{math.hypot(last[1] - x0, last[2] - y0):.4f} m; refused statuses {traj.refused}'
    )
    return 0


if __name__ == '__main__':
    sys.exit(main())
