"""The robot's firmware (ATmega328P, 16 MHz) measured in the cycle-accurate simulator (simavr).

    .venv/bin/python bench/bench_firmware.py            # everything (a few minutes)
    .venv/bin/python bench/bench_firmware.py --quick    # shorter streams, fewer reboot points

Figures, all in simulated cycles (never wall time): flash, RAM (static + the stack's
high-water mark), EEPROM; the MAC and a frame's decoding (worst, typical); the UART receive
interrupt's latency at 6200 bit/s; the CPU share at 100 and 200 steps/s; the step edges
against the Python model's times (jitter); the differential streams (noisy, forged and
replayed, issue 25's freshness cases, a reboot at every EEPROM byte of a reservation write):
the pin trace against the model, and the steps from frames that must not run. Needs gcc-avr,
avr-libc, simavr and libsimavr-dev (the script says how to install them).
"""

from __future__ import annotations

import argparse
from pathlib import Path
import statistics
import sys

from glory_radio.channel import ChannelOptions, NoisyChannel
from glory_radio.mcu_v2 import McuV2Options
from glory_testing import radio_avr as ra
from glory_testing import radio_freshness as fr
from glory_testing.radio_injection_v2 import (
    end_us,
    frames_of,
    on_time,
    through_channel,
    time_counter,
    transmit,
)
import numpy as np

KEY, WRONG = ra.KEY, ra.WRONG_KEY
T0 = fr.T0
BOOT = ra.BOOT_US
MHZ = ra.CYC_PER_US
stacks: list[int] = []


def run(fw, chunks, world0, end, **kw) -> ra.Trace:
    tr = ra.run(fw, chunks, world0, ra.eeprom_image(KEY), end - world0, **kw)
    stacks.append(tr.stack_bytes)
    return tr


def check(tr, opts=None) -> tuple[ra.Match, list]:
    applied, boots = ra.model_steps(tr, KEY, opts)
    m = ra.compare(tr, applied)
    return m, applied


def spans(pairs) -> list[int]:
    return [e - s for s, e in pairs]


def figure(name: str, value: str) -> None:
    print(f'| {name} | {value} |')


