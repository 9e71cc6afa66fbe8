#!/usr/bin/env python3
"""Fuzz the v2 C receiver under AddressSanitizer and UBSan (firmware/fuzz_rx2.c).

Usage: .venv/bin/python bench/fuzz_radio.py [--seconds 60] [--seed 1]

Builds the fuzz loop with -fsanitize=address,undefined, makes valid traffic with the Python
encoder as its seeds, and runs it: damaged slices of the traffic (bit flips, dropped, inserted
and replayed bytes) under random options, hardware faults (failed EEPROM and RTC writes, an RTC
that lost time), clock jumps and the step clock near its 32-bit wrap; a quarter under a wrong
key. Prints iterations, bytes, frames accepted, steps executed and invariant violations
(directions, reasons, steps in order and never twice, nothing under a wrong key); the
sanitizers abort on any memory error or undefined behaviour. A 20 s run is a slow test
(test_firmware_c2.py).
"""

from __future__ import annotations

import argparse
import os
import time

from glory_testing.radio_fuzz import run


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=60.0)
    parser.add_argument('--seed', type=int, default=1)
    args = parser.parse_args()
    t0 = time.perf_counter()
    r = run(args.seconds, args.seed)
    print(
        f'fuzz_rx2 (ASan + UBSan), {time.perf_counter() - t0:.0f} s wall, load average '
        f'{os.getloadavg()[0]:.1f}: {r.iterations} iterations, {r.bytes / 1e6:.1f} MB fed, '
        f'{r.frames_ok} frames accepted, {r.steps} steps executed, violations {r.violations}, '
        f'exit {r.returncode}'
    )
    if r.stderr.strip():
        print(r.stderr)


if __name__ == '__main__':
    main()
