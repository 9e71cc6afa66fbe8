#!/usr/bin/env python3
"""Camera loss at cruise (issue 13 Sec. 1): how the planner's loss brake stops the ball.

In-process (glory_sim's dynamic model + the tracker model, no ROS; glory_planner.mission):
the Sec. 6.2 mission and seeded `disturbed_spec` robots (3 mm COM offset, floor slopes up to
0.5 deg, 1 % missed steps, +-5 deg heading error, the planner's friction off by +-50 %). The
camera is lost at cruise (every fix dropped for the rest of the run: the tracker killed) or,
with --decoy, every fix is replaced by a stripeless decoy 1 m away of confidence 0.2. Prints
per case, on ground truth: speed at the loss, time and distance to rest (speed < 1 cm/s),
drift after rest (largest displacement from the rest point until the end, which includes the
weights freezing after dead_reckoning_time). Issue 13's targets: 0.25 m, 4 s, 2 cm.

--oracle v,c,d,b is a diagnostic of what limits the stop: at the loss the planner's estimate
of the velocity (v), rolling resistance (c), floor disturbance (d, the floor's pull
M R^2 g_h / I_P under the ball) and COM bias (b) is replaced by the simulator's truth, so the
brake dead-reckons with them (never a figure of the planner: it cannot know them).

Usage: bench/bench_faults.py [--n 8] [--pose-timeout 0.15] [--decoy] [--orientation]
[--oracle v,c,d,b] [--doc docs/planner.md] (about 3 s per case; --doc writes the table
between its markers).
"""

import argparse
from dataclasses import replace
import math
from pathlib import Path

from glory_planner import mission
from glory_planner.estimator import Estimator
from glory_planner.mission import MissionSpec, disturbed_spec, run_mission, stop_figures
from glory_planner.outcomes import Phase
from glory_planner.planner import PlannerConfig
import numpy as np

AFTER = 12.0  # s simulated after the loss
ROOT = Path(__file__).resolve().parents[1]
BEGIN, END = '<!-- bench_faults:begin -->', '<!-- bench_faults:end -->'
HEADER = (
    '| case | robot | speed at loss m/s | time to rest s | distance to rest m '
    '| drift after rest cm |\n|---|---|---|---|---|---|'
)


def loss_time(spec: MissionSpec, cfg: PlannerConfig) -> float | None:
    """0.5 s after the ball first cruises (planner CRUISING) in a loss-free run; None when
    the mission is too short to cruise."""
    r = run_mission(replace(spec, duration=15.0, stop_when_settled=0), cfg)
    k = np.nonzero(r.phase == int(Phase.CRUISING))[0]
    if not len(k):
        return None
    return round(float(r.t[k[0]]) + 0.5, 2)


