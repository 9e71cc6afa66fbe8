"""The fit's solver: Levenberg-Marquardt on the multiple-shooting problem (shooting.py).

Levenberg-Marquardt with the problem's forward-difference Jacobian, Broyden-updated between
recomputations, and recomputed once at the solution for one last Gauss-Newton step and the
covariance: (J^T J / s^2 + P^-1)^-1 with s the residual RMS, inflated by the residuals' lag-1
autocorrelation and widened to the cluster-robust (sandwich) one, the segments as clusters.
Missed steps are counted, not fitted: executed moves (``/glory/weights``) against commands.
A weak prior keeps unidentified directions at the nominal value (their posterior standard
deviation then stays near the prior's: that is how the fit says a parameter is not
identifiable from this mission; see identify.py).

Nothing is claimed (`FitResult.withdrawn` says why; every parameter then not identifiable)
when the iteration did not converge (`Convergence`: the limit reached first, or stalled) or
the residual inflation is above INFLATION_WITHDRAW (a systematic misfit).
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
import time

import numpy as np

from glory_sim.model import RobotParams

from .identify import (
    N_G,
    Combination,
    MissedSteps,
    count_missed,
    identifiability,
    mission_stats,
)
from .replay import FitParams, ReplayPlan
from .shooting import LAT, N_J, N_S, PROCESS_NOISE, ShootingProblem, from_vector, to_vector

LAT_BOUNDS = (-0.1, 0.15)  # s
STOP_GAIN = 4.0  # stop when an iteration lowers the cost (a chi-square) by less than this
MAX_ITER = 60  # Levenberg-Marquardt iterations before the fit says NOT CONVERGED
#: residual inflation (lag-1 autocorrelation factor, `_inflation`) above which the output
#: says the stated sigmas were widened by it (they always are: the covariance's scale)
INFLATION_WIDEN = 2.0
#: residual inflation above which nothing is claimed: the residuals are then a systematic
#: misfit (lag-1 autocorrelation > 0.8, a model that does not explain the track), whose bias
#: no widening of the sigmas covers. Measured through the graph (docs/fit.md): 15 converged
#: fits of hidden robots 1.05..1.45, every claim within 1.41 sigma; on a rough floor (the
#: simulator's floor field, which the fit does not model) 3.55..9.45 with COM errors of 5 to
#: 18 sigma; issue 27's fit at 9.95 was 17 sigma off
INFLATION_WITHDRAW = 3.0


@dataclass(frozen=True)
class Convergence:
    """How the Levenberg-Marquardt iteration stopped: converged by its own criteria or at the
    iteration limit, after `iterations`, in words (`text`)."""

    converged: bool
    iterations: int
    text: str


@dataclass
class FitResult:
    """Outcome of `fit_plan` (parameters in SI units, see FitParams)."""

    params: FitParams
    nominal: FitParams
    std: dict[str, float]  # SI std of each global parameter (com_x ... slope_y)
    correlation: np.ndarray
    identifiable: dict[str, bool]
    reasons: dict[str, str]
    missed: MissedSteps
    rms_mm: float
    rms_nominal_mm: float
    iterations: int
    rollouts: int
    seconds: float
    segment_s: float
    inflation: float
    stats: dict[str, float] = field(default_factory=dict)
    process_noise: float = PROCESS_NOISE  # m/s^2/sqrt(Hz), the joins' tolerance
    # well-determined combinations of confounded parameters (identify.Combination)
    combinations: list[Combination] = field(default_factory=list)
    converged: bool = True
    convergence: str = ''  # how the iteration stopped (Convergence.text)
    # why nothing is claimed ('' when the claims stand): not converged, or a systematic misfit
    withdrawn: str = ''
    dropped: dict[str, int] | None = None  # commands the simulator did not execute, by kind


@dataclass
class _Iterate:
    """A point of the iteration: globals g, segment states s, their rollouts and residuals."""

    g: np.ndarray
    s: np.ndarray
    ros: list
    res: list
    vel: list
    joins: list
    r: np.ndarray

    @property
    def cost(self) -> float:
        return float(self.r @ self.r)


def _evaluate(pb: ShootingProblem, g: np.ndarray, s: np.ndarray) -> _Iterate:
    """Roll out (g, s) and take its residuals."""
    ros = pb.run(g, s)
    res, vel, joins = pb.residuals(g, s, ros)
    return _Iterate(g, s, ros, res, vel, joins, pb.full(g, s, res, joins))


def _clip_latency(g: np.ndarray) -> None:
    g[LAT] = min(max(g[LAT], LAT_BOUNDS[0] * 100), LAT_BOUNDS[1] * 100)


def fit_plan(
    plan: ReplayPlan,
    robot: RobotParams,
    *,
    segment_s: float = 2.5,
    pos_noise_mm: float = 2.0,
    level: str = 'static',
    max_iter: int = MAX_ITER,
    process_noise: float = PROCESS_NOISE,
    log=None,
) -> FitResult:
    """Fit the global parameters to `plan` (see the module docstring); `segment_s` in s,
    `pos_noise_mm` the track's position noise in mm, `process_noise` in m/s^2/sqrt(Hz)."""
    t_start = time.perf_counter()
    nominal = FitParams.nominal(robot)
    pb = ShootingProblem(plan, robot, nominal, segment_s, pos_noise_mm, level, process_noise)
    if pb.m < 20:
        from .bagio import FitInputError

        raise FitInputError(f'only {pb.m} usable poses: too few to fit anything')
    g = to_vector(nominal, nominal)
    pb.g_prior = g.copy()
    x = _evaluate(pb, g, pb.chain_references(g, pb.s_init.copy()))
    rms_nominal = _rms(x.res) * pos_noise_mm
    x, conv = _levenberg_marquardt(pb, x, max_iter, pos_noise_mm, log)
    x, J = _final_step(pb, x, pos_noise_mm, log)
    cov = _covariance(pb, x, J)
    missed = count_missed(plan)
    stats = mission_stats(plan, x.ros, robot)
    ident, reasons, combos = identifiability(
        cov.sd, cov.corr, stats, missed, x.g, cov.robust[:N_G, :N_G]
    )
    withdrawn = withdrawal(conv, cov.inflation)
    if withdrawn:
        reasons = {k: withdrawn for k in ident}
        ident = {k: False for k in ident}
        combos = []
    return FitResult(
        params=from_vector(x.g, nominal, missed.prob if missed.observable else 0.0),
        nominal=nominal,
        std=_si_std(cov.sd, nominal),
        correlation=cov.corr,
        identifiable=ident,
        reasons=reasons,
        missed=missed,
        rms_mm=_rms(x.res) * pos_noise_mm,
        rms_nominal_mm=rms_nominal,
        iterations=conv.iterations,
        rollouts=int(round(pb.rollouts)),
        seconds=time.perf_counter() - t_start,
        segment_s=segment_s,
        inflation=cov.inflation,
        stats=stats,
        process_noise=process_noise,
        combinations=combos,
        converged=conv.converged,
        convergence=conv.text,
        withdrawn=withdrawn,
        dropped=plan.dropped,
    )


