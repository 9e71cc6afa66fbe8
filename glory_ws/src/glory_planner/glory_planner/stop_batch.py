"""Batched rollouts of stop-sequence candidates (numpy + glory_sim's compiled integrator).

Every candidate run list is simulated from every "world" (the trigger state on glory_sim's
`Model` with one rolling resistance each) as one batch: `glory_sim.model.jit.rkmk4_batch`,
glory_sim's own integrator (`dynamics.rkmk4`, the static level of `Model.step`) compiled
with numba, one call for the whole batch over all its steps (about 0.7 ms for 90
rollouts of 30 steps; numpy over the batch paid 0.4 ms per step). The mass properties of
every step's three RK4 stages are computed for the whole batch first, in numpy.

The weights' mass properties are affine in each weight's position plus a quadratic inertia
term (`Model.props`: m d s for the first moment, m d^2 (E - s s^T) for the inertia), so they
are evaluated for the whole batch as ``P0 + d A + d^2 B`` with A, B read off `Model.props`.

The statuses of a candidate are applied as the robot applies them: one per step, no missed
steps; the caller has checked them (`check_runs`: no reversal, inside the travel).
"""

from __future__ import annotations

from dataclasses import dataclass
import math

from glory_sim.model import Model, jit
import numpy as np

from .stop_runs import Run

REST_SPEED = 0.01  # m/s: the bench's and issue 13's "at rest"
AFTER_WEIGHT = 3.0  # cost per metre of roll after the first rest (6 measured worse)


@dataclass(frozen=True)
class Rollouts:
    """Figures per (candidate, world), arrays of shape (N, W), SI units, from the trigger:
    largest distance m, the time of the first speed below REST_SPEED s (the horizon if never),
    largest displacement after it m, largest roll after the candidate's last step m, speed
    at the end m/s, the horizontal COM offset at the end m, its depth below the centre m."""

    distance: np.ndarray
    rest_s: np.ndarray
    after_rest: np.ndarray
    post: np.ndarray
    speed_end: np.ndarray
    com_h: np.ndarray
    com_depth: np.ndarray
    horizon_s: float