def install_oracle(parts: set[str], com_offsets: list) -> None:
    """--oracle: the truth replaces the named parts of the estimate when the loss brake
    starts (the planner calls Estimator.set_velocity exactly then)."""
    models = []

    class _Model(mission.Model):
        def __init__(self, *a, **k) -> None:
            super().__init__(*a, **k)
            models.append(self)

    set_velocity = Estimator.set_velocity

    def _set_velocity(est: Estimator, velocity: np.ndarray) -> None:
        m = models[-1]
        rb = est.robot
        if 'v' in parts:
            velocity = np.asarray(m.velocity[:2])
        if 'c' in parts:
            est.x[7] = m.params.rolling_resistance
        if 'd' in parts:
            g = np.asarray(m.gravity_at(*m.position)[:2])
            est.x[8:10] = g * rb.mass * rb.R**2 / rb.inertia_contact
        if 'b' in parts:
            est.x[4:7] = com_offsets[-1]
        set_velocity(est, velocity)

    mission.Model = _Model
    Estimator.set_velocity = _set_velocity


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--n', type=int, default=8, help='seeded disturbed robots')
    ap.add_argument('--pose-timeout', type=float, default=None, help='planner pose_timeout, s')
    ap.add_argument('--decoy', action='store_true', help='low-confidence decoy, not a loss')
    ap.add_argument(
        '--orientation', action='store_true', help="the tracker's stripe orientation too"
    )
    ap.add_argument(
        '--oracle', default='', help='diagnostic: truth for any of v,c,d,b at the loss'
    )
    ap.add_argument('--doc', default='', help='write the table into this markdown file')
    args = ap.parse_args()
    cfg = PlannerConfig() if args.pose_timeout is None else PlannerConfig(
        pose_timeout=args.pose_timeout
    )  # fmt: skip
    cases = [('Sec. 6.2', MissionSpec(goal=(1.6, 2.4)))]
    cases += [(f'disturbed {s}', disturbed_spec(s)) for s in range(1, args.n + 1)]
    cases = [(n, replace(s, orientation=args.orientation)) for n, s in cases]
    com_offsets: list = []
    if args.oracle:
        install_oracle(set(args.oracle.split(',')), com_offsets)
    print(
        (f'ORACLE (truth for {args.oracle} at the loss): ' if args.oracle else '')
        + f'camera {"decoy (confidence 0.2)" if args.decoy else "lost"} at cruise; planner '
        f'pose_timeout {cfg.pose_timeout} s, loss brake {cfg.loss_brake_decel} m/s^2, COM '
        f'<= {cfg.loss_brake_com_max * 1000:g} mm, lowered to {cfg.loss_brake_com_z * 1000:g} mm'
    )
    print(f'{"case":14s} {"t_loss s":>8s} {"v m/s":>6s} {"rest s":>7s} {"dist m":>7s} '
          f'{"drift cm":>8s}  robot')  # fmt: skip
    rows = []
    table = [HEADER]
    for name, spec in cases:
        t_loss = loss_time(spec, cfg)
        if t_loss is None:
            print(f'{name:14s} (goal too close to cruise: skipped)')
            continue
        p = spec.start
        com_offsets.append(np.asarray(spec.com_offset, dtype=float))
        ev = (
            (t_loss, 'decoy', AFTER, p[0] + 0.8, p[1] + 0.6, 0.2)
            if args.decoy
            else (t_loss, 'blackout', AFTER + 1.0)
        )
        r = run_mission(
            replace(spec, events=(ev,), duration=t_loss + AFTER, stop_when_settled=0), cfg
        )
        f = stop_figures(r, t_loss)
        rows.append(f)
        robot = (
            f'COM offset {np.round(np.asarray(spec.com_offset) * 1000, 1).tolist()} mm, '
            f'friction x{spec.friction_factor:g}, slope {math.degrees(spec.floor_max_slope):g}'
            f' deg, missed steps {spec.missed_step_prob:g}'
        )
        print(
            f'{name:14s} {t_loss:8.2f} {f.speed_at_event:6.3f} {f.time_to_rest:7.2f} '
            f'{f.distance_to_rest:7.3f} {f.drift_after_rest * 100:8.1f}  {robot}'
        )
        table.append(
            f'| {name} | {robot} | {f.speed_at_event:.3f} | {f.time_to_rest:.2f} | '
            f'{f.distance_to_rest:.3f} | {f.drift_after_rest * 100:.1f} |'
        )
    if rows:
        d = np.array([f.distance_to_rest for f in rows])
        t = np.array([f.time_to_rest for f in rows])
        w = np.array([f.drift_after_rest for f in rows])
        print(
            f'{len(rows)} cases: distance to rest median {np.median(d):.3f} max {d.max():.3f} m'
            f' (target 0.25); time to rest median {np.median(t):.2f} max {t.max():.2f} s '
            f'(target 4); drift after rest median {np.median(w) * 100:.1f} max '
            f'{w.max() * 100:.1f} cm (target 2)'
        )
    if args.doc:
        doc = Path(args.doc)
        text = doc.read_text()
        i, j = text.index(BEGIN) + len(BEGIN), text.index(END)
        doc.write_text(text[:i] + '\n' + '\n'.join(table) + '\n' + text[j:])
        print(f'table written to {doc}')


if __name__ == '__main__':
    main()
