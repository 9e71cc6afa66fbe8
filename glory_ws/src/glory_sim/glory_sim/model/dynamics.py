"""Equations of motion and the integrator (the hot path: plain floats).

`accel`, `dexpinv` and `rkmk4` are plain arithmetic, so they also run elementwise on numpy
arrays: `rkmk4_array` integrates a batch of independent rollouts at once (the fit's
segments and their finite-difference perturbations), with the same equations and tableau.
`rkmk4_batch` steps many rollouts over many steps with plain loops over `rkmk4`: slow in
Python, it is the source `glory_sim.model.jit` compiles (numba) for the planner's stop
sequence, the same functions with their callees compiled, tested equal to the model.

The ball is a rigid body (shell, motors, screws) plus four point-mass weights on body-fixed
spokes, rolling without slip on the floor z = 0 (Sec. 4.5). Everything here is expressed in
the BODY frame. With d = R n (contact point -> centre, n the floor normal), q_k the
particles' positions about the centre, rho_k = d + q_k, the balance of moments about the
contact point of the mass-accelerations (derivation in docs/dynamic_model.md) reads

    I_P w' = M rho x g - d x (w x (w x m1)) - w x (I_O w) - tau_react + tau_f        (*)
    tau_react = d x (2 w x m1') + d x m1'' + I_O' w          (complete level only, Eq. (1))

I_O: inertia about the centre, m1 = M c: first moment, I_P = inertia about the contact point
(transfer of axis, Eqs. (6)-(7)), ' = time derivative in the body frame due to the weights'
motion along the spokes. The `static` level (Eq. (2)) drops tau_react and freezes the weights
within a step. tau_f: viscous rolling resistance and spin damping.

Kinematics: q' = q * (0, w)/2 (w in body frame); no slip: v_O = w_world x (0, 0, R).
Integrator: 4th-order Runge-Kutta-Munthe-Kaas on SO(3) (orientation updated by the
quaternion exponential, so it stays a rotation to round-off); the translational state is
integrated with the same RK4 tableau.

A "props" tuple is (M, m1x, m1y, m1z, Ixx, Iyy, Izz, Ixy, Ixz, Iyz) (body frame, about the
centre). A "rates" tuple is (m1'x, m1'y, m1'z, m1''x, m1''y, m1''z, Ixx', Iyy', Izz', Ixy',
Ixz', Iyz') or None. A state tuple is (x, y, qw, qx, qy, qz, wbx, wby, wbz).
"""

from __future__ import annotations

import math

from glory_common.rotations import quat_wxyz_multiply
import numpy as np


