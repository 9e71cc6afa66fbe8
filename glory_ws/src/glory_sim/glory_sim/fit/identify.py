"""What a mission can tell: missed steps counted, mission statistics, identifiability.

A parameter is identifiable when its posterior (marginal) standard deviation is below half
the prior's and below the precision that makes it useful (USEFUL_STD); otherwise the reason
is named from the mission (no spin, no motion, one rolling axis, a correlation). A strong
correlation alone withdraws nothing: the marginal std already holds it (if every direction
of a correlated group is determined, so is every member). A parameter that fails the rule
and is confounded (|correlation| > CONFOUNDED) with others is reported with the group's
well-determined linear combinations (`Combination`: the posterior covariance's small
eigen-directions), fewer than the group's size: on a straight mission the shell turns about
one axis, so a body-fixed COM offset and a world-fixed floor slope lean the ball alike and
only their sum is seen. Scaled units of the global parameter vector: see GLOBAL_NAMES.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

from glory_sim.model import RobotParams

from .replay import ReplayPlan

# global parameter vector (scaled units): com x y z [mm], rolling resistance and spin damping
# [x nominal], camera latency [10 ms], floor gradient x y [mrad]
GLOBAL_NAMES = (
    'com_x',
    'com_y',
    'com_z',
    'rolling_resistance',
    'spin_damping',
    'camera_latency',
    'slope_x',
    'slope_y',
)
N_G = len(GLOBAL_NAMES)
PRIOR_STD = np.array([10.0, 10.0, 10.0, 1.0, 2.0, 10.0, 17.0, 17.0])
# the precision below which an estimate is useful (scaled units): COM 0.5 mm, rolling
# resistance 10 %, spin damping 50 % (a robot's spin damping may be x0.5..x2 the file's: an
# estimate to 50 % beats the nominal value; it turns the predicted heading, bench_fit's
# unseen-mission drift 2.0 -> 0.1 cm on robot 1), latency 5 ms (issue 17's target: a std
# above it is a weakly identified latency, e.g. a straight mission at a near-constant speed),
# slope 0.1 deg
# A parameter with a target is claimed only when it is within its target at 2 sigma (the
# project's decision, issue 24: a camera latency is claimed when its std is at most 2.5 ms):
# its std at most half the target, COM 0.5 mm, rolling resistance 5 %, latency 5 ms, slope
# 0.1 deg (bench_fit's and eval_fit_graph's targets); spin damping has none (50 % above).
USEFUL_STD = np.array([0.25, 0.25, 0.25, 0.025, 0.5, 0.25, 0.8727, 0.8727])
SCALED_UNITS = ('mm', 'mm', 'mm', 'x nominal', 'x nominal', '10 ms', 'mrad', 'mrad')
# |correlation| above which two parameters are confounded: the mission determines a
# combination, not each (bench_fit: COM x/y and slope on the straight Sec. 6.2 missions
# 0.997..0.9999; at most 0.963 on the excitation missions)
CONFOUNDED = 0.99


@dataclass
class Combination:
    """A well-determined linear combination of confounded parameters (scaled units, see
    SCALED_UNITS): sum(coefficients[k] * names[k]) = value +- std; the first coefficient is
    1, so value and std are in the first parameter's unit."""

    names: tuple[str, ...]
    coefficients: tuple[float, ...]
    value: float
    std: float

    def text(self) -> str:
        unit = SCALED_UNITS[GLOBAL_NAMES.index(self.names[0])]
        terms = []
        for i, (n, c) in enumerate(zip(self.names, self.coefficients, strict=True)):
            u = SCALED_UNITS[GLOBAL_NAMES.index(n)]
            term = f'{n}[{u}]' if i == 0 else f'{abs(c):.4g} {n}[{u}]'
            terms.append(term if i == 0 else ('- ' if c < 0 else '+ ') + term)
        return f'{" ".join(terms)} = {self.value:+.4g} +- {self.std:.2g} {unit}'


