#!/usr/bin/env python3
"""The stop sequence's computation: CPU per refresh, and how good the plans it chooses are.

Captures the planner's stop states (every stop_sequence_period, as the node snapshots them)
from in-process missions (the Sec. 6.2 mission and two disturbed robots, 8 s), then computes
the stop sequence from each with the sequencer's settings as they are and with other
settings (``--try NAME=VALUE,...``: the stop_sequence module's constants STRIDE and
SETTLE_DT, stop_predict's IDEAL_HOLD, or StopSequenceConfig fields). Each chosen plan is
judged by the sequencer's own cost (the mean over its friction worlds) with status-by-status
rollouts (stride 1, 0.02 s settling): the same yardstick for every setting, so a cheaper
setting that chooses worse plans shows it. Figures: CPU time (time.process_time) per refresh, the
mean judged cost, and per refresh how many plans are more than 5 mm better or worse than
the first setting's. The machine's load average is printed beside them.

Usage: bench/bench_stop_compute.py [--try STRIDE=5,SETTLE_DT=0.2,IDEAL_HOLD=1] ...
"""

from __future__ import annotations

import argparse
from dataclasses import replace
import time

from glory_planner import stop_predict, stop_sequence
from glory_planner.mission import Mission, MissionSpec, PlannerDies, disturbed_spec
from glory_planner.planner import Planner, PlannerConfig
from glory_planner.stop_batch import costs, rollouts
import numpy as np


def capture() -> list:
    """(StopState, cruise_s) of every refresh the planner would compute in three missions."""
    states: list = []

    def keep(st, cruise_s: float):  # the mission's worker hands each snapshot here
        states.append((st, cruise_s))
        return None

    for spec in (MissionSpec(), disturbed_spec(1), disturbed_spec(4)):
        events = (PlannerDies(7.9),)
        m = Mission(replace(spec, duration=8.0, stop_when_settled=0, events=events))
        m.robot.worker.compute = keep
        m.run()
    return states


def judged(seq, runs, worlds) -> float:
    """The sequencer's cost of ``runs`` (mean over the worlds), m, rolled status by status."""
    r = rollouts(worlds, [list(runs)], stop_sequence.HORIZON_S, settle_dt=0.02, stride=1)
    fr = np.array([c for _, c in worlds])[None, :]
    rest_by = stop_sequence.REST_BY_S - seq.cfg.stop_lead_time
    return float(costs(r, seq.robot.inertia_contact, fr, seq.robot.R, rest_by).mean())


def run(seq, states: list, worlds: list, setting: str) -> tuple[np.ndarray, np.ndarray]:
    """CPU s and judged cost m per refresh with ``setting`` ('NAME=VALUE,...')."""
    saved = {}
    for item in filter(None, setting.split(',')):
        name, value = item.split('=')
        owner = next((o for o in (stop_sequence, stop_predict) if hasattr(o, name)), seq.cfg)
        if not hasattr(owner, name):
            raise SystemExit(f'--try {item!r}: no constant or StopSequenceConfig field {name!r}')
        saved[name] = (owner, getattr(owner, name))
        object.__setattr__(owner, name, type(getattr(owner, name))(float(value)))
    cpu, cost = [], []
    try:
        for (st, cruise), w in zip(states, worlds, strict=True):
            c0 = time.process_time()
            plan = seq.compute(st, cruise)
            cpu.append(time.process_time() - c0)
            cost.append(judged(seq, plan.runs, w) if plan is not None else np.nan)
    finally:
        for name, (owner, value) in saved.items():
            object.__setattr__(owner, name, value)
    return np.array(cpu), np.array(cost)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        '--try',
        dest='tries',
        action='append',
        default=[],
        metavar='NAME=VALUE,...',
        help='another setting (module constants or StopSequenceConfig fields)',
    )
    args = ap.parse_args()
    states = capture()
    seq = Planner(PlannerConfig()).stop_sequencer
    worlds = [seq.worlds(st, cruise) for st, cruise in states]
    print(f'{len(states)} refreshes captured (Sec. 6.2, disturbed 1 and 4, 8 s each)\n')
    print('| setting | CPU median / p95 ms | judged cost mean mm | vs the first: better / worse |')
    print('|---|---|---|---|')
    first = None
    for setting in ['', *args.tries]:
        cpu, cost = run(seq, states, worlds, setting)
        if first is None:
            first, vs = cost, ''
        else:
            d = cost - first
            vs = f'{int(np.sum(d < -0.005))} / {int(np.sum(d > 0.005))}'
        print(
            f'| {setting or "as is"} | {np.median(cpu) * 1e3:.0f} / '
            f'{np.percentile(cpu, 95) * 1e3:.0f} | {np.nanmean(cost) * 1e3:.1f} | {vs} |',
            flush=True,
        )
    print(f'\nload average {open("/proc/loadavg").read().split()[0]}')


if __name__ == '__main__':
    main()