def accel(q, w, P, D, g, R, cr, cs):
    """Angular acceleration (body frame) and centre velocity (world x, y) from (*).

    q: quaternion (w, x, y, z); w: body angular velocity, rad/s; P: props; D: rates or None;
    g: world gravity vector, m/s^2; R: shell radius, m; cr, cs: rolling resistance and spin
    damping, N m s/rad. Returns (aw_x, aw_y, aw_z, v_x, v_y).

    One function of ~100 lines on purpose: it is the moment balance (*) read top to bottom,
    one term per block, sharing the rotation rows, d and M rho; split into functions, those
    intermediates would be passed around or recomputed, and each call costs in the hot path
    (4 evaluations per step, and elementwise over arrays in `rkmk4_array`).
    """
    qw, qx, qy, qz = q
    w0, w1, w2 = w
    M, mx, my, mz, Ixx, Iyy, Izz, Ixy, Ixz, Iyz = P
    # rotation matrix rows (body -> world)
    r00 = 1.0 - 2.0 * (qy * qy + qz * qz)
    r01 = 2.0 * (qx * qy - qw * qz)
    r02 = 2.0 * (qx * qz + qw * qy)
    r10 = 2.0 * (qx * qy + qw * qz)
    r11 = 1.0 - 2.0 * (qx * qx + qz * qz)
    r12 = 2.0 * (qy * qz - qw * qx)
    r20 = 2.0 * (qx * qz - qw * qy)
    r21 = 2.0 * (qy * qz + qw * qx)
    r22 = 1.0 - 2.0 * (qx * qx + qy * qy)
    gx, gy, gz = g
    # gravity in the body frame
    gb0 = r00 * gx + r10 * gy + r20 * gz
    gb1 = r01 * gx + r11 * gy + r21 * gz
    gb2 = r02 * gx + r12 * gy + r22 * gz
    # d = R n: contact point -> centre, body frame (n = world z)
    d0 = R * r20
    d1 = R * r21
    d2 = R * r22
    # rho = d + c, times M: M rho = M d + m1
    p0 = M * d0 + mx
    p1 = M * d1 + my
    p2 = M * d2 + mz
    # gravity moment about the contact point: M rho x g (Eq. (3)-(4) generalised)
    t0 = p1 * gb2 - p2 * gb1
    t1 = p2 * gb0 - p0 * gb2
    t2 = p0 * gb1 - p1 * gb0
    # I_O w and w x (I_O w)
    h0 = Ixx * w0 + Ixy * w1 + Ixz * w2
    h1 = Ixy * w0 + Iyy * w1 + Iyz * w2
    h2 = Ixz * w0 + Iyz * w1 + Izz * w2
    t0 -= w1 * h2 - w2 * h1
    t1 -= w2 * h0 - w0 * h2
    t2 -= w0 * h1 - w1 * h0
    # d x (w x (w x m1)) ; w x (w x m1) = w (w.m1) - m1 |w|^2
    wm = w0 * mx + w1 * my + w2 * mz
    ww = w0 * w0 + w1 * w1 + w2 * w2
    c0 = w0 * wm - mx * ww
    c1 = w1 * wm - my * ww
    c2 = w2 * wm - mz * ww
    t0 -= d1 * c2 - d2 * c1
    t1 -= d2 * c0 - d0 * c2
    t2 -= d0 * c1 - d1 * c0
    if D is not None:
        # Eq. (1) reaction term sum rho_k x m a_rel,k = d x (2 w x m1') + d x m1'' + I_O' w
        u0, u1, u2, a0, a1, a2, jxx, jyy, jzz, jxy, jxz, jyz = D
        e0 = 2.0 * (w1 * u2 - w2 * u1) + a0
        e1 = 2.0 * (w2 * u0 - w0 * u2) + a1
        e2 = 2.0 * (w0 * u1 - w1 * u0) + a2
        t0 -= d1 * e2 - d2 * e1 + jxx * w0 + jxy * w1 + jxz * w2
        t1 -= d2 * e0 - d0 * e2 + jxy * w0 + jyy * w1 + jyz * w2
        t2 -= d0 * e1 - d1 * e0 + jxz * w0 + jyz * w1 + jzz * w2
    # friction: rolling resistance on the horizontal part of w, spin damping on the vertical
    n0 = r20
    n1 = r21
    n2 = r22
    wn = w0 * n0 + w1 * n1 + w2 * n2
    dc = (cr - cs) * wn
    t0 += -cr * w0 + dc * n0
    t1 += -cr * w1 + dc * n1
    t2 += -cr * w2 + dc * n2
    # I_P = I_O + M[(|d|^2 + 2 d.c) E - (d d^T + d c^T + c d^T)]  (transfer of axis to P)
    dd = R * R
    dm = d0 * mx + d1 * my + d2 * mz
    s = M * dd + 2.0 * dm
    a00 = Ixx + s - M * d0 * d0 - 2.0 * d0 * mx
    a11 = Iyy + s - M * d1 * d1 - 2.0 * d1 * my
    a22 = Izz + s - M * d2 * d2 - 2.0 * d2 * mz
    a01 = Ixy - M * d0 * d1 - d0 * my - mx * d1
    a02 = Ixz - M * d0 * d2 - d0 * mz - mx * d2
    a12 = Iyz - M * d1 * d2 - d1 * mz - my * d2
    # solve the symmetric 3x3 system by cofactors
    k00 = a11 * a22 - a12 * a12
    k01 = a02 * a12 - a01 * a22
    k02 = a01 * a12 - a02 * a11
    k11 = a00 * a22 - a02 * a02
    k12 = a01 * a02 - a00 * a12
    k22 = a00 * a11 - a01 * a01
    inv = 1.0 / (a00 * k00 + a01 * k01 + a02 * k02)
    # centre velocity from no slip: v = w_world x (0, 0, R)
    ww0 = r00 * w0 + r01 * w1 + r02 * w2
    ww1 = r10 * w0 + r11 * w1 + r12 * w2
    return (
        (k00 * t0 + k01 * t1 + k02 * t2) * inv,
        (k01 * t0 + k11 * t1 + k12 * t2) * inv,
        (k02 * t0 + k12 * t1 + k22 * t2) * inv,
        R * ww1,
        -R * ww0,
    )