def withdrawal(conv: Convergence, inflation: float) -> str:
    """Why no parameter may be claimed ('' when the claims stand): the iteration did not
    converge, or the residual inflation is above INFLATION_WITHDRAW."""
    if not conv.converged:
        return f'nothing claimed: {conv.text}'
    if inflation > INFLATION_WITHDRAW:
        return (
            f'nothing claimed: residual inflation {inflation:.2f} > {INFLATION_WITHDRAW:g} '
            "(the residuals are a systematic misfit, not the tracker's noise: the model does "
            'not explain this track, and its estimates are biased beyond their sigmas)'
        )
    return ''


def _levenberg_marquardt(
    pb: ShootingProblem, x: _Iterate, max_iter: int, pos_noise_mm: float, log
) -> tuple[_Iterate, Convergence]:
    """Iterate from `x`; return the last accepted iterate and how the iteration stopped.

    Converged (the LM's own criteria, each on a fresh Jacobian): no damped step lowers the
    cost, or a step lowered it by less than `_small_gain` (a chi-square unit of a parameter),
    and the undamped Gauss-Newton step promises no more. A small gain on a Broyden-updated
    Jacobian only triggers a fresh one. Not converged: the iteration limit reached first, or
    no damped step lowers the cost while the Gauss-Newton step promises more (stalled)."""
    m_dj = len(np.concatenate(x.res)) + N_J * (pb.n_seg - 1)
    lam = 1e-3
    J = None
    it = 0
    last_rel, last_ratio = math.nan, math.nan
    for it in range(1, max_iter + 1):
        fresh = J is None
        if J is None:
            J = np.vstack([pb.jacobian(x.g, x.s, x.ros, x.res, x.vel, x.joins)])
        x_n, lam, ratio = _damped_step(pb, x, J, lam, 6 if fresh else 3, m_dj)
        if x_n is None:
            if fresh and _promises_more(J, x):
                return x, Convergence(
                    False,
                    it,
                    'NOT CONVERGED: stalled: no damped step lowers the cost although the '
                    'Gauss-Newton step from a fresh Jacobian promises more',
                )
            if fresh:
                return x, Convergence(True, it, 'no step lowers the cost from a fresh Jacobian')
            J = None
            continue
        gain = x.cost - x_n.cost
        last_rel, last_ratio = 1.0 - math.sqrt(x_n.cost / x.cost), ratio
        x = x_n
        if log:
            log(
                f'fit: iteration {it}: rms {_rms(x.res) * pos_noise_mm:.2f} mm, cost '
                f'{x.cost:.1f}, ratio {ratio:.2f}, rollouts {pb.rollouts:.0f}'
            )
        if gain < _small_gain(x):
            if not _promises_more(J, x):
                if fresh:
                    return x, Convergence(
                        True,
                        it,
                        f'the cost fell by {gain:.2g} (< {_small_gain(x):.2g}) and the '
                        'Gauss-Newton step promises no more',
                    )
                J = None  # judge it on a fresh Jacobian
                continue
            lam = max(lam / 10.0, 1e-7)
    return x, Convergence(
        False,
        it,
        f'NOT CONVERGED: the iteration limit ({max_iter}) was reached while the rms still '
        f'fell by {last_rel:.1%} per step (step ratio {last_ratio:.2f})',
    )