def props_basis(model: Model) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(P0 (10,), A (4, 10), B (4, 10)): props(d) = P0 + sum_i A_i d_i + B_i d_i^2 (exact:
    the props are a polynomial of degree 2 in each weight's position, without cross terms)."""
    p0 = np.asarray(model.props((0.0, 0.0, 0.0, 0.0)), dtype=float)
    A, B = np.zeros((4, 10)), np.zeros((4, 10))
    for i in range(4):
        e = [0.0] * 4
        e[i] = 1.0
        f1 = np.asarray(model.props(e), dtype=float) - p0
        e[i] = 2.0
        f2 = np.asarray(model.props(e), dtype=float) - p0
        B[i] = 0.5 * (f2 - 2.0 * f1)
        A[i] = f1 - B[i]
    return p0, A, B


def rollouts(
    worlds: list[tuple[Model, float]],
    candidates: list[list[Run]],
    horizon_s: float,
    settle_dt: float = 0.05,
    stride: int = 1,
) -> Rollouts:
    """Simulate every candidate from every world ((model at the trigger, rolling resistance
    N m s/rad)) for ``horizon_s`` (s; at least the longest candidate) and return the figures
    (`Rollouts`). While statuses play, one integrator step spans ``stride`` statuses, its
    three RK4 stages taking the mass properties of the weights' path at the step's start,
    middle and end (the staircase of steps as the line through its treads' middles: a run
    moves each weight at a constant rate); once every candidate's statuses are done the
    weights are frozen and the batch steps ``settle_dt`` at a time (RK4 on a pendulum of a
    period of seconds). Speeds are the no-slip speed R |omega_h| at each sample (exact at
    the sample, whatever the step); `test_stop_sequence.py` has the accuracy."""
    n_c, n_w = len(candidates), len(worlds)
    lengths = np.array([sum(c for _, c in runs) for runs in candidates], dtype=int)
    n_status = stride * int(math.ceil(int(lengths.max(initial=0)) / stride))
    status = np.zeros((n_c, n_status, 4))
    for j, runs in enumerate(candidates):
        k = 0
        for s, c in runs:
            status[j, k : k + c] = s
            k += c
    # the batch: element b = candidate b // W from world b % W
    cand = np.repeat(np.arange(n_c), n_w)
    world = np.tile(np.arange(n_w), n_c)
    m0 = worlds[0][0]
    p = m0.params
    dt = m0.dt
    n_settle = max(1, int(math.ceil((horizon_s - n_status * dt) / settle_dt)))
    R, cs, step_len = p.shell_radius, p.spin_damping, p.step_length
    bases = [props_basis(m) for m, _ in worlds]
    basis = tuple(np.stack([b[i] for b in bases])[world] for i in range(3))
    g = np.array([m.gravity_at(*m.position) for m, _ in worlds])[world]  # (N W, 3)
    cr = np.array([c for _, c in worlds], dtype=float)[world]
    x0 = np.array([(*m.position, *m.quat, *m.omega_body) for m, _ in worlds])[world]
    steps = np.array([m.steps for m, _ in worlds], dtype=float)[world]
    # each candidate's weight moves after each status (steps), (N, n_status + 2, 4): frozen
    # after its last
    moves = np.cumsum(status, axis=1)
    moves = np.concatenate([np.zeros((n_c, 1, 4)), moves, moves[:, -1:]], axis=1)
    n_fine = n_status // stride
    if stride == 1:  # the static level exactly: the weights jump, then stay (Model.step)
        d_stage = np.repeat(moves[:, 1 : n_status + 1, None], 3, axis=2)  # (N, n_fine, 3, 4)
    else:
        # the treads' middle line: at status boundary j the mean of the moves after j - 1
        # and j, linear in between (the stages at a step's start, middle and end)
        tread = 0.5 * (moves[:, :-1] + moves[:, 1:])  # (N, n_status + 1, 4)
        j = stride * np.arange(n_fine)[:, None] + np.array([0.0, 0.5, 1.0]) * stride
        lo = np.floor(j).astype(int)
        f = (j - lo)[None, :, :, None]
        d_stage = (1.0 - f) * tread[:, lo] + f * tread[:, np.minimum(lo + 1, n_status)]
    n_settle = max(1, int(math.ceil((horizon_s - n_status * dt) / settle_dt)))
    d_end = moves[:, n_status + 1]  # frozen after the last status
    # weight positions (m) per step and stage of the batch (T, 3, N W, 4), then the props
    d = np.concatenate(
        [
            d_stage[cand].transpose(1, 2, 0, 3),
            np.broadcast_to(d_end[cand], (1, 3, *d_end[cand].shape)),
        ],
        axis=0,
    )
    d = step_len * (steps[None, None] + d)
    P_all = _props_array(basis, d)  # (n_fine + 1, 3, N W, 10)
    P_all = np.concatenate([P_all[:n_fine], np.repeat(P_all[n_fine:], n_settle, axis=0)])
    h = np.concatenate([np.full(n_fine, stride * dt), np.full(n_settle, settle_dt)])
    X = jit.rkmk4_batch(x0, h, P_all, g, R, cr, cs)  # (T + 1, N W, 9)
    t = np.concatenate([[0.0], np.cumsum(h)])
    P_end = tuple(P_all[-1, 0, :, i] for i in range(10))
    return _figures(X.transpose(0, 2, 1), t, lengths[cand] * dt, P_end, R, (n_c, n_w))


def _props_array(basis: tuple[np.ndarray, np.ndarray, np.ndarray], d: np.ndarray) -> np.ndarray:
    """Props (..., B, 10) for weight positions ``d`` (..., B, 4), m, of batch element b's
    basis (`props_basis`, stacked over the batch)."""
    P0, A, Bq = basis
    return P0 + np.einsum('...bi,bij->...bj', d, A) + np.einsum('...bi,bij->...bj', d * d, Bq)


def _figures(
    X: np.ndarray, t: np.ndarray, t_end: np.ndarray, P: tuple, R: float, shape: tuple
) -> Rollouts:
    """`Rollouts` from the sampled states ``X`` (T + 1, 9, B) at times ``t`` (s); ``t_end``:
    each element's time of its last status, s; ``P``: the final props; ``R``: radius, m."""
    horizon = len(t) - 1
    xy = X[:, 0:2].transpose(0, 2, 1)  # (T + 1, B, 2)
    vel = _velocity(X, R)  # (T + 1, B, 2)
    speed = np.hypot(vel[..., 0], vel[..., 1])
    disp = np.hypot(xy[:, :, 0] - xy[0, :, 0], xy[:, :, 1] - xy[0, :, 1])
    rest, rest_s, xr = _first_rest(xy, vel, t)
    idx = np.arange(horizon + 1)[:, None]
    after = np.where(idx >= rest, np.hypot(*(xy - xr).transpose(2, 0, 1)), 0.0).max(axis=0)
    # the position when the last status ends, on the path between its two samples
    end = np.clip(np.searchsorted(t, t_end - 1e-9), 1, horizon)
    xe = _hermite(xy, vel, t, end, (t_end - t[end - 1]) / (t[end] - t[end - 1]))
    post = np.where(idx >= end, np.hypot(*(xy - xe).transpose(2, 0, 1)), 0.0).max(axis=0)
    # the COM at the end in the map frame (body COM rotated by the final quaternion)
    M = P[0]
    c_body = np.stack([P[1] / M, P[2] / M, P[3] / M])
    c_world = np.einsum('ijb,jb->ib', _rotation(X[-1, 2:6]), c_body)
    return Rollouts(
        distance=disp.max(axis=0).reshape(shape),
        rest_s=rest_s.reshape(shape),
        after_rest=after.reshape(shape),
        post=post.reshape(shape),
        speed_end=speed[-1].reshape(shape),
        com_h=np.hypot(c_world[0], c_world[1]).reshape(shape),
        com_depth=(-c_world[2]).reshape(shape),
        horizon_s=float(t[-1]),
    )


def _rotation(q: np.ndarray) -> np.ndarray:
    """Body -> map rotation matrices (3, 3, ...) of quaternions q = (w, x, y, z) (4, ...)."""
    qw, qx, qy, qz = q
    return np.array(
        [
            [1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy)],
            [2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qw * qx)],
            [2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy)],
        ]
    )


