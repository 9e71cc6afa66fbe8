#!/usr/bin/env python3
"""Radio protocol benchmark: byte budget, link load, latency, MAC cost, noise/forgery/replay.

Usage: .venv/bin/python bench/bench_radio.py [--quick] [--no-processes] [--v1]

Prints, for protocol v2 (the default) unless noted:
 1. the byte budget of every batch size at 6200 bit/s 8N1 (bytes per step, link load at 100
    and 200 steps/s) and of the v1 profiles (--v1 also runs the v1 codec speed and injection);
 2. the link simulated with the real transmitter and receiver classes (TxScheduler + McuV2,
    injected time, planner jitter, stop sequences at 2 Hz): link load, and the latency from
    the planner's publish to the step's execution at the microcontroller, median and p95;
 3. the MAC cost per frame in Python (hashlib) and in C (firmware/glory_rx2.c, compiled here),
    and an estimate for an 8-bit microcontroller at 16 MHz with its method;
 4. 10^6 frames through the harsh channel, 10^6 random frames, 10^6 frames under a wrong key,
    the replay scenarios on 10^5 recorded frames: executed wrong / forged / replayed steps;
    the freshness scenarios (issue 25: recorded at power-up, held 1 s / 4 s / 1 h, a held stop
    frame, restart and base-station clock steps, selective jamming) on the Python receiver;
 5. (unless --no-processes) the same latency measured end to end with real processes:
    this process publishes MotorCommand at 100 and 200 steps/s -> radio_bridge -> pty ->
    mcu_emulator -> /glory/mcu/applied back to this process.
Timings use process CPU time where they measure computation, wall time for the link.
Over 500 lines because it is the one place that measures every figure the radio issue asks for.
"""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path
import shutil
import subprocess
import sys
import tempfile
import time

from glory_radio.channel import ChannelOptions
from glory_radio.framers import V2Framer
from glory_radio.keys import LinkKey
from glory_radio.link import TxOptions, TxScheduler
from glory_radio.mcu import Mcu
from glory_radio.mcu_v2 import McuV2, Reason
from glory_radio.nvstore import EepromCounterStore, TxCounter
from glory_radio.protocol import FrameEncoder, LinkProfile, StreamDecoder
from glory_radio.protocol_v2 import FrameKind, StreamDecoderV2, mac, wire_len
from glory_testing import radio_freshness as fr
from glory_testing.radio_injection import planner_like_codes, run_injection
from glory_testing.radio_injection_v2 import (
    Receiver,
    end_us,
    judge,
    noisy_run,
    on_time,
    time_counter,
    transmit,
)
import numpy as np

REPO = Path(__file__).resolve().parents[1]
FIRMWARE = REPO / 'glory_ws' / 'src' / 'glory_radio' / 'firmware'
BYTES_PER_S = 620.0
HARSH = ChannelOptions(ber=1e-3, p_drop=1e-3, p_insert=1e-3, p_burst=1e-3, burst_max=32, seed=7)
KEY = LinkKey(bytes.fromhex('8f3a2b1c0d9e8f7a6b5c4d3e2f1a0b9c'))
PROFILES_V1 = [
    ('v1 crc16 (old default)', LinkProfile()),
    ('v1 crc16 + history', LinkProfile(history=1)),
    ('v1 crc32', LinkProfile(crc='crc32')),
]


def cpu_best(fn, repeats: int = 3) -> float:
    best = math.inf
    for _ in range(repeats):
        t0 = time.process_time()
        fn()
        best = min(best, time.process_time() - t0)
    return best


# ------------------------------------------------------------------------- 1. budget


