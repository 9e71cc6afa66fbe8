#!/usr/bin/env python3
"""How still can a ball stopped without a camera stay? A bound on the drift after rest.

A stop without fixes (the camera-loss brake, or the stop sequence the robot runs when the
planner or the link dies) ends with the weights holding the centre of mass (COM) a depth a
below the centre, placed so that the ESTIMATED COM is straight over the contact point. The
ball is then a pendulum: it settles where the TRUE COM hangs straight down, i.e. it rolls
until its body has turned the horizontal error e of the COM (the equilibrium's error, as a
COM offset) under the centre, a distance about R e / a (R the radius). e is what the
planner cannot know at the loss, in COM metres:

- the COM bias and the floor pull the estimator cannot separate: at a steady cruise it sees
  one along-track balance G (h + b) + d = k v, and the rolling resistance k's share of it
  vanishes at rest (docs/planner.md, Faults); the estimator states this uncertainty: the
  covariance of R_h b + d / G (b the body COM bias, d the floor disturbance, G = M g R /
  I_P) at the loss;
- the floor's slope where the ball comes to rest, which it has not rolled over yet: a slope
  alpha pulls like a COM R alpha uphill, and the bench's floors (glory_sim's field: 0.5 deg,
  four sinusoids of 0.5-1.5 m wavelength) change under the 0.15-0.30 m of a brake.

Sections: 1. the pendulum on glory_sim's model (a COM offset e at rest, depth a: where it
settles, against R e / a); 2. the floor field's change over a braking distance (Monte Carlo
over seeded floors, positions and headings); 3. the estimator's stated sigma of e at the
camera loss of bench_faults.py's cases (the planner's priors, and the fitted robot: the COM
bias and rolling resistance known, as after `mission.py fit`); 4. the bound: the 2-sigma
half-width 2 R sigma / a against issue 24's 2 cm, for the rest depths the planner uses and
the deepest the weights reach. Claimed only what is within target at 2 sigma.

Usage: bench/bench_rest_bound.py [--n 8] [--floors 300]
"""

from __future__ import annotations

import argparse
from dataclasses import replace
import math

from bench_faults import fitted as faults_fitted
from bench_faults import loss_time
from glory_common.rotations import quat_wxyz_rotate_inverse
from glory_planner.estimator import IB, ID, Estimator
from glory_planner.mission import Blackout, Mission, MissionSpec, disturbed_spec
from glory_planner.planner import PlannerConfig
from glory_planner.robot import RobotConstants
from glory_sim.model import Disturbances, FloorField, Model
import numpy as np

TARGET = 0.02  # m, issue 24: drift after rest
SLOPE = math.radians(0.5)  # the bench robots' floor (disturbed_spec)
DEPTHS = (0.006, 0.009, 0.013)  # m: stop sequence, loss brake, the loss brake's range end


def pendulum(rb: RobotConstants, depth: float, error: float) -> float:
    """Distance (m) the model's ball at rest, COM ``depth`` (m) straight below the centre,
    rolls to its new rest when its COM moves ``error`` (m) horizontally (a COM bias it does
    not know): glory_sim's Model, weights frozen, until still."""
    p = rb.params
    target = np.array([0.0, 0.0, -depth])
    mid = np.full(4, rb.step_mid)
    steps = mid + np.linalg.pinv(rb.com_per_step) @ (target - rb.com_body(mid))
    m = Model(p, steps=tuple(int(round(s)) for s in steps))
    for _ in range(3000):  # settle the rounding's offset first
        m.step()
    x0 = np.array(m.position)
    off = quat_wxyz_rotate_inverse(m.quat, (error, 0.0, 0.0))  # along map x, body frame
    m2 = Model(
        p,
        quat=m.quat,
        position=m.position,
        steps=m.steps,
        disturbances=Disturbances(com_offset=tuple(float(c) for c in off)),
    )
    for _ in range(4000):
        m2.step()
    return float(np.hypot(*(np.array(m2.position) - x0)))


def floor_change(R: float, distance: float, n: int, seed: int = 0) -> np.ndarray:
    """The change (n, 2) of the floor's pull as a COM offset, R (grad h(end) - grad h(start))
    m, along a straight roll of ``distance`` m (components along and across it), over ``n``
    seeded floors of the bench's field (0.5 deg, 1 m wavelength, 4 components) at random
    places and headings."""
    rng = np.random.default_rng(seed)
    out = np.empty((n, 2))
    for i in range(n):
        f = FloorField(SLOPE, 1.0, 4, int(rng.integers(1_000_000)))
        p = rng.uniform(-1.0, 3.0, 2)
        a = rng.uniform(0.0, 2.0 * math.pi)
        u = np.array([math.cos(a), math.sin(a)])
        d = R * (np.array(f.slope(*(p + distance * u))) - np.array(f.slope(*p)))
        out[i] = (d @ u, d @ np.array([-u[1], u[0]]))
    return out