def _damped_step(
    pb: ShootingProblem, x: _Iterate, J: np.ndarray, lam: float, tries: int, m_dj: int
) -> tuple[_Iterate | None, float, float]:
    """Up to `tries` damped steps from `x` (the damping `lam` x4 after each that does not
    lower the cost): (the new iterate or None, the damping, the gain ratio actual /
    predicted). An accepted step Broyden-updates the data and join rows of `J` in place
    (the prior rows are linear)."""
    A = J.T @ J
    b = -J.T @ x.r
    d = np.diag(A).copy()
    d[d <= 0] = 1.0
    for _ in range(tries):
        try:
            step = np.linalg.solve(A + lam * np.diag(d), b)
        except np.linalg.LinAlgError:
            lam *= 10.0
            continue
        g_new = x.g + step[:N_G]
        g_new[3] = max(g_new[3], 0.05)
        g_new[4] = max(g_new[4], 0.02)
        _clip_latency(g_new)
        x_n = _evaluate(pb, g_new, x.s + step[N_G:].reshape(-1, N_S))
        if x_n.cost < x.cost:
            pred = float(x.r @ x.r - np.sum((x.r + J @ step) ** 2))
            ratio = (x.cost - x_n.cost) / max(pred, 1e-12)
            y = (x_n.r - x.r)[:m_dj] - J[:m_dj] @ step
            J[:m_dj] += np.outer(y, step) / float(step @ step)
            return x_n, max(lam / 3.0, 1e-7), ratio
        lam *= 4.0
    return None, lam, math.nan


def _small_gain(x: _Iterate) -> float:
    """A cost (chi-square) decrease below this is one of less than ~1 sigma of a parameter."""
    return max(STOP_GAIN, 2e-4 * x.cost)


def _promises_more(J: np.ndarray, x: _Iterate) -> bool:
    """The cost (a chi-square) moved by less than ~1 sigma of any parameter: go on only if
    the undamped (Gauss-Newton) step from here promises more (in a flat valley the damping
    holds the steps short while the minimum is still far)."""
    bb = -J.T @ x.r
    dd = np.diag(J.T @ J).copy()
    dd[dd <= 0] = 1.0
    try:
        promise = float(bb @ np.linalg.solve(J.T @ J + 1e-9 * np.diag(dd), bb))
    except np.linalg.LinAlgError:
        promise = 0.0
    return promise >= _small_gain(x)


