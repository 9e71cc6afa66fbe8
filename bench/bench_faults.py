#!/usr/bin/env python3
"""Camera loss at cruise (issue 13 Sec. 1): how the planner's loss brake stops the ball.

In-process (glory_sim's dynamic model + the tracker model, no ROS; glory_planner.mission):
the Sec. 6.2 mission and seeded `disturbed_spec` robots (3 mm COM offset, floor slopes up to
0.5 deg, 1 % missed steps, +-5 deg heading error, the planner's friction off by +-50 %). The
camera is lost at cruise (every fix dropped for the rest of the run: the tracker killed) or,
with --decoy, every fix is replaced by a stripeless decoy 1 m away of confidence 0.2. Prints
per case, on ground truth: speed at the loss, time and distance to rest (speed < 1 cm/s),
drift after rest (largest displacement from the rest point until the end, which includes the
weights freezing after dead_reckoning_time), and beside the distance the fastest brake the
steppers allow from that speed (bench_brake_bound.bound: worst slew, the cruise COM 4.5 mm
low, 0.15 s reaction) and the ratio. Issue 24's targets: within 1.1 x that bound, 4 s, 2 cm.

--oracle v,c,d,b is a diagnostic of what limits the stop: at the loss the planner's estimate
of the velocity (v), rolling resistance (c), floor disturbance (d, the floor's pull
M R^2 g_h / I_P under the ball) and COM bias (b) is replaced by the simulator's truth, so the
brake dead-reckons with them (never a figure of the planner: it cannot know them).

--set NAME=VALUE (repeatable) runs with another PlannerConfig field, a nested one as
estimator.NAME or closed_loop.NAME (e.g. closed_loop.cruise_speed_max=0.18: the top speed
at which the distance target is met); --after-cruise S moves the loss later into the cruise
(the estimate has learnt longer); --friction-factor 1 gives every disturbed robot a planner
whose friction is the true one (as after mission.py fit) instead of +-50 % off; --cases 0,4
runs only those (0 = Sec. 6.2).

Usage: bench/bench_faults.py [--n 8] [--pose-timeout 0.15] [--decoy] [--orientation]
[--oracle v,c,d,b] [--set NAME=VALUE] [--after-cruise 0.5] [--friction-factor F]
[--cases I,J]
[--doc docs/planner.md] (about 3 s per case; --doc writes the table between its markers).
"""

import argparse
from dataclasses import replace
import math
from pathlib import Path

from bench_brake_bound import bound  # the fastest brake the steppers allow (worst slew)
from glory_planner import mission
from glory_planner.estimator import Estimator
from glory_planner.mission import (
    Blackout,
    Decoy,
    MissionSpec,
    disturbed_spec,
    run_mission,
)
from glory_planner.mission_figures import stop_figures
from glory_planner.outcomes import Phase
from glory_planner.planner import PlannerConfig
import numpy as np

AFTER = 12.0  # s simulated after the loss
ROOT = Path(__file__).resolve().parents[1]
BEGIN, END = '<!-- bench_faults:begin -->', '<!-- bench_faults:end -->'
HEADER = (
    '| case | robot | speed at loss m/s | time to rest s | distance to rest m '
    '| bound m (ratio) | drift after rest cm |\n|---|---|---|---|---|---|---|'
)
RATIO = 1.1  # issue 24: at rest within 1.1 x the bound (bench_brake_bound.bound, worst slew)


def loss_time(spec: MissionSpec, cfg: PlannerConfig, after: float = 0.5) -> float | None:
    """``after`` s (0.5) after the ball first cruises (planner CRUISING) in a loss-free run;
    None when the mission is too short to cruise or no longer drives then."""
    r = run_mission(replace(spec, duration=15.0, stop_when_settled=0), cfg)
    k = np.nonzero(r.phase == int(Phase.CRUISING))[0]
    if not len(k):
        return None
    t = round(float(r.t[k[0]]) + after, 2)
    i = min(int(np.searchsorted(r.t, t)), len(r.t) - 1)
    driving = (Phase.ACCELERATING, Phase.CRUISING, Phase.DECELERATING)
    return t if r.phase[i] in driving else None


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


