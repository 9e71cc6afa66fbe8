"""Batched rollouts of stop-sequence candidates (pure numpy + glory_sim's dynamics).

Every candidate run list is simulated from every "world" (the trigger state on glory_sim's
`Model` with one rolling resistance each) as one numpy batch: `dynamics.rkmk4_array`, the
same equations and integrator as `Model.step` at the static level, elementwise over the
batch. A step of the batch costs about ten single-model steps, whatever its size, so a few
dozen rollouts cost what three did one by one.

The weights' mass properties are affine in each weight's position plus a quadratic inertia
term (`Model.props`: m d s for the first moment, m d^2 (E - s s^T) for the inertia), so they
are evaluated for the whole batch as ``P0 + d A + d^2 B`` with A, B read off `Model.props`.

The statuses of a candidate are applied as the robot applies them: one per step, no missed
steps; the caller has checked them (`check_runs`: no reversal, inside the travel).
"""

from __future__ import annotations

from dataclasses import dataclass
import math

from glory_sim.model import Model, dynamics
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


def _props_basis(model: Model) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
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
    (`Rollouts`). While statuses play, one integrator step spans ``stride`` statuses with
    the mass properties averaged over them (the COM moves 0.03 mm a status: ``stride`` 5
    moves the predicted track by well under a millimetre, `test_stop_sequence.py`); once
    every candidate's statuses are done the weights are frozen and the batch steps
    ``settle_dt`` at a time (RK4 on a pendulum of a period of seconds)."""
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
    bases = [_props_basis(m) for m, _ in worlds]
    P0 = np.stack([b[0] for b in bases])[world]  # (N W, 10)
    A = np.stack([b[1] for b in bases])[world]  # (N W, 4, 10)
    Bq = np.stack([b[2] for b in bases])[world]
    g = tuple(np.array([m.gravity_at(*m.position) for m, _ in worlds])[world].T)  # 3 x (N W)
    cr = np.array([c for _, c in worlds], dtype=float)[world]
    x = tuple(
        np.array([(*m.position, *m.quat, *m.omega_body)[i] for m, _ in worlds])[world]
        for i in range(9)
    )
    steps = np.array([m.steps for m, _ in worlds], dtype=float)[world]
    n_fine = n_status // stride
    horizon = n_fine + n_settle
    xy = np.empty((horizon + 1, n_c * n_w, 2))
    t = np.zeros(horizon + 1)
    xy[0, :, 0], xy[0, :, 1] = x[0], x[1]
    # weight positions after each status (m), (N W, n_status + 1, 4)
    d_all = step_len * (
        steps[:, None, :]
        + np.concatenate([np.zeros((n_c * n_w, 1, 4)), np.cumsum(status[cand], axis=1)], axis=1)
    )

    def props(d: np.ndarray, d2: np.ndarray) -> tuple:
        Pm = P0 + np.einsum('bi,bij->bj', d, A) + np.einsum('bi,bij->bj', d2, Bq)
        return tuple(Pm[:, j] for j in range(10))

    for k in range(n_fine):
        w = d_all[:, k * stride + 1 : (k + 1) * stride + 1]
        P = props(w.mean(axis=1), (w * w).mean(axis=1))
        x = dynamics.rkmk4_array(x, stride * dt, P, g, R, cr, cs)
        xy[k + 1, :, 0], xy[k + 1, :, 1] = x[0], x[1]
        t[k + 1] = t[k] + stride * dt
    d = d_all[:, -1]
    P = props(d, d * d)
    for k in range(n_fine, horizon):
        x = dynamics.rkmk4_array(x, settle_dt, P, g, R, cr, cs)
        xy[k + 1, :, 0], xy[k + 1, :, 1] = x[0], x[1]
        t[k + 1] = t[k] + settle_dt
    end = -(-lengths[cand] // stride)  # the sample at (or just after) the last status
    return _figures(xy, t, end, P, x, (n_c, n_w))


def _figures(
    xy: np.ndarray, t: np.ndarray, end: np.ndarray, P: tuple, x: tuple, shape: tuple[int, int]
) -> Rollouts:
    """The `Rollouts` of a batch's tracks ``xy`` (horizon + 1, B, 2) m at times ``t`` s;
    ``end``: each element's sample of its last status; ``P``, ``x``: the final mass
    properties and state (for the COM at the end); ``shape``: (candidates, worlds)."""
    horizon = len(t) - 1
    disp = np.hypot(xy[:, :, 0] - xy[0, :, 0], xy[:, :, 1] - xy[0, :, 1])
    speed = np.hypot(*np.diff(xy, axis=0).transpose(2, 0, 1)) / np.diff(t)[:, None]
    slow = speed < REST_SPEED
    rest = np.where(slow.any(axis=0), np.argmax(slow, axis=0), horizon)
    rest_s = t[rest]
    idx = np.arange(horizon + 1)[:, None]
    b_all = np.arange(xy.shape[1])
    xr = xy[np.minimum(rest + 1, horizon), b_all]  # the position at rest
    after = np.where(idx >= rest + 1, np.hypot(*(xy - xr).transpose(2, 0, 1)), 0.0).max(axis=0)
    xe = xy[end, b_all]
    post = np.where(idx >= end, np.hypot(*(xy - xe).transpose(2, 0, 1)), 0.0).max(axis=0)
    # the COM at the end in the map frame (body COM rotated by the final quaternion)
    M = P[0]
    c_body = np.stack([P[1] / M, P[2] / M, P[3] / M])
    qw, qx, qy, qz = x[2], x[3], x[4], x[5]
    rot = np.array(
        [
            [1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy)],
            [2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qw * qx)],
            [2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy)],
        ]
    )
    c_world = np.einsum('ijb,jb->ib', rot, c_body)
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