def _final_step(
    pb: ShootingProblem, x: _Iterate, pos_noise_mm: float, log
) -> tuple[_Iterate, np.ndarray]:
    """A fresh Jacobian at the solution (for the covariance); with it one Gauss-Newton step
    finishes what the Broyden-updated iterations left (the problem is near-linear there)."""
    J = pb.jacobian(x.g, x.s, x.ros, x.res, x.vel, x.joins)
    try:
        step = np.linalg.lstsq(J, -x.r, rcond=None)[0]
    except np.linalg.LinAlgError:
        step = np.zeros(J.shape[1])
    g_new, s_new = x.g + step[:N_G], x.s + step[N_G:].reshape(-1, N_S)
    _clip_latency(g_new)
    if g_new[3] > 0.05 and g_new[4] > 0.02:
        x_n = _evaluate(pb, g_new, s_new)
        if x_n.cost < x.cost:
            x = x_n
            if log:
                log(
                    f'fit: final Gauss-Newton step: rms {_rms(x.res) * pos_noise_mm:.2f} mm, '
                    f'cost {x.cost:.1f}'
                )
    return x, J


@dataclass(frozen=True)
class _Covariance:
    """The globals' covariance: std (scaled units), correlation, the cluster-robust matrix
    over all parameters and the autocorrelation inflation."""

    sd: np.ndarray
    corr: np.ndarray
    robust: np.ndarray
    inflation: float


def _covariance(pb: ShootingProblem, x: _Iterate, J: np.ndarray) -> _Covariance:
    """(J^T J / s^2 + P^-1)^-1 inflated by the lag-1 autocorrelation, each global's variance
    widened to the cluster-robust (sandwich) one with the segments as clusters: a misfit
    that is systematic within segments (model error, not noise) widens the stated
    uncertainty."""
    data = np.concatenate(x.res)
    m = len(data)
    Jd = J[:m]
    n_par = J.shape[1]
    s2 = float(data @ data) / max(m - n_par, 1)
    infl = _inflation(x.res)
    scale = s2 * infl * infl
    rest = J[m:]
    H = Jd.T @ Jd / scale + rest.T @ rest
    C = np.linalg.pinv(H)
    B = np.zeros_like(H)
    a = 0
    for q in x.res:
        b = a + q.size
        if b > a:
            sc = Jd[a:b].T @ data[a:b] / scale
            B += np.outer(sc, sc)
        a = b
    k = pb.n_seg / max(pb.n_seg - 1, 1)
    C_rob = k * C @ B @ C
    Cg = C[:N_G, :N_G].copy()
    robust = np.diag(C_rob)[:N_G]
    sd0 = np.sqrt(np.maximum(np.diag(Cg), 1e-300))
    widen = np.sqrt(np.maximum(robust, np.diag(Cg))) / sd0
    Cg = Cg * np.outer(widen, widen)
    sd = np.sqrt(np.maximum(np.diag(Cg), 0.0))
    corr = Cg / np.outer(sd, sd).clip(1e-30)
    return _Covariance(sd, corr, C_rob, infl)


def _rms(res: list) -> float:
    data = np.concatenate([np.asarray(q).reshape(-1) for q in res])
    return float(np.sqrt(np.mean(data**2))) if len(data) else math.nan


def _inflation(res: list) -> float:
    """sqrt((1 + rho) / (1 - rho)) for the residuals' lag-1 autocorrelation rho (>= 1)."""
    num = den = 0.0
    for q in res:
        q = np.asarray(q).reshape(-1, 2)
        if len(q) < 3:
            continue
        num += float(np.sum(q[1:] * q[:-1]))
        den += float(np.sum(q * q))
    rho = num / den if den > 0 else 0.0
    rho = min(max(rho, 0.0), 0.98)
    return math.sqrt((1 + rho) / (1 - rho))


def _si_std(sd: np.ndarray, nominal: FitParams) -> dict[str, float]:
    return {
        'com_x': sd[0] * 1e-3,
        'com_y': sd[1] * 1e-3,
        'com_z': sd[2] * 1e-3,
        'rolling_resistance': sd[3] * nominal.rolling_resistance,
        'spin_damping': sd[4] * nominal.spin_damping,
        'camera_latency': sd[5] * 0.01,
        'slope_x': sd[6] * 1e-3,
        'slope_y': sd[7] * 1e-3,
    }
