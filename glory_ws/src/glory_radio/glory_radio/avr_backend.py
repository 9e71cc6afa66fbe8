"""The emulator node's ``backend: avr``: the robot's real firmware (firmware/avr, ATmega328P) in
the simulator, in real time, instead of the Python receiver (no rclpy).

The bytes the node reads go to ``glory_hil --live`` (firmware/avr/sim/glory_hil.c: simavr at
16 MHz, paced to this computer's clock, which is also the simulated DS3231's world); the
steps it returns are the ones the firmware's STEP and DIR pins make (moving steps only: a hold
moves no pin, so none is published). The Python receiver (``receiver.ReceiverV2``) runs beside
it on the same bytes for the diagnostics and their alarms; the firmware's own counters are
added to the values as ``avr_<name>``. The firmware's EEPROM (its counter ring and the key)
lives in ``<storage_file>.avr``, made from the key on first use, so a restarted node is a
rebooted robot.

Needs the firmware and the harness built (``make firmware``, with libsimavr-dev installed).
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path
import subprocess
from typing import Any

from glory_radio.keys import LinkKey
from glory_radio.receiver import Health, ReceiverV2

REPO = Path(__file__).resolve().parents[4]
BUILD = REPO / 'build' / 'firmware'
KEY_ADDR = 1008  # firmware/avr/config.h: EE_KEY_ADDR
COUNTERS = (
    'frames_ok mac_fail stale_counter boot_gap unsynced steps watchdog_trips stop_runs '
    'stale_time ahead_time no_clock nv_fail nv_writes loss_trips'
).split()
ORDER = (
    'frames_wellformed rejected_length rejected_cobs rejected_format rejected_code frames_ok '
    'mac_fail stale_counter boot_gap unsynced beyond_top exhausted nv_fail steps heartbeats '
    'stop_frames stop_runs stop_steps refused_reversal watchdog_trips playout_overflow '
    'dropped_on_watchdog dropped_on_probation nv_writes stale_time ahead_time no_clock '
    'clock_jumps clock_forward_us clock_back_us rtc_write_fail lost_frames loss_windows '
    'loss_trips loss_resets'
).split()  # glory_rx2.h's GRX2_C_* order


class AvrBackendError(RuntimeError):
    """The firmware or its harness is missing or failed (the message says what to do)."""


def firmware_paths(step_rate: float, build: Path = BUILD) -> tuple[Path, Path]:
    name = 'glory_avr' + ('' if round(step_rate) == 100 else f'_{round(step_rate)}')
    elf, hil = build / f'{name}.elf', build / 'glory_hil'
    for p in (elf, hil):
        if not p.exists():
            rate = '' if round(step_rate) == 100 else f' STEP_RATE={round(step_rate)}'
            raise AvrBackendError(
                f"backend 'avr': {p} is missing: build it with `make firmware{rate}` (needs "
                'gcc-avr, avr-libc, simavr and libsimavr-dev)'
            )
    return elf, hil


def eeprom_file(storage: Path, key: LinkKey) -> Path:
    """The firmware's EEPROM image beside the emulator's storage file (made on first use: a
    provisioned robot, its counter ring blank)."""
    path = Path(f'{storage}.avr')
    if not path.exists():
        img = bytearray(b'\xff' * 1024)
        img[KEY_ADDR : KEY_ADDR + 16] = key.secret
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        with os.fdopen(fd, 'wb') as f:
            f.write(bytes(img))
    return path


class AvrBackend:
    """The receiver interface of ``receiver.ReceiverV2`` (feed, tick, next_event, state,
    values, health, version) with the firmware's steps."""

    version = 2

    def __init__(self, python_rx: ReceiverV2, key: LinkKey, storage: Path, step_rate: float):
        self.python = python_rx
        elf, hil = firmware_paths(step_rate)
        self.eeprom = eeprom_file(storage, key)
        self.proc = subprocess.Popen(
            [str(hil), '--live', str(elf), str(self.eeprom)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
        )
        os.set_blocking(self.proc.stdout.fileno(), False)
        self._partial = b''
        self.firmware_steps = 0
        self.counters: dict[str, int] = {}

    def _drain(self) -> list[tuple[int, int, int, int]]:
        out: list[tuple[int, int, int, int]] = []
        try:
            data = self.proc.stdout.read() or b''
        except (BlockingIOError, ValueError):
            data = b''
        if not data and self.proc.poll() is not None:
            err = self.proc.stderr.read().decode(errors='replace').strip()
            raise AvrBackendError(f'the firmware simulator stopped: {err or self.proc.returncode}')
        lines = (self._partial + data).split(b'\n')
        self._partial = lines.pop()
        for line in lines:
            p = line.split()
            if p and p[0] == b'S' and len(p) == 6:
                out.append(tuple(int(x) for x in p[2:6]))
            elif p and p[0] == b'C' and len(p) == len(ORDER) + 1:
                self.counters = dict(zip(ORDER, map(int, p[1:]), strict=True))
        self.firmware_steps += len(out)
        return out

    def feed(self, data: bytes, now: float) -> list[tuple[int, int, int, int]]:
        self.python.feed(data, now)  # its steps are the model's; the firmware's are published
        try:
            self.proc.stdin.write(data)
            self.proc.stdin.flush()
        except (BrokenPipeError, ValueError):
            pass  # _drain reports why it stopped
        return self._drain()

    def tick(self, now: float) -> list[tuple[int, int, int, int]]:
        self.python.tick(now)
        return self._drain()

    def next_event(self, now: float) -> float:
        return min(self.python.next_event(now), now + 0.005)  # the firmware's steps: 5 ms

    @property
    def state(self) -> str:
        return self.python.state

    @property
    def mcu(self):
        """The Python receiver's rules (McuV2) beside the firmware."""
        return self.python.mcu

    def values(self) -> dict[str, Any]:
        v = self.python.values()
        v['backend'] = 'avr'
        v['avr_steps'] = self.firmware_steps
        v.update({f'avr_{k}': self.counters[k] for k in COUNTERS if k in self.counters})
        return v

    def health(self) -> Health:
        return self.python.health()

    def close(self) -> None:
        """End the simulator (stdin closed: it saves the EEPROM and exits)."""
        with contextlib.suppress(OSError, ValueError):
            self.proc.stdin.close()
        try:
            self.proc.wait(5)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