def confounded_groups(corr: np.ndarray, limit: float = CONFOUNDED) -> list[list[int]]:
    """Groups of parameters linked by |correlation| > limit (connected components)."""
    n = len(corr)
    seen, groups = set(), []
    for i in range(n):
        if i in seen:
            continue
        group, todo = [], [i]
        while todo:
            k = todo.pop()
            if k in seen:
                continue
            seen.add(k)
            group.append(k)
            todo += [j for j in range(n) if j != k and abs(corr[k, j]) > limit]
        if len(group) > 1:
            groups.append(sorted(group))
    return groups


def combinations(
    g: np.ndarray, cov: np.ndarray, group: list[int], cov_robust: np.ndarray | None = None
) -> list[Combination]:
    """The combinations of `group` the data determine: eigen-directions of the group's
    covariance (in units of USEFUL_STD), each scaled to coefficient 1 on the parameter that
    carries it most, whose std (the larger of `cov`'s and the cluster-robust `cov_robust`'s,
    as the solver's marginals) is below that parameter's useful precision."""
    u = USEFUL_STD[group]
    C = cov[np.ix_(group, group)] / np.outer(u, u)
    lam, vec = np.linalg.eigh(C)
    out = []
    for k in range(len(group)):
        if lam[k] >= 1.0:
            continue
        a = vec[:, k] / u  # on the scaled parameters
        lead = int(np.argmax(np.abs(a) * u))  # the parameter that carries it most
        order = [lead] + [j for j in range(len(group)) if j != lead]
        a = a / a[lead]
        idx = [group[j] for j in order]
        coef = a[order]
        var = float(coef @ cov[np.ix_(idx, idx)] @ coef)
        if cov_robust is not None:
            var = max(var, float(coef @ cov_robust[np.ix_(idx, idx)] @ coef))
        if math.sqrt(max(var, 0.0)) >= USEFUL_STD[idx[0]]:
            continue  # not to the useful precision of the parameter that carries it
        out.append(
            Combination(
                tuple(GLOBAL_NAMES[i] for i in idx),
                tuple(round(float(c), 4) for c in coef),
                float(coef @ g[idx]),
                math.sqrt(max(var, 0.0)),
            )
        )
    return out


@dataclass
class MissedSteps:
    """Counted missed steps: per motor (commanded moves, executed moves), probability and std;
    `why` says why they are not observable (empty when they are)."""

    commanded: np.ndarray
    executed: np.ndarray
    prob: float
    std: float
    per_motor: np.ndarray
    observable: bool
    why: str = ''


def count_missed(plan: ReplayPlan) -> MissedSteps:
    """Missed steps from the executed moves against the commands (needs /glory/weights).
    Commands the simulator dropped (stale, overflowed, refused: its diagnostics) also leave
    commanded moves unexecuted: with drops and a shortfall the two cannot be told apart, and
    the count is only an upper bound (not observable, with the reason)."""
    cmd = np.abs(plan.commanded).sum(axis=0)
    exe = np.abs(plan.moves).sum(axis=0)
    if not plan.exact_moves:
        why = (
            'no /glory/weights in the bag: a missed step only shows as a random walk of the '
            'weights, which the track cannot tell from COM offset and slope'
        )
        return MissedSteps(cmd, exe, 0.0, math.nan, np.zeros(4), False, why)
    n = max(int(cmd.sum()), 1)
    k = max(int(cmd.sum() - exe.sum()), 0)
    p = k / n
    std = math.sqrt(max(p * (1 - p), 1.0 / n) / n)
    per = np.where(cmd > 0, np.maximum(cmd - exe, 0) / np.maximum(cmd, 1), 0.0)
    drops = sum((plan.dropped or {}).values())
    if drops and k:
        why = (
            f'the simulator did not execute {drops} commands ({_kinds(plan.dropped)}), whose '
            f'moves the weights cannot tell from missed steps: {k} of {n} commanded moves '
            f'({p:.2%}) not executed is only an upper bound'
        )
        return MissedSteps(cmd, exe, p, std, per, False, why)
    return MissedSteps(cmd, exe, p, std, per, True)