def qmul_exp(q, t0, t1, t2):
    """q * exp(theta) (body-frame increment), not normalised."""
    a = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
    if a < 1e-8:
        c = 1.0 - a * a / 8.0
        s = 0.5 - a * a / 48.0
    else:
        c = math.cos(0.5 * a)
        s = math.sin(0.5 * a) / a
    return quat_wxyz_multiply(q, (c, t0 * s, t1 * s, t2 * s))


def dexpinv(t0, t1, t2, w0, w1, w2):
    """Theta' for R = R0 exp(Theta), R' = R [w]x: w + Theta x w / 2 + Theta x (Theta x w) / 12."""
    c0 = t1 * w2 - t2 * w1
    c1 = t2 * w0 - t0 * w2
    c2 = t0 * w1 - t1 * w0
    return (
        w0 + 0.5 * c0 + (t1 * c2 - t2 * c1) / 12.0,
        w1 + 0.5 * c1 + (t2 * c0 - t0 * c2) / 12.0,
        w2 + 0.5 * c2 + (t0 * c1 - t1 * c0) / 12.0,
    )


def qmul_exp_array(q, t0, t1, t2):
    """`qmul_exp` over numpy arrays (sin(a/2)/a = sinc(a/(2 pi))/2, exact at a = 0)."""
    a = np.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
    c = np.cos(0.5 * a)
    s = 0.5 * np.sinc(a * (0.5 / math.pi))
    return quat_wxyz_multiply(q, (c, t0 * s, t1 * s, t2 * s))


def rkmk4_array(state, h, P, g, R, cr, cs):
    """`rkmk4` (static level: props P over the whole step) for a batch of rollouts: every
    entry of `state`, `P`, `g` and `cr`, `cs` may be a numpy array over the batch."""
    return rkmk4(state, h, P, P, P, None, None, None, g, R, cr, cs, qmul_exp_array, np.sqrt)


def rkmk4(state, h, P0, Pm, P1, D0, Dm, D1, g, R, cr, cs, qexp=qmul_exp, sqrt=math.sqrt):
    """One RKMK4 step of length h (s). P0/Pm/P1 and D0/Dm/D1: props and rates at the start,
    middle and end of the step. Returns the new state tuple (quaternion renormalised).
    qexp, sqrt: the quaternion exponential and square root (floats; see `rkmk4_array`)."""
    x, y, qw, qx, qy, qz, w0, w1, w2 = state
    q = (qw, qx, qy, qz)
    hh = 0.5 * h
    # stage 1 (Theta = 0)
    k1 = accel(q, (w0, w1, w2), P0, D0, g, R, cr, cs)
    f1 = (w0, w1, w2)
    # stage 2
    th = (hh * f1[0], hh * f1[1], hh * f1[2])
    wa = (w0 + hh * k1[0], w1 + hh * k1[1], w2 + hh * k1[2])
    k2 = accel(qexp(q, *th), wa, Pm, Dm, g, R, cr, cs)
    f2 = dexpinv(*th, *wa)
    # stage 3
    th = (hh * f2[0], hh * f2[1], hh * f2[2])
    wa = (w0 + hh * k2[0], w1 + hh * k2[1], w2 + hh * k2[2])
    k3 = accel(qexp(q, *th), wa, Pm, Dm, g, R, cr, cs)
    f3 = dexpinv(*th, *wa)
    # stage 4
    th = (h * f3[0], h * f3[1], h * f3[2])
    wa = (w0 + h * k3[0], w1 + h * k3[1], w2 + h * k3[2])
    k4 = accel(qexp(q, *th), wa, P1, D1, g, R, cr, cs)
    f4 = dexpinv(*th, *wa)
    h6 = h / 6.0
    qn = qexp(
        q,
        h6 * (f1[0] + 2.0 * (f2[0] + f3[0]) + f4[0]),
        h6 * (f1[1] + 2.0 * (f2[1] + f3[1]) + f4[1]),
        h6 * (f1[2] + 2.0 * (f2[2] + f3[2]) + f4[2]),
    )
    n = 1.0 / sqrt(qn[0] * qn[0] + qn[1] * qn[1] + qn[2] * qn[2] + qn[3] * qn[3])
    return (
        x + h6 * (k1[3] + 2.0 * (k2[3] + k3[3]) + k4[3]),
        y + h6 * (k1[4] + 2.0 * (k2[4] + k3[4]) + k4[4]),
        qn[0] * n,
        qn[1] * n,
        qn[2] * n,
        qn[3] * n,
        w0 + h6 * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0]),
        w1 + h6 * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1]),
        w2 + h6 * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2]),
    )


