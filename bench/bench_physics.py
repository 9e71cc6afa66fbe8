#!/usr/bin/env python3
"""Physics benchmark of glory_sim.model: steps/s and real-time factor at dt = 0.01 s.

Prints, for the `static` and `complete` levels (with the weights frozen, and with weights 2
and 4 stepping in opposite directions every period, sweeping 3 cm back and forth inside their
travel, so the complete level's reaction terms are really evaluated), the cost of one step and
the real-time factor on one core (the best of ``--repeat`` runs: the least disturbed by other
load), and the same for MuJoCo with the same ball at 1 ms steps (the step its stable rolling
contact needs). Figures, not a test; the one assertion is that the stepping rows really step
(no command refused, the weights moved).
Usage: bench_physics.py [--seconds S] [--repeat N]
"""

import argparse
import time

from glory_sim.model import Model, make_params, mass_properties, preset_quaternion

SWEEP_STEPS = 100  # one sweep: 100 steps of 0.3 mm = 3 cm, inside the 0.05-0.21 m travel


def sweep_commands(n: int) -> list[tuple[int, int, int, int]]:
    """Weight 2 in and weight 4 out for a sweep, hold one step (no 1 -> -1 reversal), back."""
    period = 2 * SWEEP_STEPS + 2
    cmds = []
    for k in range(n):
        phase = k % period
        if phase < SWEEP_STEPS:
            cmds.append((0, -1, 0, 1))
        elif SWEEP_STEPS < phase < 2 * SWEEP_STEPS + 1:
            cmds.append((0, 1, 0, -1))
        else:
            cmds.append((0, 0, 0, 0))
    return cmds


def bench_model(level: str, seconds: float, moving: bool) -> float:
    """Seconds per step; for ``moving`` asserts that every command was applied."""
    m = Model(
        make_params(),
        level=level,
        quat=preset_quaternion('paper_6_1'),
        weight_positions=(0.16, 0.21, 0.14, 0.08),
    )
    n = round(seconds / m.dt)
    cmds = sweep_commands(n)
    start = tuple(m.steps)
    travelled = 0
    t0 = time.perf_counter()
    for k in range(n):
        if moving and any(cmds[k]):
            m.apply_command(cmds[k])
        m.step()
        travelled += moving and any(cmds[k])
    per = (time.perf_counter() - t0) / n
    if moving:
        assert m.refused == 0, f'{m.refused} of {n} commands refused: the weights did not step'
        assert travelled > 0.9 * n, f'only {travelled} of {n} periods stepped'
    else:
        assert tuple(m.steps) == start
    return per


def bench_mujoco(seconds: float):
    import mujoco
    import numpy as np

    p = make_params()
    mp = mass_properties(p, (0.16, 0.21, 0.14, 0.08))
    ig, c, R = np.array(mp.inertia_com), mp.com, p.shell_radius
    xml = f"""<mujoco><option timestep="0.001" cone="elliptic" impratio="10"
      noslip_iterations="20" integrator="implicitfast"/><worldbody>
      <geom type="plane" size="20 20 0.1" friction="1.5 0 0" condim="3"/>
      <body name="ball" pos="0 0 {R}"><freejoint/>
      <inertial pos="{c[0]} {c[1]} {c[2]}" mass="{mp.mass}"
       fullinertia="{ig[0, 0]} {ig[1, 1]} {ig[2, 2]} {ig[0, 1]} {ig[0, 2]} {ig[1, 2]}"/>
      <geom type="sphere" size="{R}" friction="1.5 0 0" condim="3" solref="0.002 1"
       solimp="0.99 0.999 0.0005" mass="0"/></body></worldbody></mujoco>"""
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    d.qpos[3:7] = preset_quaternion('paper_6_1')
    n = round(seconds / m.opt.timestep)
    t0 = time.perf_counter()
    for _ in range(n):
        mujoco.mj_step(m, d)
    el = time.perf_counter() - t0
    return el / n, el / seconds


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--seconds', type=float, default=20.0, help='simulated time per run, s')
    ap.add_argument('--repeat', type=int, default=3, help='runs per row; the best is printed')
    a = ap.parse_args()
    print(
        f'glory_sim.model, dt = 0.01 s, {a.seconds} s simulated per run, best of {a.repeat} '
        '(one core)'
    )
    rows = (('static', False), ('static', True), ('complete', False), ('complete', True))
    for level, moving in rows:
        per = min(bench_model(level, a.seconds, moving) for _ in range(max(1, a.repeat)))
        what = 'weights stepping' if moving else 'weights frozen'
        print(
            f'  {level:8s} {what:17s}: {per * 1e6:7.1f} us/step, {1.0 / per:9.0f} steps/s, '
            f'real-time factor {0.01 / per:7.1f}x'
        )
    try:
        per, frac = bench_mujoco(a.seconds)
        print(
            f'  mujoco   dt = 1 ms        : {per * 1e6:7.1f} us/step, {1.0 / per:9.0f} steps/s, '
            f'real-time factor {1.0 / frac:7.1f}x'
        )
    except ImportError:
        print('  mujoco not installed: skipped')


if __name__ == '__main__':
    main()