def with_setting(cfg: PlannerConfig, item: str) -> PlannerConfig:
    """cfg with one field set from 'name=value' (a nested one as 'estimator.name')."""
    name, _, value = item.partition('=')
    *outer, field = name.strip().split('.')
    if len(outer) > 1 or not value:
        raise SystemExit(f'--set {item!r}: expected NAME=VALUE or SECTION.NAME=VALUE')
    section = getattr(cfg, outer[0]) if outer else cfg
    if not hasattr(section, field):
        raise SystemExit(f'--set {item!r}: {type(section).__name__} has no field {field!r}')
    old = getattr(section, field)
    if isinstance(old, bool):
        new = value.strip().lower() in ('1', 'true', 'yes')
    elif isinstance(old, (int, float)):
        new = type(old)(float(value))
    elif isinstance(old, str):
        new = value
    else:
        raise SystemExit(f'--set {item!r}: only numbers, booleans and text can be set here')
    section = replace(section, **{field: new})
    return replace(cfg, **{outer[0]: section}) if outer else section


def fitted(
    spec: MissionSpec, cfg: PlannerConfig, bias_prior: float = 0.001, friction_rel: float = 0.05
) -> tuple[MissionSpec, PlannerConfig]:
    """The robot after `mission.py fit` (glory_sim.fit.override's planner block): the
    planner's rolling resistance the true one, its prior std ``friction_rel`` of it (3 x the
    fit's stated std, at least 5 %), the COM-bias prior at the true offset with std
    ``bias_prior`` (3 x the fit's, at least 1 mm); no floor gradient (the bench's floors are
    fields: a fitted constant slope says nothing of the slope where the ball stops)."""
    est = replace(
        cfg.estimator,
        bias_prior_mean=tuple(spec.world.com_offset),
        bias_prior=bias_prior,
        friction_prior_rel=friction_rel,
    )
    return replace(spec, friction_factor=1.0), replace(cfg, estimator=est)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--n', type=int, default=8, help='seeded disturbed robots')
    ap.add_argument(
        '--fitted',
        action='store_true',
        help="every robot as after mission.py fit (the planner's priors: fitted())",
    )
    ap.add_argument('--pose-timeout', type=float, default=None, help='planner pose_timeout, s')
    ap.add_argument('--decoy', action='store_true', help='low-confidence decoy, not a loss')
    ap.add_argument(
        '--orientation', action='store_true', help="the tracker's stripe orientation too"
    )
    ap.add_argument(
        '--oracle', default='', help='diagnostic: truth for any of v,c,d,b at the loss'
    )
    ap.add_argument(
        '--set',
        action='append',
        default=[],
        metavar='NAME=VALUE',
        help='a PlannerConfig field (estimator.x, closed_loop.x for the nested ones)',
    )
    ap.add_argument(
        '--after-cruise', type=float, default=0.5, help='loss this long after the first cruise, s'
    )
    ap.add_argument(
        '--friction-factor',
        type=float,
        default=None,
        help="the planner's friction / the true one on every disturbed robot (1: calibrated)",
    )
    ap.add_argument('--cases', default='', help='case indices (0: Sec. 6.2), e.g. 0,4')
    ap.add_argument('--doc', default='', help='write the table into this markdown file')
    args = ap.parse_args()
    cfg = (
        PlannerConfig()
        if args.pose_timeout is None
        else PlannerConfig(pose_timeout=args.pose_timeout)
    )
    for item in args.set:
        cfg = with_setting(cfg, item)
    cases = [('Sec. 6.2', MissionSpec(goal=(1.6, 2.4)))]
    over = {} if args.friction_factor is None else {'friction_factor': args.friction_factor}
    cases += [(f'disturbed {s}', disturbed_spec(s, **over)) for s in range(1, args.n + 1)]
    cases = [
        (n, replace(s, camera=replace(s.camera, orientation=args.orientation))) for n, s in cases
    ]
    if args.cases:
        keep = {int(c) for c in args.cases.split(',')}
        cases = [c for i, c in enumerate(cases) if i in keep]
    com_offsets: list = []
    if args.oracle:
        install_oracle(set(args.oracle.split(',')), com_offsets)
    print(
        (f'ORACLE (truth for {args.oracle} at the loss): ' if args.oracle else '')
        + f'camera {"decoy (confidence 0.2)" if args.decoy else "lost"} at cruise; planner '
        f'pose_timeout {cfg.pose_timeout} s, loss brake {cfg.loss_brake_decel} m/s^2, COM '
        f'<= {cfg.loss_brake_com_max * 1000:g} mm, lowered to {cfg.loss_brake_com_z * 1000:g} mm'
    )
    print(
        f'{"case":14s} {"t_loss s":>8s} {"v m/s":>6s} {"rest s":>7s} {"dist m":>7s} '
        f'{"bound m":>7s} {"ratio":>5s} {"drift cm":>8s}  robot'
    )
    rows = []
    table = [HEADER]
    base = cfg
    for name, spec in cases:
        spec, cfg = fitted(spec, base) if args.fitted else (spec, base)
        t_loss = loss_time(spec, cfg, args.after_cruise)
        if t_loss is None:
            print(f'{name:14s} (no cruise, or not driving {args.after_cruise:g} s in: skipped)')
            continue
        p = spec.start
        com_offsets.append(np.asarray(spec.world.com_offset, dtype=float))
        ev = (
            Decoy(t_loss, AFTER, p[0] + 0.8, p[1] + 0.6, 0.2)
            if args.decoy
            else Blackout(t_loss, AFTER + 1.0)
        )
        r = run_mission(
            replace(spec, events=(ev,), duration=t_loss + AFTER, stop_when_settled=0), cfg
        )
        f = stop_figures(r, t_loss)
        b = float(bound(f.speed_at_event)[0])
        rows.append((f, b))
        w = spec.world
        robot = (
            f'COM offset {np.round(np.asarray(w.com_offset) * 1000, 1).tolist()} mm, '
            f'friction x{spec.friction_factor:g}, slope {math.degrees(w.floor_max_slope):g}'
            f' deg, missed steps {w.missed_step_prob:g}'
        )
        print(
            f'{name:14s} {t_loss:8.2f} {f.speed_at_event:6.3f} {f.time_to_rest:7.2f} '
            f'{f.distance_to_rest:7.3f} {b:7.3f} {f.distance_to_rest / b:5.2f} '
            f'{f.drift_after_rest * 100:8.1f}  {robot}'
        )
        table.append(
            f'| {name} | {robot} | {f.speed_at_event:.3f} | {f.time_to_rest:.2f} | '
            f'{f.distance_to_rest:.3f} | {b:.3f} ({f.distance_to_rest / b:.2f}) | '
            f'{f.drift_after_rest * 100:.1f} |'
        )
    if rows:
        d = np.array([f.distance_to_rest for f, _ in rows])
        q = d / np.array([b for _, b in rows])
        t = np.array([f.time_to_rest for f, _ in rows])
        w = np.array([f.drift_after_rest for f, _ in rows])
        n = len(rows)
        print(
            f'{n} cases: distance to rest median {np.median(d):.3f} max {d.max():.3f} m, '
            f'/ bound median {np.median(q):.2f} max {q.max():.2f} ({int(np.sum(q <= RATIO))} '
            f'of {n} within {RATIO:g} x); time to rest median {np.median(t):.2f} max '
            f'{t.max():.2f} s ({int(np.sum(t <= 4.0))} of {n} within 4 s); drift after rest '
            f'median {np.median(w) * 100:.1f} max {w.max() * 100:.1f} cm '
            f'({int(np.sum(w < 0.02))} of {n} under 2 cm); all three in '
            f'{int(np.sum((q <= RATIO) & (t <= 4.0) & (w < 0.02)))} of {n}'
        )
    if args.doc:
        doc = Path(args.doc)
        text = doc.read_text()
        i, j = text.index(BEGIN) + len(BEGIN), text.index(END)
        doc.write_text(text[:i] + '\n' + '\n'.join(table) + '\n' + text[j:])
        print(f'table written to {doc}')


if __name__ == '__main__':
    main()