def _kinds(dropped: dict[str, int] | None) -> str:
    return ', '.join(f'{v} {k}' for k, v in (dropped or {}).items() if v)


def model_path(ros: list) -> tuple[np.ndarray, np.ndarray]:
    """The fitted model's centre path (t s, xy m) joined from the segments' rollouts, each up
    to its successor's start: the track without its noise."""
    parts = [r for r in ros if r is not None]
    ts, xs = [], []
    for i, r in enumerate(parts):
        keep = r.t < parts[i + 1].t[0] - 1e-9 if i + 1 < len(parts) else np.ones(len(r.t), bool)
        ts.append(r.t[keep])
        xs.append(r.xy[keep])
    return np.concatenate(ts), np.concatenate(xs)


def mission_stats(plan: ReplayPlan, ros: list, robot: RobotParams) -> dict[str, float]:
    """What the mission did, from the fitted model's path (not the noisy track: 2 mm of noise
    at 30 Hz would add ~8 cm/s of speed and metres of path): duration, path length, rolled
    angle, speed, spin, spread of the travel directions (0 = one line), moves."""
    t = plan.pose_t
    mt, xy = model_path(ros) if any(r is not None for r in ros) else (t, plan.pose_xy)
    step = np.hypot(*np.diff(xy, axis=0).T) if len(xy) > 1 else np.zeros(1)
    speed = step / np.maximum(np.diff(mt), 1e-6) if len(mt) > 1 else np.zeros(1)
    spin = max((float(np.max(np.abs(r.spin))) for r in ros if r is not None), default=0.0)
    path = float(step.sum())
    # directions of travel: spread of the heading of the displacement (0 = one line)
    dxy = np.diff(xy[:: max(1, len(xy) // 200)], axis=0)
    big = dxy[np.hypot(*dxy.T) > 1e-3] if len(dxy) else dxy
    if len(big) > 2:
        u = big / np.hypot(*big.T)[:, None]
        doubled = np.column_stack([u[:, 0] ** 2 - u[:, 1] ** 2, 2 * u[:, 0] * u[:, 1]])
        spread = 1.0 - float(np.hypot(*doubled.mean(axis=0)))
    else:
        spread = 0.0
    return {
        'duration_s': float(t[-1] - t[0]) if len(t) > 1 else 0.0,
        'path_m': path,
        'rolled_rad': path / robot.shell_radius,
        'max_speed_mps': float(np.percentile(speed, 98)) if len(speed) else 0.0,
        'max_spin_radps': spin,
        'direction_spread': spread,
        'moves': float(np.abs(plan.moves).sum()),
    }


def identifiability(
    sd, corr, stats, missed, g=None, cov_robust=None
) -> tuple[dict[str, bool], dict[str, str], list[Combination]]:
    """Per parameter: identifiable, and why not (see the module docstring); the confounded
    groups' determined combinations (with `g`, the scaled estimate; `cov_robust`: the
    cluster-robust covariance of the scaled globals)."""
    ident: dict[str, bool] = {}
    reasons: dict[str, str] = {}
    determined = [bool(sd[i] / PRIOR_STD[i] < 0.5 and sd[i] < USEFUL_STD[i]) for i in range(N_G)]
    confounded, combos = _confounded(sd, corr, g, cov_robust, determined)
    for i, name in enumerate(GLOBAL_NAMES):
        ident[name] = determined[i]
        if ident[name]:
            continue
        if i in confounded:
            why = confounded[i]
            if name.startswith(('com', 'slope')):
                why += (
                    ': the shell turned about (nearly) one axis, so a body-fixed COM offset '
                    'and a world-fixed floor slope lean the ball alike; roll in more '
                    'directions (mission.py excite)'
                )
            reasons[name] = why
            continue
        reasons[name] = _why_not(i, sd, corr, stats)
    ident['missed_step_prob'] = missed.observable
    if not missed.observable:
        reasons['missed_step_prob'] = missed.why
    return ident, reasons, combos


def _confounded(
    sd, corr, g, cov_robust, determined: list[bool]
) -> tuple[dict[int, str], list[Combination]]:
    """Index -> why an undetermined parameter of a confounded group is not identifiable (with
    whom, and how many of the group's independent combinations the mission determines), and
    the determined combinations of the groups with an undetermined member."""
    combos: list[Combination] = []
    confounded: dict[int, str] = {}
    for group in confounded_groups(corr):
        if all(determined[i] for i in group):
            continue  # every direction of the group is determined: nothing is confounded
        cov = corr * np.outer(sd, sd)
        found = combinations(g, cov, group, cov_robust) if g is not None else []
        combos += found
        said = f'none of the {len(group)} independent combinations of them to the useful precision'
        if found:
            best = min(found, key=lambda c: c.std / USEFUL_STD[GLOBAL_NAMES.index(c.names[0])])
            said = (
                f'only {len(found)} of the {len(group)} independent combinations of them to '
                f'the useful precision (fit.combinations), the best: {best.text()}'
            )
        for i in group:
            if determined[i]:
                continue
            others = [j for j in group if j != i]
            worst = max(others, key=lambda j: abs(corr[i, j]))
            confounded[i] = (
                f'confounded with {", ".join(GLOBAL_NAMES[j] for j in others)} (correlation '
                f'{corr[i, worst]:+.4f} with {GLOBAL_NAMES[worst]}): the mission determines '
                f'{said}'
            )
    return confounded, combos


def _why_not(i: int, sd, corr, stats) -> str:
    """Why parameter i (not confounded) is not identifiable from this mission."""
    name = GLOBAL_NAMES[i]
    ratio = sd[i] / PRIOR_STD[i]
    partner = int(np.argmax(np.where(np.arange(N_G) == i, 0.0, np.abs(corr[i]))))
    why = (
        f'posterior std is {ratio:.0%} of the prior std and {sd[i] / USEFUL_STD[i]:.1f} x '
        'the precision that would make it useful (the data say little)'
    )
    if name == 'spin_damping' and stats['max_spin_radps'] < 0.2:
        why = (
            f'the ball hardly spins (max |yaw rate| {stats["max_spin_radps"]:.3f} '
            'rad/s): spin damping acts on the vertical angular velocity only'
        )
    elif name == 'camera_latency' and stats['max_speed_mps'] < 0.03:
        why = 'the ball hardly moves: a time shift of a still track shows nothing'
    elif name == 'camera_latency' and stats['direction_spread'] < 0.2:
        why = (
            f'weakly identified on this mission (std {sd[i] * 10:.1f} ms, above the '
            f'{USEFUL_STD[i] * 10:.1f} ms that makes it useful): the ball rolled along one '
            'line, where a time shift of the track looks like a shift of position along '
            'the path and only the changes of speed tell it; fit it on mission.py excite'
        )
    elif name.startswith(('com', 'slope')) and stats['rolled_rad'] < 2 * math.pi:
        why = (
            f'the ball rolled only {stats["rolled_rad"]:.1f} rad: a body-fixed COM '
            'offset and a world-fixed slope look alike until the body has turned'
        )
    elif name.startswith(('com', 'slope')) and stats['direction_spread'] < 0.2:
        why = (
            'the ball rolled along one line: the shell turned about one axis only, so '
            'the COM offset along that axis and the slope across the line are confounded'
        )
    elif name.startswith(('com', 'slope')) and abs(corr[i, partner]) > 0.95:
        why = (
            f'correlated {corr[i, partner]:+.2f} with {GLOBAL_NAMES[partner]}: a '
            'body-fixed COM offset along the axis the shell turned about and a '
            'world-fixed slope across the path look alike; roll in more directions '
            '(mission.py excite)'
        )
    elif abs(corr[i, partner]) > 0.9:
        why += f'; correlated {corr[i, partner]:+.2f} with {GLOBAL_NAMES[partner]}'
    return why