def rkmk4_batch(X, h, P, g, R, cr, cs, out):
    """`rkmk4` (static level within each stage) for B independent rollouts over T steps.

    X: (B, 9) start states; h: (T,) step lengths, s; P: (T, 3, B, 10) props at each step's
    start, middle and end; g: (B, 3) gravity, m/s^2; R: radius, m; cr: (B,) rolling
    resistance, cs: spin damping, N m s/rad. Writes the states into ``out`` (T + 1, B, 9)
    (``out[0]`` = X) and returns it. Plain loops over plain floats: `glory_sim.model.jit`
    compiles this same function."""
    for b in range(X.shape[0]):
        s = (X[b, 0], X[b, 1], X[b, 2], X[b, 3], X[b, 4], X[b, 5], X[b, 6], X[b, 7], X[b, 8])
        gb = (g[b, 0], g[b, 1], g[b, 2])
        for i in range(9):
            out[0, b, i] = s[i]
        for k in range(h.shape[0]):
            s = rkmk4(
                s,
                h[k],
                props_of(P, k, 0, b),
                props_of(P, k, 1, b),
                props_of(P, k, 2, b),
                None,
                None,
                None,
                gb,
                R,
                cr[b],
                cs,
            )
            for i in range(9):
                out[k + 1, b, i] = s[i]
    return out


def props_of(P, k, j, b):
    """The props tuple of stage ``j`` of step ``k`` of rollout ``b`` in a (T, 3, B, 10) array."""
    p = P[k, j, b]
    return (p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], p[8], p[9])


def kinetic_energy(q, w, P, R):
    """Kinetic energy of the rigid ball rolling without slip: T = w . I_P w / 2, J."""
    qw, qx, qy, qz = q
    w0, w1, w2 = w
    M, mx, my, mz, Ixx, Iyy, Izz, Ixy, Ixz, Iyz = P
    d0 = R * 2.0 * (qx * qz - qw * qy)
    d1 = R * 2.0 * (qy * qz + qw * qx)
    d2 = R * (1.0 - 2.0 * (qx * qx + qy * qy))
    # velocity of a particle: w x rho; T = (1/2) w.I_O w + (w x d).(M w x d)/2 + (w x d).(w x m1)
    h0 = Ixx * w0 + Ixy * w1 + Ixz * w2
    h1 = Ixy * w0 + Iyy * w1 + Iyz * w2
    h2 = Ixz * w0 + Iyz * w1 + Izz * w2
    v0 = w1 * d2 - w2 * d1
    v1 = w2 * d0 - w0 * d2
    v2 = w0 * d1 - w1 * d0
    u0 = w1 * mz - w2 * my
    u1 = w2 * mx - w0 * mz
    u2 = w0 * my - w1 * mx
    return (
        0.5 * (w0 * h0 + w1 * h1 + w2 * h2)
        + 0.5 * M * (v0 * v0 + v1 * v1 + v2 * v2)
        + (v0 * u0 + v1 * u1 + v2 * u2)
    )