def cpu_share(fw, rate: int, batch: int, seconds: float) -> tuple[list[float], ra.Trace]:
    """Busy share of each whole simulated second of a planner-like stream at ``rate``."""
    n = int(seconds * rate / batch)
    tx = transmit(KEY, n, seed=21, batch=batch, step_rate=rate, stop_every=50, t0_us=T0 + BOOT)
    chunks = on_time(tx)
    tr = run(fw, chunks, T0, end_us(tx) + 300_000)
    first = 2  # seconds 0-1: boot (the RTC's second) and the first frames
    last = (end_us(tx) - T0) // 1_000_000  # the last whole second with traffic
    return [b / 16e6 for b in tr.busy[first:last]], tr


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--quick', action='store_true', help='shorter streams, fewer reboot points')
    args = ap.parse_args()
    missing = ra.missing_tools()
    if missing:
        print(f'bench_firmware: {missing}')
        return 1
    fw = ra.build()
    fw200 = ra.build(step_rate=200)
    secs = 6 if args.quick else 20
    print('## Firmware in simavr (ATmega328P, 16 MHz), all figures in simulated cycles\n')
    print('| figure | value |\n|---|---|')

    # -- CPU share, frames, MAC, UART, jitter on long planner-like streams -------------------
    share100, tr100 = cpu_share(fw, 100, 3, secs)
    share200, tr200 = cpu_share(fw200, 200, 5, secs)
    idle = run(fw, [], T0, T0 + 4_000_000)
    idle_share = [b / 16e6 for b in idle.busy[1:4]]
    macs = spans(tr100.macs + tr200.macs)
    frames_all = spans(tr100.frames + tr200.frames)
    with_mac = sorted(f for f in frames_all if f > 20_000)
    without = sorted(f for f in frames_all if f <= 20_000)
    figure(
        'MAC (grx2_mac: one BLAKE2s compression), per frame',
        f'typical {statistics.median(macs):.0f}, worst {max(macs)} cycles '
        f'({statistics.median(macs) / MHZ / 1000:.2f} / {max(macs) / MHZ / 1000:.2f} ms); '
        f'{len(macs)} frames',
    )
    figure(
        'frame decoding incl. the MAC (grx2_feed of its delimiter: framing, checks, freshness, '
        'MAC, rules)',
        f'typical {statistics.median(with_mac):.0f}, worst {max(with_mac)} cycles '
        f'({statistics.median(with_mac) / MHZ / 1000:.2f} / {max(with_mac) / MHZ / 1000:.2f} ms)',
    )
    if without:
        figure(
            'a frame refused before its MAC (unsynced short frame, stale time)',
            f'typical {statistics.median(without):.0f}, worst {max(without)} cycles',
        )
    figure('the estimate these replace', '0.9-1.2 ms per frame at 16 MHz (14 200-19 000 cycles)')
    lat = [int(x) for x in tr100.summary['uart_latency_cycles'][:2]]
    lat2 = [int(x) for x in tr200.summary['uart_latency_cycles'][:2]]
    figure(
        'UART receive interrupt latency at 6200 bit/s (RXC raised -> UDR0 read)',
        f'mean {lat[1]}, worst {max(lat[0], lat2[0])} cycles ({max(lat[0], lat2[0]) / MHZ:.1f} '
        f'us; a byte lasts 1613 us, the UART holds 2)',
    )
    for rate, share in ((100, share100), (200, share200)):
        mu, sd = statistics.mean(share), statistics.pstdev(share)
        figure(
            f'CPU share at {rate} steps/s ({"3" if rate == 100 else "5"} steps per frame), '
            f'{len(share)} s',
            f'{100 * mu:.1f} % mean, {100 * (mu + 2 * sd):.1f} % at 2 sigma, '
            f'{100 * max(share):.1f} % worst second (target <= 25 % at 200)',
        )
    figure(
        'CPU share idle (the 1 kHz tick, the LED)', f'{100 * statistics.mean(idle_share):.1f} %'
    )
    for rate, tr, opts in (
        (100, tr100, None),
        (200, tr200, McuV2Options(step_rate=200.0, playout_depth=20)),
    ):
        m, applied = check(tr, opts)
        want = [a.t_us for a in applied if any(a.directions)]
        got = [tr.world0_us + c / 16 for c, _ in tr.steps()]
        dev = np.array(got[: len(want)]) - np.array(want) - ra.STEP_DELAY_US
        jit = dev - dev.mean()  # the edge against its schedule, the constant latency removed
        late = tr.var16(fw.elf if rate == 100 else fw200.elf, 'steps_late')
        figure(
            f'step edges at {rate} steps/s: pins vs the model (+{ra.STEP_DELAY_US / 1000:g} ms '
            'output delay)',
            f'{m.executed} steps, directions {"equal" if m.equal_directions else "DIFFER"}; '
            f'constant latency {dev.mean():.1f} us; jitter {jit.std():.1f} us rms, '
            f'{2 * jit.std():.1f} us at 2 sigma, worst {np.abs(jit).max():.1f} us (target '
            f'<= 50 us); worst |dev| {np.abs(dev).max():.1f} us; {late} steps output late',
        )

    # -- differential streams ------------------------------------------------------------------
    print('\n| stream | steps on the pins = model | worst deviation | must not run |')
    print('|---|---|---|---|')
    rng = np.random.default_rng(2)
    n_noisy = 600 if args.quick else 2000
    pauses = {int(k): int(rng.integers(300_000, 900_000)) for k in rng.integers(0, n_noisy, 8)}
    tx = transmit(KEY, n_noisy, seed=5, stop_every=20, t0_us=T0 + BOOT, pauses=pauses)
    ch = NoisyChannel(ChannelOptions(ber=2e-3, p_drop=2e-3, p_insert=2e-3, p_burst=2e-3, seed=3))
    chunks = through_channel(tx, ch, seed=6)
    tr = run(fw, chunks, T0, chunks[-1][0] + 1_000_000)
    m, _ = check(tr)
    c = tr.counters
    print(
        f'| noisy (BER 2e-3, drops, inserts, bursts; {len(pauses)} pauses) | {m.executed} / '
        f'{m.expected}, {m.equal_directions} | {m.max_dev_us:.0f} us | {c["mac_fail"]} MAC '
        f'failures, {c["rejected_length"] + c["rejected_cobs"]} malformed, '
        f'{c["watchdog_trips"]} watchdog trips |'
    )
    counter, clock = time_counter(None)
    mission = transmit(KEY, 300, seed=7, counter=counter, clock=clock, t0_us=T0 + BOOT)
    t_attack = end_us(mission) + 500_000
    forged = transmit(WRONG, 300, seed=8, t0_us=t_attack)
    frames = frames_of(mission)
    shuffled = [frames[int(i)] for i in rng.permutation(len(frames))]
    attack = sorted(on_time(forged) + ra.at_link_rate(end_us(forged), shuffled))
    t_live = attack[-1][0] + 1_000_000
    live = transmit(KEY, 100, seed=9, counter=counter, clock=clock, t0_us=t_live)
    tr = run(fw, on_time(mission) + attack + on_time(live), T0, end_us(live) + 1_000_000)
    m, _ = check(tr)
    lo, hi = (t_attack - T0) * 16, (t_live - T0) * 16
    edges = [cyc for cyc, pin, _ in tr.pins if pin in ('B0', 'B1', 'B2', 'B3') and lo < cyc < hi]
    print(
        f'| {len(forged.frames)} forged + {len(frames)} replayed (shuffled), then live | '
        f'{m.executed} / {m.expected}, {m.equal_directions} | {m.max_dev_us:.0f} us | '
        f'{len(edges)} STEP edges during the attack |'
    )
    scenarios = {
        'recorded while off, played at power-up (link rate)': ra.recorded_at_link_rate(KEY),
        'held back 1 s': fr.held_back(KEY, fr.S),
        'held back 4 s': fr.held_back(KEY, 4 * fr.S),
        'held stop frame 2 s': fr.held_stop_frame(KEY, 2 * fr.S),
        'held stop frame 0.4 s': fr.held_stop_frame(KEY, 400_000),
        'bridge restart, base clock +5 s': fr.restart_and_clock_step(
            KEY, Path('/tmp/bench_fw_ctr_a'), 5 * fr.S
        ),
        'bridge restart, base clock -5 s': fr.restart_and_clock_step(
            KEY, Path('/tmp/bench_fw_ctr_b'), -5 * fr.S
        ),
        'every 2nd short frame jammed': fr.selectively_jammed(KEY, 2),
    }
    for name, sc in scenarios.items():
        if args.quick and 'held back 4' in name:
            continue
        tr = run(fw, sc.chunks, sc.power_up_us - BOOT, sc.end_us)
        m, applied = check(tr)
        held = [a for a in applied if any(a.directions) and a.counter in sc.held]
        c = tr.counters
        note = ' (accepted by design: within max_frame_age)' if '0.4' in name else ''
        cold = tr.var16(fw.elf, 'nv_cold_writes') - 1  # the boot's reservation write is one
        print(
            f'| {name} | {m.executed} / {m.expected}, {m.equal_directions} | '
            f'{m.max_dev_us:.0f} us | {len(held)} steps from held frames{note}; stale_time '
            f'{c["stale_time"]}, clock_jumps {c["clock_jumps"]}, loss_trips {c["loss_trips"]}, '
            f'frames that waited for an EEPROM write {cold} |'
        )
    for p in (Path('/tmp/bench_fw_ctr_a'), Path('/tmp/bench_fw_ctr_b')):
        p.unlink(missing_ok=True)
    print('| held back 1 h | not run: an hour of simulated time | | |')

    # -- reboots in the EEPROM window -----------------------------------------------------------
    points = [0, 1, 5, 10, 11, 15, 20] if args.quick else [0, *range(1, 21)]
    bad = 0
    worst = 0.0
    equal = True
    for k in points:
        tr, _ = ra.reboot_run(fw, KEY, k)
        stacks.append(tr.stack_bytes)
        m, applied = check(tr)
        equal &= m.equal_directions
        worst = max(worst, m.max_dev_us)
        reset = tr.world_us(tr.resets[0])
        before = {a.counter for a in applied if a.t_us < reset and a.reason == 0}
        after = [a for a in applied if a.t_us >= reset and a.reason == 0]
        steps = [(a.counter, a.index) for a in applied if a.reason == 0]
        bad += len([a for a in after if a.counter in before]) + len(steps) - len(set(steps))
    print(
        f'| a power cycle after EEPROM byte write k = {points[0]}..{points[-1]} ({len(points)} '
        f"runs: the boot's reservation cell, bytes 1-10, a background one, 11-20; 0: between "
        f'writes), the mission replayed at the next boot | {"all equal" if equal else "DIFFER"} '
        f'| {worst:.0f} us | {bad} steps replayed or run twice |'
    )

    print('\n| memory | value |\n|---|---|')
    figure('flash (.text + .data)', f'{fw.flash} B of 32768 (target <= 24576)')
    figure('RAM, static (.data + .bss)', f'{fw.ram} B')
    figure('stack, high-water mark over all runs (painted at boot)', f'{max(stacks)} B')
    figure('RAM in all', f'{fw.ram + max(stacks)} B of 2048 (target <= 1536)')
    figure('EEPROM', '656 B of 1024 (counter ring 640 B, key 16 B)')
    figure('flash at 200 steps/s (STEP_RATE=200)', f'{fw200.flash} B')
    return 0


if __name__ == '__main__':
    sys.exit(main())