def estimate_at_loss(spec: MissionSpec, cfg: PlannerConfig) -> tuple[float, float] | None:
    """The estimator's stated sigma (m) of the equilibrium's COM error R_h b + d / G along
    and across the motion when the camera-loss brake starts (bench_faults.py's loss)."""
    t_loss = loss_time(spec, cfg)
    if t_loss is None:
        return None
    seen: list = []
    set_velocity = Estimator.set_velocity

    def record(est: Estimator, v: np.ndarray) -> None:
        seen.append((est.P.copy(), est.R.copy(), np.asarray(v, dtype=float).copy()))
        set_velocity(est, v)

    Estimator.set_velocity = record
    try:
        m = Mission(replace(spec, events=(Blackout(t_loss, 2.0),), duration=t_loss + 0.5), cfg)
        m.run()
    finally:
        Estimator.set_velocity = set_velocity
    P, Re, v = seen[0]
    return _sigma_e(P, Re, v, m.planner.robot.accel_gain())


def estimate_at(spec: MissionSpec, cfg: PlannerConfig, t: float) -> tuple[float, float]:
    """The estimator's stated sigma (m) of the equilibrium's COM error along and across the
    motion at ``t`` s of the mission (where bench_stop_sequence.py's planner dies)."""
    m = Mission(replace(spec, duration=t, stop_when_settled=0), cfg)
    m.run()
    est = m.planner.est
    return _sigma_e(est.P, est.R, est.velocity, est.G)


def _sigma_e(P: np.ndarray, Re: np.ndarray, v: np.ndarray, G: float) -> tuple[float, float]:
    """sigma (m) of R_h b + d / G along and across the velocity ``v`` from the covariance P."""
    J = np.zeros((2, P.shape[0]))
    J[:, IB : IB + 3] = Re[:2]
    J[:, ID : ID + 2] = np.eye(2) / G
    S = J @ P @ J.T
    u = v / max(float(np.hypot(*v)), 1e-9)
    n = np.array([-u[1], u[0]])
    return math.sqrt(float(u @ S @ u)), math.sqrt(float(n @ S @ n))


def fitted(spec: MissionSpec, cfg: PlannerConfig) -> tuple[MissionSpec, PlannerConfig]:
    """The robot after `mission.py fit` as phase A assumed it (bench_faults.fitted): the
    planner's rolling resistance the true one (2 % sigma) and the COM bias known (0.2 mm
    sigma; the fit states 0.007 mm on its excitation mission)."""
    return faults_fitted(spec, cfg, bias_prior=0.0002, friction_rel=0.02)


