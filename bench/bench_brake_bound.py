#!/usr/bin/env python3
"""Physical lower bound of the camera-loss stop (issue 13 Sec. 1): how short can any brake be?

The ball is braked only by moving its centre of mass (COM) against the motion, and the
steppers move the COM at a bounded rate. In the vertical plane of the motion (h: the COM's
horizontal offset ahead of the centre, z: its height; out-of-plane offsets do not brake):

    v' = G h - k v                 (G = M g R / I_P, k = c / I_P: rolling resistance)
    h' = u_h + (v / R) z           (rolling forward turns a lowered COM backward)
    z' = u_z - (v / R) h
    |(u_h, u_z)| <= sigma,  |(h, z)| <= r_max

sigma: the fastest the weights can move the COM in the body frame, (m_w step / M) x the
step rate x sum_i |s_i . e| (the zonotope of the four spokes): at most 2.31 (along a cube
axis of the tetrahedron: an upper bound in every direction) and at least rho = 1.63 (its
inradius: guaranteed in every direction). r_max: the reach of the COM, at most 2.31 x the
weights' half travel. The robot's numbers come from glory_sim's model library
(glory_planner.robot.RobotConstants), the rolling resistance from its parameters.

For each case the slew direction phi(t) (piecewise linear, knots every 0.25 s) is optimised
by coordinate descent; "stop" = the speed first below 1 cm/s (the bench's rest), "stop,
COM back" = the same with |h| <= 0.5 mm at that moment (a stop the ball stays in). The
reaction time tau (camera loss noticed) is rolled at the cruise speed with the cruise COM.
A search finds feasible brakes, so the true minimum can only be slightly lower.

Usage: bench/bench_brake_bound.py [--speed 0.212]
"""

from __future__ import annotations

import argparse
import math

from glory_planner.robot import RobotConstants
import numpy as np

DT = 0.005  # s
T_MAX = 6.0  # s
KNOTS = np.arange(0.0, 4.01, 0.25)  # s
REST = 0.01  # m/s


def brake(phis, v0, h0, z0, sigma, r_max, G, k, R):
    """(distance m, time s, h m at the stop, stopped) of the brake with slew angles ``phis``
    at KNOTS (rad from the forward horizontal; -pi = straight back, -pi/2 = straight down)."""
    v, h, z, x, t = v0, h0, z0, 0.0, 0.0
    cos_t, sin_t = np.cos(phis), np.sin(phis)
    dk = KNOTS[1] - KNOTS[0]
    n = len(KNOTS)
    while t < T_MAX:
        f = min(t / dk, n - 1.000001)
        i = int(f)
        w = f - i
        uh = sigma * ((1 - w) * cos_t[i] + w * cos_t[i + 1])
        uz = sigma * ((1 - w) * sin_t[i] + w * sin_t[i + 1])
        h, z = h + (uh + v * z / R) * DT, z + (uz - v * h / R) * DT
        r = math.hypot(h, z)
        if r > r_max:
            h, z = h * r_max / r, z * r_max / r
        v += (G * h - k * v) * DT
        x += v * DT
        t += DT
        if v <= REST:
            return x, t, h, True
    return x, t, h, False


def optimise(v0, h0, z0, sigma, r_max, G, k, R, settle: bool):
    """Coordinate descent on the knot angles from the best of a family of one-switch brakes
    (straight back and slightly down, then forward); returns (distance m, time s)."""

    def cost(p):
        x, t, h, stopped = brake(p, v0, h0, z0, sigma, r_max, G, k, R)
        c = x + (0.0 if stopped else 10.0)
        if settle:
            c += 100.0 * max(0.0, abs(h) - 5e-4)
        return c, x, t

    starts = [np.full(len(KNOTS), math.radians(a)) for a in (-170.0, -150.0)]
    for ts in np.arange(0.5, 3.01, 0.25):
        p = np.where(KNOTS < ts, math.radians(-165.0), 0.0)
        starts.append(p)
    starts.sort(key=lambda p: cost(p)[0])
    best = None
    for p in starts[:2]:
        c = cost(p)
        for step in (40.0, 15.0, 5.0, 1.5):
            improved = True
            while improved:
                improved = False
                for i in range(len(p)):
                    for s in (step, -step):
                        q = p.copy()
                        q[i] += math.radians(s)
                        cq = cost(q)
                        if cq[0] < c[0] - 1e-6:
                            p, c, improved = q, cq, True
        if best is None or c[0] < best[0]:
            best = c
    c, x, t = best
    return (x, t) if c < 10.0 else (math.inf, math.inf)