def budget_table() -> None:
    print('== 1. byte budget at 6200 bit/s, 8N1 (620 B/s) ==')
    long_extra = wire_len(FrameKind.STEPS, 3, True) - wire_len(FrameKind.STEPS, 3, False)
    print('v2: short frame = head + steps (5 per 4 bytes, base 82) + MAC 4, COBS +1, 0x00 +1;')
    print(
        f'    plus a long frame (+{long_extra} B: 40-bit time counter, frame sequence) every '
        'sync_period = 1 s; stop frame: 1+1+2*runs+4+2 B (+7 when long; the age byte: '
        'issue 24)'
    )
    print(
        f'    freshness costs the long frames {long_extra - 4} B more than the 32-bit counter '
        'did: '
        f'{long_extra - 4} B/s at one long frame per second ({(long_extra - 4) / 6.2:.2f} % of '
        'the link); a short frame carries the time in its 6 counter bits (0 B)'
    )
    print(f'{"steps/frame":>11s} {"wire B":>6s} {"B/step":>6s} {"load@100":>8s} {"load@200":>8s}')
    for n in range(1, 11):
        b = wire_len(FrameKind.STEPS, n, long=False)
        loads = [(r / n * b + long_extra) / BYTES_PER_S for r in (100, 200)]
        print(f'{n:11d} {b:6d} {b / n:6.2f} {loads[0]:8.1%} {loads[1]:8.1%}')
    for runs in (3, 8):
        stop = wire_len(FrameKind.STOP, 0, long=False, stop_runs=runs)
        print(
            f'stop sequence of {runs} runs: {stop} B, at 2 Hz {2 * stop / BYTES_PER_S:.1%}, at '
            f'5 Hz {5 * stop / BYTES_PER_S:.1%} of the link'
        )
    for name, p in PROFILES_V1:
        print(
            f'{name:24s} {p.bytes_per_step} B/step, load@100 {100 * p.bytes_per_step / 620:.1%}, '
            f'max {p.max_rate():.1f} steps/s (no authentication)'
        )


# ------------------------------------------------------------------------- 2. simulated link


def stop_like(runs: int) -> list[tuple[int, int, int, int]]:
    """A stop sequence of ``runs`` runs (3: 20 back, 10 hold, 20 forward; 8: as the planner's
    typically are, 8 runs of 10-60 steps), for the link's load."""
    if runs == 3:
        return [(0, -1, 0, 0)] * 20 + [(0, 0, 0, 0)] * 10 + [(0, 1, 0, 0)] * 20
    statuses = [(1, -1, 1, -1), (1, -1, 1, 0), (1, -1, 1, 1), (0, -1, 1, 1)]
    statuses += [(-1, -1, 0, 0), (-1, 0, -1, 0), (-1, 1, -1, 0), (0, 0, -1, 0)]
    return [s for i, s in enumerate(statuses[:runs]) for _ in range(10 + 7 * i)]


def simulate_link(
    rate: float,
    batch: int,
    seconds: float,
    seed: int = 0,
    stop_hz: float = 2.0,
    stop_runs: int = 3,
) -> dict[str, float]:
    """TxScheduler -> bytes at 620 B/s -> StreamDecoderV2 + McuV2, time in 0.25 ms steps;
    a new stop sequence of ``stop_runs`` runs every 1 / ``stop_hz`` s."""
    rng = np.random.default_rng(seed)
    opts = TxOptions(batch_steps=batch)
    clock = {'t': 0.0}  # the counters: this simulation's time (the receiver's clock too)
    counter = TxCounter(None, wall_us=lambda: int(clock['t'] * 1e6))
    tx = TxScheduler(opts, 0.0, V2Framer(KEY, counter, opts.sync_period))
    tx.set_connected(True, 0.0)
    dec = StreamDecoderV2()
    from glory_radio.mcu_v2 import McuV2Options

    mcu = McuV2(KEY, McuV2Options(step_rate=rate), EepromCounterStore(), 0)
    codes = planner_like_codes(int(rate * seconds) + 10, seed=seed, p_heartbeat=0.0)
    from glory_radio.protocol import DIRECTIONS_OF_CODE

    period = 1.0 / rate
    t_offer = [k * period + rng.uniform(0, 0.002) for k in range(int(rate * seconds))]
    offered: list[float] = []
    executed: list[float] = []
    inflight: list[tuple[float, bytes]] = []
    dt = 0.00025
    k = 0
    next_stop = 0.25 if stop_hz else math.inf
    for i in range(int((seconds + 1.0) / dt)):
        t = clock['t'] = i * dt
        while k < len(t_offer) and t_offer[k] <= t:
            tx.offer(DIRECTIONS_OF_CODE[int(codes[k])], t)
            offered.append(t_offer[k])
            k += 1
        if t >= next_stop and k < len(t_offer):
            tx.set_stop(stop_like(stop_runs), t, t - 0.03)  # computed 30 ms before
            next_stop += 1.0 / stop_hz
        while True:
            data, _ = tx.poll(t)
            if data is None:
                break
            inflight.append((tx.free_at, data))  # the last byte leaves the air at free_at
        while inflight and inflight[0][0] <= t:
            _, data = inflight.pop(0)
            for f in dec.feed(data):
                mcu.on_frame(f, int(t * 1e6))
        for a in mcu.tick(int(t * 1e6)):
            if a.reason == Reason.STEP:
                executed.append(a.t_us * 1e-6)
    n = min(len(executed), len(offered))
    lat = np.array(executed[:n]) - np.array(offered[:n])
    s = tx.stats
    return {
        'load': s.bytes_sent / seconds / BYTES_PER_S,
        'bytes_per_step': s.bytes_sent / max(s.steps_sent, 1),
        'frames_per_s': s.frames_sent / seconds,
        'dropped': s.dropped,
        'executed': n,
        'latency_median_ms': float(np.median(lat)) * 1e3,
        'latency_p95_ms': float(np.percentile(lat, 95)) * 1e3,
        'latency_max_ms': float(lat.max()) * 1e3,
        'stop_frames': s.stop_frames_sent,
    }