def known_floor(spec: MissionSpec, cfg: PlannerConfig) -> tuple[MissionSpec, PlannerConfig]:
    """The fitted robot on a floor known to be level (what a floor map gives): the floor
    disturbance's prior and walk near zero."""
    spec, cfg = fitted(spec, cfg)
    est = replace(cfg.estimator, disturbance_prior=0.002, disturbance_walk=1e-4)
    return spec, replace(cfg, estimator=est)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--n', type=int, default=8, help="bench_faults.py's disturbed robots")
    ap.add_argument('--floors', type=int, default=300, help='seeded floors per distance')
    args = ap.parse_args()
    rb = RobotConstants.from_params()
    R = rb.R
    reach = rb.rho * rb.weight_mass / rb.mass * 0.5 * (rb.params.travel_max - rb.params.travel_min)
    depths = (*DEPTHS, reach)
    print(
        f'R = {R} m; the deepest COM the weights reach in every orientation {reach * 1e3:.1f} mm'
    )
    print('\n## 1. The pendulum on the model: a COM error e at rest, depth a\n')
    print('| a mm | e mm | rolled to the new rest cm | R e / a cm |\n|---|---|---|---|')
    for a in (0.006, 0.009):
        for e in (0.0003, 0.001):
            print(
                f'| {a * 1e3:g} | {e * 1e3:g} | {pendulum(rb, a, e) * 100:.2f} | '
                f'{R * e / a * 100:.2f} |'
            )
    print('\n## 2. The floor under the brake (0.5 deg field), as a COM offset R d(grad h)\n')
    print('| distance m | along: rms / p95 mm | across: rms / p95 mm |\n|---|---|---|')
    floor_rms = {}
    for L in (0.15, 0.20, 0.25, 0.30):
        c = floor_change(R, L, args.floors)
        rms = np.sqrt(np.mean(c * c, axis=0))
        p95 = np.percentile(np.abs(c), 95, axis=0)
        floor_rms[L] = rms
        print(
            f'| {L:.2f} | {rms[0] * 1e3:.2f} / {p95[0] * 1e3:.2f} | '
            f'{rms[1] * 1e3:.2f} / {p95[1] * 1e3:.2f} |'
        )
    print('\n## 3. The estimator at the camera loss: stated sigma of e (along / across), mm\n')
    print(
        '| case | planner priors | fitted robot | fitted robot, floor known level |'
        '\n|---|---|---|---|'
    )
    cases = [('Sec. 6.2', MissionSpec())]
    cases += [(f'disturbed {s}', disturbed_spec(s)) for s in range(1, args.n + 1)]
    cfg = PlannerConfig()
    sig = {'priors': [], 'fitted': [], 'known': [], 'death': []}
    for name, spec in cases:
        a = estimate_at_loss(spec, cfg)
        b = estimate_at_loss(*fitted(spec, cfg))
        if a is None or b is None:
            continue
        sig['priors'].append(a)
        sig['fitted'].append(b)
        k = ''
        level = spec.world.floor_max_slope == 0.0 and spec.world.floor_tilt is None
        if level:  # a level floor: a map says so
            c = estimate_at_loss(*known_floor(spec, cfg))
            sig['known'].append(c)
            k = f'{c[0] * 1e3:.2f} / {c[1] * 1e3:.2f}'
        print(
            f'| {name} | {a[0] * 1e3:.2f} / {a[1] * 1e3:.2f} | '
            f'{b[0] * 1e3:.2f} / {b[1] * 1e3:.2f} | {k or "(a 0.5 deg field)"} |'
        )
    print(
        "\n## 3b. The same at bench_stop_sequence.py's planner deaths (Sec. 6.2 at 5 / 7.4 / "
        '9.25 s; the disturbed robots at 6 s), mm\n'
    )
    print('| case | planner priors | fitted robot |\n|---|---|---|')
    for name, spec, t in (
        *((f'Sec. 6.2 at {t:g} s', MissionSpec(), t) for t in (5.0, 7.4, 9.25)),
        *((f'disturbed seed {s} at 6 s', disturbed_spec(s), 6.0) for s in (1, 4)),
    ):
        a = estimate_at(spec, cfg, t)
        b = estimate_at(*fitted(spec, cfg), t)
        sig['death'].append(a[0])
        print(
            f'| {name} | {a[0] * 1e3:.2f} / {a[1] * 1e3:.2f} | '
            f'{b[0] * 1e3:.2f} / {b[1] * 1e3:.2f} |'
        )
    print('\n## 4. The bound: 2-sigma half-width of the rest point, 2 R sigma / a, cm\n')
    print(
        f'Within {TARGET * 100:g} cm at 2 sigma needs sigma <= {TARGET / (2 * R) * 1e3:.4f} x a: '
        + ', '.join(f'{TARGET / (2 * R) * a * 1e3:.2f} mm at a = {a * 1e3:.1f} mm' for a in depths)
        + '\n'
    )
    print(
        '| source of e | sigma mm (along) | '
        + ' | '.join(f'a = {a * 1e3:.1f} mm' for a in depths)
        + ' |'
    )
    print('|---|---|' + '---|' * len(depths))
    fl = floor_rms[0.25][0]
    rows = [('floor under a 0.25 m brake (field, rms)', fl)]
    for key, label in (('priors', 'planner priors'), ('fitted', 'fitted robot')):
        s = np.array([x[0] for x in sig[key]])
        rows.append((f'{label}: estimator (median)', float(np.median(s))))
        rows.append((f'{label}: estimator + floor (median)', float(np.median(np.hypot(s, fl)))))
    rows.append(('planner priors at a planner death (median)', float(np.median(sig['death']))))
    if sig['known']:
        rows.append(('fitted robot, level floor known', float(sig['known'][0][0])))
    for label, s in rows:
        cells = ' | '.join(
            f'{2 * R * s / a * 100:.1f}' + (' (ok)' if 2 * R * s / a < TARGET else '')
            for a in depths
        )
        print(f'| {label} | {s * 1e3:.2f} | {cells} |')


if __name__ == '__main__':
    main()