def _velocity(X: np.ndarray, R: float) -> np.ndarray:
    """The centre's map velocity (T, B, 2), m/s, of sampled states X (T, 9, B) by no slip:
    v = omega_map x (0, 0, R)."""
    rot = _rotation(X[:, 2:6].transpose(1, 0, 2))  # (3, 3, T, B)
    w = np.einsum('ijtb,jtb->itb', rot[:2], X[:, 6:9].transpose(1, 0, 2))  # (2, T, B)
    return np.stack([R * w[1], -R * w[0]], axis=-1)


REST_GRID = np.linspace(0.0, 1.0, 21)  # fractions of a sample interval searched for the rest


def _first_rest(
    xy: np.ndarray, vel: np.ndarray, t: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per element: the first sample after the first rest (horizon if none), the rest's
    time s and position (B, 2) m. Between two samples the path is taken as the cubic Hermite
    through both ends' positions and velocities: the rest is its first point slower than
    REST_SPEED (so a pendulum's turning point between coarse samples is found)."""
    horizon = len(t) - 1
    h = np.diff(t)[None, :, None, None]  # (1, T, 1, 1)
    x0, x1 = xy[None, :-1], xy[None, 1:]  # (1, T, B, 2)
    v0, v1 = vel[None, :-1] * h, vel[None, 1:] * h
    s = REST_GRID[:, None, None, None]  # (G, 1, 1, 1)
    dv = (6 * s**2 - 6 * s) * (x0 - x1) + (3 * s**2 - 4 * s + 1) * v0 + (3 * s**2 - 2 * s) * v1
    slow = np.hypot(dv[..., 0], dv[..., 1]) < REST_SPEED * h[..., 0]  # (G, T, B)
    hit = slow.any(axis=0)  # (T, B): a rest inside interval k - 1 -> k
    found = hit.any(axis=0)
    k = np.where(found, np.argmax(hit, axis=0) + 1, horizon)
    b = np.arange(xy.shape[1])
    si = REST_GRID[np.argmax(slow[:, k - 1, b], axis=0)]  # the first slow grid point there
    pos = _hermite(xy, vel, t, k, si)
    hk = t[k] - t[k - 1]
    rest_s = np.where(found, t[k - 1] + si * hk, t[-1])
    xr = np.where(found[:, None], pos, xy[-1])
    return k, rest_s, xr


def _hermite(
    xy: np.ndarray, vel: np.ndarray, t: np.ndarray, k: np.ndarray, s: np.ndarray
) -> np.ndarray:
    """Positions (B, 2), m, at the fraction ``s`` (B,) of each element's interval from sample
    k - 1 to k (``k`` (B,)) on the cubic Hermite path through both ends' positions and
    velocities (``xy``, ``vel``: (T + 1, B, 2); ``t``: (T + 1,) s)."""
    b = np.arange(xy.shape[1])
    h = (t[k] - t[k - 1])[:, None]
    s = np.asarray(s, dtype=float)[:, None]
    return (
        (2 * s**3 - 3 * s**2 + 1) * xy[k - 1, b]
        + (s**3 - 2 * s**2 + s) * vel[k - 1, b] * h
        + (-2 * s**3 + 3 * s**2) * xy[k, b]
        + (s**3 - s**2) * vel[k, b] * h
    )


def costs(
    r: Rollouts, inertia_contact: float, friction: np.ndarray, radius: float, rest_by_s: float
) -> np.ndarray:
    """Cost per (candidate, world), m, after issue 13's target: the largest distance, three
    times the larger of the roll after the last step and the displacement after the first
    rest (a pendulum's turning point is a rest, its swing back counts), the coast still to
    come at the end of the horizon (speed / deceleration by rolling resistance), the roll the
    final COM offset would still cause, and 10 cm per second of rest after ``rest_by_s``."""
    coast = r.speed_end * inertia_contact / np.maximum(friction, 1e-3)
    roll = radius * np.arctan2(r.com_h, np.maximum(r.com_depth, 1e-4))
    late = np.maximum(r.rest_s - rest_by_s, 0.0)
    return r.distance + AFTER_WEIGHT * np.maximum(r.post, r.after_rest) + coast + roll + 0.1 * late