def link_figures(seconds: float) -> None:
    print(f'\n== 2. simulated link, {seconds:g} s, planner jitter 0..2 ms ==')
    cases = [
        (100, 3, 0.0, 3),
        (100, 3, 2.0, 3),
        (100, 3, 2.0, 8),
        (100, 3, 5.0, 8),
        (100, 4, 2.0, 3),
        (200, 5, 0.0, 3),
        (200, 5, 2.0, 3),
        (200, 3, 0.0, 3),
    ]
    for rate, batch, stop_hz, runs in cases:
        r = simulate_link(rate, batch, seconds, stop_hz=stop_hz, stop_runs=runs)
        print(
            f'{rate} steps/s, batch_steps {batch}, stop sequence {stop_hz:g} Hz ({runs} runs): '
            f'load {r["load"]:.1%}, '
            f'{r["bytes_per_step"]:.2f} B/step, {r["frames_per_s"]:.1f} frames/s, dropped '
            f'{r["dropped"]}, latency publish->executed median {r["latency_median_ms"]:.1f} ms, '
            f'p95 {r["latency_p95_ms"]:.1f} ms, max {r["latency_max_ms"]:.1f} ms'
        )


# ------------------------------------------------------------------------- 3. MAC cost


def mac_cost(n: int) -> None:
    print('\n== 3. MAC cost per frame ==')
    body = bytes(3)
    t = cpu_best(lambda: [mac(KEY, i, i & 63, body) for i in range(n)])
    print(f'Python hashlib.blake2s (keyed, 4-byte digest): {t / n * 1e6:.2f} us/frame (CPU)')
    tx = bench_rx2_traffic(n // 4)
    t = cpu_best(
        lambda: Receiver(KEY).run(
            [(10**6 * i, tx.wire[i * 600 : (i + 1) * 600]) for i in range(len(tx.wire) // 600 + 1)]
        ),
        1,
    )
    print(f'Python receive (decode + verify + rules): {t / (n // 4) * 1e6:.1f} us/frame (CPU)')
    cc = shutil.which('gcc') or shutil.which('cc')
    if cc is None:
        print('no C compiler: C figures skipped')
        return
    with tempfile.TemporaryDirectory() as tmp:
        exe = Path(tmp) / 'bench_rx2'
        subprocess.run(
            [
                cc,
                '-std=c99',
                '-O2',
                str(FIRMWARE / 'bench_rx2.c'),
                str(FIRMWARE / 'glory_rx2.c'),
                str(FIRMWARE / 'grx2_blake2s.c'),
                '-o',
                str(exe),
            ],
            check=True,
        )
        (Path(tmp) / 'wire').write_bytes(tx.wire)
        out = subprocess.run(
            [str(exe), str(Path(tmp) / 'wire'), KEY.secret.hex()],
            capture_output=True,
            text=True,
            check=True,
        ).stdout
    vals = dict(line.split() for line in out.splitlines())
    mhz = cpu_mhz()
    mac_ns, frame_ns = float(vals['mac_ns']), float(vals['frame_ns'])
    print(
        f'C grx2_mac (one BLAKE2s compression, key block precomputed): {mac_ns:.0f} ns = '
        f'{mac_ns * mhz / 1e3:.0f} cycles at {mhz:.0f} MHz (CPU time)'
    )
    print(
        f'C grx2_feed per received frame (framing + checks + MAC): {frame_ns:.0f} ns = '
        f'{frame_ns * mhz / 1e3:.0f} cycles'
    )
    # 8-bit estimate: one BLAKE2s compression is 80 G functions of 6 32-bit additions, 4 xors
    # and 4 rotations (16, 12, 8, 7 bits), i.e. about 165 AVR cycles each with the operand
    # loads/stores (the 64-byte state does not fit the 32 registers): ~13 200 cycles + ~1 000
    # for the message load and the finalisation. Measured for comparison: BLAKE2s in the
    # Arduino Cryptography Library (rweather, AVR assembly) hashes at 18.54 us/byte on an
    # Arduino Uno at 16 MHz, 1.19 ms per 64-byte block (one compression).
    est_cycles = 80 * 165 + 1000
    print(
        f'8-bit AVR at 16 MHz, estimate: ~{est_cycles} cycles = {est_cycles / 16:.0f} us per '
        'frame by operation count; 1190 us per compression measured by the Arduino Cryptography '
        'Library (18.54 us/byte, Uno). At the link maximum of ~77 frames/s: 9 % of the CPU; '
        'at the default ~34 frames/s: 4 %.'
    )


def bench_rx2_traffic(n: int):
    """Frames sent back to back at 620 B/s from time 0 (byte k at k * 1613 us), so that the
    time counters agree with bench_rx2.c's clock."""
    from glory_testing.radio_fuzz import seed_traffic

    class Traffic:
        wire = seed_traffic(KEY, n)

    return Traffic


def cpu_mhz() -> float:
    try:
        for line in Path('/proc/cpuinfo').read_text().splitlines():
            if line.startswith('cpu MHz'):
                return float(line.split(':')[1])
    except OSError:
        pass
    return float('nan')


# ------------------------------------------------------------------------- 4. security


def security(n: int, n_replay: int) -> None:
    print(f'\n== 4. noise, forgery, replay (v2), {n} frames ==')
    t0 = time.perf_counter()
    tx, rx, verdict, channel = noisy_run(KEY, n, HARSH, seed=11)
    print(
        f'harsh channel ({time.perf_counter() - t0:.0f} s): {n} frames, {tx.steps} steps sent, '
        f'executed exactly {verdict.exact}, reversal holds {verdict.reversal_holds}, watchdog '
        f'holds {verdict.watchdog_holds}; MAC failures {rx.mcu.stats.mac_fail}, decoder '
        f'{rx.decoder.stats.as_dict()}; WRONG STEPS: {verdict.wrong}'
    )
    # Random frames: half random payload bytes, half well-formed with random tags, between
    # live frames (the receiver stays synced, so the forged frames reach the MAC check).
    from glory_testing.radio_injection_v2 import frames_of, random_frames

    t0 = time.perf_counter()
    live = transmit(KEY, n // 25, seed=9, sync_every=1)
    forged = random_frames(n, seed=1)
    rx = Receiver(KEY)
    lf = frames_of(live)
    rx.run(
        (t, f)
        for k, (t, x) in enumerate(on_time(live))
        for f in [x, *forged[25 * k : 25 * k + 25]]
    )
    rx.idle(end_us(live) + 2 * 10**6)
    v = judge(rx.applied, live.frames)
    s = rx.mcu.stats
    print(
        f'random frames ({time.perf_counter() - t0:.0f} s): {n} forged + {len(lf)} live; '
        f'refused for their time {rx.mcu.clock.stats.stale_time + rx.mcu.clock.stats.ahead_time}'
        f' (before any MAC), by the MAC {s.mac_fail}, as from the past {s.stale_counter}; '
        f'accepted {s.frames_ok} (= the live ones); steps not sent by the live transmitter: '
        f'{v.wrong}'
    )
    t0 = time.perf_counter()
    wrong = LinkKey(bytes.fromhex('8f3a2b1c0d9e8f7a6b5c4d3e2f1a0b9d'))
    tx = transmit(wrong, n, seed=2, sync_every=8)
    rx = Receiver(KEY)
    rx.run(
        (int(tx.byte_us[min(i + 59, len(tx.wire) - 1)]), tx.wire[i : i + 60])
        for i in range(0, len(tx.wire), 60)
    )
    rx.idle(int(tx.byte_us[-1]) + 10**6)
    s = rx.mcu.stats
    print(
        f'wrong key ({time.perf_counter() - t0:.0f} s): {n} valid-looking frames; MAC failures '
        f'{s.mac_fail}, unsynced {s.unsynced}; steps executed: {len(rx.applied)}'
    )
    t0 = time.perf_counter()
    replayed = replay_scenarios(n_replay)
    print(f'replay ({time.perf_counter() - t0:.0f} s), {n_replay} recorded frames: {replayed}')
    freshness()


def freshness() -> None:
    """The issue-25 scenarios on the Python receiver: steps executed from frames the robot
    never heard in time (must be 0), and how soon live traffic runs again."""
    print('freshness (issue 25), the Python receiver:')
    with tempfile.TemporaryDirectory() as tmp:
        cases = [
            ('recording played at power-up, 2 s old', fr.recorded_while_off(KEY, 2 * fr.S)),
            ('held back, delivered 1 s late', fr.held_back(KEY, fr.S)),
            ('held back, delivered 4 s late', fr.held_back(KEY, 4 * fr.S)),
            ('held back, delivered 1 h late', fr.held_back(KEY, 3600 * fr.S)),
            ('held stop frame, 2 s late', fr.held_stop_frame(KEY, 2 * fr.S)),
            (
                'bridge restart, then base clock +5 s',
                fr.restart_and_clock_step(KEY, Path(tmp) / 'c', 5 * fr.S),
            ),
            (
                'bridge restart, then base clock -5 s',
                fr.restart_and_clock_step(KEY, Path(tmp) / 'd', -5 * fr.S),
            ),
            ('every 2nd short frame jammed for 4 s', fr.selectively_jammed(KEY, 2)),
        ]
        for name, sc in cases:
            mcu = McuV2(KEY, None, None, sc.power_up_us)
            dec = StreamDecoderV2()
            out = []
            for t, data in sc.chunks:
                for f in dec.feed(data):
                    mcu.on_frame(f, t)
                out += mcu.tick(t)
            held = sum(1 for a in out if a.counter in sc.held and a.reason != Reason.WATCHDOG)
            gaps = []
            for mark, t_mark in sc.marks.items():
                after = [a.t_us for a in out if a.reason == Reason.STEP and a.t_us >= t_mark]
                if after and mark in ('live', 'restart', 'step', 'clean'):
                    gaps.append(f'{mark} -> first step {(after[0] - t_mark) / 1e3:.0f} ms')
            c, loss = mcu.clock.stats, mcu.loss.stats
            print(
                f'  {name}: steps from held frames {held}; refused for time {c.stale_time} '
                f'(worst {c.worst_lag_us / 1e6:.1f} s), ahead {c.ahead_time}, clock jumps '
                f'{c.clock_jumps}, loss trips {loss.loss_trips}; {", ".join(gaps)}'
            )


def replay_scenarios(n: int) -> dict[str, str]:
    with tempfile.TemporaryDirectory() as tmp:
        counter_file = Path(tmp) / 'counter'
        counter, clock = time_counter(counter_file)
        mission = transmit(KEY, n, seed=3, counter=counter, clock=clock)
        rec = [mission.wire[a:b] for a, b in mission.frame_spans]
        store_path = Path(tmp) / 'eeprom'
        rx = Receiver(KEY, store=EepromCounterStore(store_path))
        rx.run(on_time(mission))
        t = end_us(mission) + 10**6
        rx.idle(t)
        rng = np.random.default_rng(4)
        out = {}

        def replay(name, frames, rx, t):
            n0 = len(rx.applied)
            t = feed(rx, frames, t)
            out[name] = f'{sum(a.reason != Reason.WATCHDOG for a in rx.applied[n0:])} steps'
            return t

        def live_ok(name, seed, counter, rx, t, mixed=False):
            live = transmit(KEY, 2000, seed=seed, counter=counter, clock=clock, t0_us=t)
            timed = on_time(live)
            if mixed:
                timed = [
                    (tf, f)
                    for tf, lf in timed
                    for f in [
                        rec[int(rng.integers(len(rec)))],
                        rec[int(rng.integers(len(rec)))],
                        lf,
                    ]
                ]
            n0 = len(rx.applied)
            rx.run(timed)
            t = end_us(live) + 10**6
            rx.idle(t)
            v = judge(rx.applied[n0:], live.frames)
            out[name] = (
                f'{v.wrong} not live, live {v.exact + v.reversal_holds}/{live.steps} executed'
            )
            return t

        t = replay('in order', rec, rx, t)
        t = replay('shuffled', [rec[i] for i in rng.permutation(len(rec))], rx, t)
        t = live_ok('interleaved', 5, counter, rx, t, mixed=True)
        counter, _ = time_counter(counter_file, clock)
        t = replay('after bridge restart', rec, rx, t)
        rx = Receiver(KEY, store=EepromCounterStore(store_path), now_us=t)
        t = replay('after mcu reboot', rec, rx, t)
        t = live_ok('live after reboot', 7, counter, rx, t)
        out['live after reboot'] += f' (boot gap {rx.mcu.stats.boot_gap} frames)'
        return out


def feed(rx: Receiver, frames: list[bytes], t0: int, dt: int = 10_000) -> int:
    rx.run((t0 + k * dt, f) for k, f in enumerate(frames))
    end = t0 + len(frames) * dt + 10**6
    rx.idle(end)
    return end


# ------------------------------------------------------------------------- 5. processes


def process_latency(rate: float, batch: int, seconds: float) -> str:
    """Latency publish -> /glory/mcu/applied with the real nodes over a real pty."""
    from glory_common.qos import COMMANDS as COMMANDS_QOS
    from glory_msgs.msg import MotorCommand
    from glory_radio.keys import ensure_key_file
    import rclpy

    tmp = Path(tempfile.mkdtemp())
    env = dict(
        os.environ,
        # the caller's domain if it has one (a bench run by hand), else one of its own
        ROS_DOMAIN_ID=os.environ.get('ROS_DOMAIN_ID') or str(100 + os.getpid() % 100),
        ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
    )
    key = ensure_key_file(tmp / 'k')
    scripts = REPO / 'glory_ws' / 'src' / 'glory_radio' / 'scripts'
    common = ['-p', f'key_file:={key}']
    procs = [
        subprocess.Popen(
            [
                sys.executable,
                str(scripts / 'mcu_emulator.py'),
                '--ros-args',
                '-p',
                'create_pty:=true',
                '-p',
                f'pty_link:={tmp / "pty"}',
                '-p',
                f'step_rate:={float(rate)}',
                *common,
            ],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
    ]
    for _ in range(200):
        if (tmp / 'pty').exists():
            break
        time.sleep(0.05)
    procs.append(
        subprocess.Popen(
            [
                sys.executable,
                str(scripts / 'radio_bridge_node.py'),
                '--ros-args',
                '-p',
                f'port:={tmp / "pty"}',
                '-p',
                f'batch_steps:={batch}',
                *common,
            ],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
    )
    os.environ.update(
        ROS_DOMAIN_ID=env['ROS_DOMAIN_ID'], ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST'
    )
    rclpy.init()
    node = rclpy.create_node('bench_radio_latency')
    got: list[float] = []
    node.create_subscription(
        MotorCommand, '/glory/mcu/applied', lambda m: got.append(time.monotonic()), COMMANDS_QOS
    )
    pub = node.create_publisher(MotorCommand, '/glory/motor_cmd', COMMANDS_QOS)
    try:
        deadline = time.monotonic() + 30
        while (
            pub.get_subscription_count() < 1 or node.count_publishers('/glory/mcu/applied') < 1
        ) and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
        # Warm up until a step comes back.
        while not got and time.monotonic() < deadline:
            pub.publish(MotorCommand())
            end = time.monotonic() + 0.5
            while time.monotonic() < end:
                rclpy.spin_once(node, timeout_sec=0.02)
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.02)
        got.clear()
        sent: list[float] = []
        period = 1.0 / rate
        t_next = time.monotonic()
        msg = MotorCommand()
        for _ in range(int(rate * seconds)):
            while time.monotonic() < t_next:
                rclpy.spin_once(node, timeout_sec=max(0.0, t_next - time.monotonic()))
            sent.append(time.monotonic())
            pub.publish(msg)
            t_next += period
        end = time.monotonic() + 2.0
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.02)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        for p in procs:
            p.terminate()
        for p in procs:
            p.wait(10)
    n = min(len(got), len(sent))
    lat = (np.array(got[:n]) - np.array(sent[:n])) * 1e3
    return (
        f'{rate:g} steps/s batch {batch}: {len(sent)} published, {len(got)} applied; latency '
        f'median {np.median(lat):.1f} ms, p95 {np.percentile(lat, 95):.1f} ms '
        f'(load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)'
    )


# ------------------------------------------------------------------------- v1


def bench_v1(n: int) -> None:
    print(f'\n== v1 codec speed, {n} frames, and injection ==')
    codes = [int(c) for c in planner_like_codes(n, seed=1)]
    for name, profile in PROFILES_V1:
        t_enc = cpu_best(
            lambda p=profile: (
                [FrameEncoder(p).code(c) for c in codes[:1]]
                and [e.code(c) for e in [FrameEncoder(p)] for c in codes]
            )
        )
        wire = b''.join(FrameEncoder(profile).code(c) for c in codes)
        t_dec = cpu_best(lambda p=profile, w=wire: StreamDecoder(p).feed(w))
        frames = StreamDecoder(profile).feed(wire)
        t_mcu = cpu_best(lambda fr=frames: [Mcu().on_frame(f, 0.01 * i) for i, f in enumerate(fr)])
        print(
            f'{name:24s} encode {n / t_enc / 1e3:6.0f} k/s decode {n / t_dec / 1e3:6.0f} k/s '
            f'mcu {n / t_mcu / 1e3:6.0f} k/s'
        )
    rep = run_injection(n, HARSH, LinkProfile(), seed=11)
    print(f'v1 injection {n} frames: loss {rep.frame_loss:.2%}, WRONG STEPS {rep.wrong}')


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--quick', action='store_true', help='small counts (smoke run)')
    parser.add_argument('--no-processes', action='store_true', help='skip the real-node latency')
    parser.add_argument('--v1', action='store_true', help='also the v1 codec and injection')
    args = parser.parse_args()
    quick = args.quick
    budget_table()
    link_figures(5.0 if quick else 30.0)
    mac_cost(20_000 if quick else 200_000)
    security(20_000 if quick else 1_000_000, 5_000 if quick else 100_000)
    if not args.no_processes:
        print('\n== 5. latency with the real nodes (publish -> /glory/mcu/applied) ==')
        for rate, batch in ((100, 3), (200, 5)):
            print(process_latency(rate, batch, 5.0 if quick else 20.0))
    if args.v1:
        bench_v1(20_000 if quick else 200_000)


if __name__ == '__main__':
    main()