CRUISE_Z = -0.0045  # m: the planner's cruise COM (cruise_com_depth) with margin, the rows used
REACTION = 0.15  # s: pose_timeout, the shortest reaction to a camera loss


def bound(
    speed: float,
    reaction: float = REACTION,
    cruise_z: float = CRUISE_Z,
    settle: bool = False,
    worst: bool = True,
) -> tuple[float, float]:
    """The fastest brake from ``speed`` (m/s) at the loss: (distance m, time s), including
    the ``reaction`` (s) rolled at the cruise; the slew of the worst direction (the
    inradius; ``worst=False``: the best, along a cube axis), the cruise COM ``cruise_z``
    (m, < 0 below the centre); ``settle``: the COM also back over the contact point at the
    stop (a rest the ball stays in). The issue 24 target is 1.1 x the distance of
    ``bound(V)`` (bench_faults.py prints it per case)."""
    rb = RobotConstants.from_params()
    p = rb.params
    c = p.rolling_resistance
    per = rb.weight_mass * rb.step / rb.mass
    half = rb.weight_mass / rb.mass * 0.5 * (p.travel_max - p.travel_min)
    cube = 4.0 / math.sqrt(3.0)
    sig = (rb.rho if worst else cube) * per * p.max_step_rate
    h0 = c * speed / (rb.mass * rb.gravity * rb.R)
    k = c / rb.inertia_contact
    x, t = optimise(speed, h0, cruise_z, sig, cube * half, rb.accel_gain(), k, rb.R, settle)
    return x + speed * reaction, t + reaction


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--speed', type=float, default=0.212, help='cruise speed at the loss, m/s')
    args = ap.parse_args()
    rb = RobotConstants.from_params()
    p = rb.params
    G, R = rb.accel_gain(), rb.R
    c = p.rolling_resistance
    k = c / rb.inertia_contact
    per = rb.weight_mass * rb.step / rb.mass  # m of COM per step of one motor
    f = p.max_step_rate
    half = rb.weight_mass / rb.mass * 0.5 * (p.travel_max - p.travel_min)
    cube = 4.0 / math.sqrt(3.0)
    v0 = args.speed
    h0 = c * v0 / (rb.mass * rb.gravity * R)  # the cruise's COM ahead (rolling resistance)
    print(
        f'G = {G:.2f} 1/s^2, k = c / I_P = {k:.3f} 1/s (c = {c} N m s/rad), COM per step '
        f'{per * 1e6:.1f} um, slew {rb.rho * per * f * 1e3:.2f} (inradius) .. '
        f'{cube * per * f * 1e3:.2f} (max) mm/s at {f:g} steps/s, reach '
        f'{rb.rho * half * 1e3:.1f} .. {cube * half * 1e3:.1f} mm; cruise {v0} m/s with the '
        f'COM {h0 * 1e3:.2f} mm ahead'
    )
    # cruising with the COM lowered by z needs the slew (v / R) |(h, z)| to hold it
    for sig_name, sig in (('inradius', rb.rho * per * f), ('max', cube * per * f)):
        zc = math.sqrt(max(0.0, (sig * R / v0) ** 2 - h0 * h0))
        print(f'deepest COM a cruise at {v0} m/s can hold ({sig_name} slew): {zc * 1e3:.1f} mm')
    print()
    print(
        '| slew mm/s | reach mm | cruise COM z mm | reaction s | stop: distance m, time s '
        '| stop, COM back: distance m, time s |'
    )
    print('|---|---|---|---|---|---|')
    for sig in (rb.rho * per * f, cube * per * f):
        r_max = cube * half
        for z0 in (0.0, -0.0015, -0.0045):
            x1, t1 = optimise(v0, h0, z0, sig, r_max, G, k, R, settle=False)
            x2, t2 = optimise(v0, h0, z0, sig, r_max, G, k, R, settle=True)
            for tau in (0.0, 0.1, 0.15, 0.18):
                xr = v0 * tau
                print(
                    f'| {sig * 1e3:.2f} | {r_max * 1e3:.1f} | {z0 * 1e3:.1f} | {tau:.2f} | '
                    f'{x1 + xr:.3f}, {t1 + tau:.2f} | {x2 + xr:.3f}, {t2 + tau:.2f} |',
                    flush=True,
                )


if __name__ == '__main__':
    main()
