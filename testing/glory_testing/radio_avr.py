"""The robot's firmware (glory_radio/firmware/avr, ATmega328P) in the simulator (simavr).

Shared by ``test_firmware_avr.py`` and ``bench/bench_firmware.py``. :func:`build` makes the
ELF and the harness (``firmware/avr/sim/glory_hil.c``, on simavr's library) with
``make -C firmware/avr``; :func:`run` feeds the firmware's UART with byte chunks (the streams
of ``radio_injection_v2`` and ``radio_freshness``: the Python encoder's bytes) at the link's
6200 bit/s and returns a :class:`Trace`: the STEP and DIR pins with their cycle times, the
frames' and MACs' cycle spans, the UART's interrupt latency, the CPU's busy cycles per second,
the stack's high-water mark, the receiver's counters and the EEPROM. :func:`model_steps` runs
the Python reference (``StreamDecoderV2`` + ``McuV2``) on exactly the bytes the firmware
received, at the times it received them, ticked as the firmware ticks (every millisecond from
its start), on the EEPROM each boot found; :func:`compare` matches its moving steps to the pin
trace.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
import shutil
import subprocess
import tempfile

import glory_radio
from glory_radio.keys import LinkKey
from glory_radio.mcu_v2 import AppliedV2, McuV2, McuV2Options
from glory_radio.nvstore import EepromCounterStore
from glory_radio.protocol_v2 import StreamDecoderV2

from glory_testing import radio_freshness
from glory_testing.radio_injection_v2 import end_us, frames_of, on_time, time_counter, transmit

FIRMWARE = Path(glory_radio.__file__).resolve().parents[1] / 'firmware' / 'avr'
REPO = Path(__file__).resolve().parents[2]
BUILD = REPO / 'build' / 'firmware'
APT = 'apt-get install -y --no-install-recommends gcc-avr avr-libc simavr libsimavr-dev'
F_CPU = 16_000_000
CYC_PER_US = 16
BOOT_US = 1_100_000  # the firmware is ready within this of power-up (the RTC's next second)
BYTE_US = 1613  # one byte at 6200 bit/s, 8N1 (10 bits), rounded up: the link's pace
STEP_DELAY_US = 5000  # config.h: the step output's delay after the receiver's schedule
KEY_ADDR = 1008  # config.h: EE_KEY_ADDR
NV_LEAD = 594  # config.h: how far a stored reservation leads (2 x 256 + 32 + 50 ticks)
#: the key both the harness's bridge side and the firmware's EEPROM hold, and another one
KEY = LinkKey(bytes.fromhex('c0ffee00112233445566778899aabbcc'))
WRONG_KEY = LinkKey(bytes(range(1, 17)))
SLOTS, CELL = 64, 10
COUNTERS = (
    'frames_wellformed rejected_length rejected_cobs rejected_format rejected_code frames_ok '
    'mac_fail stale_counter boot_gap unsynced beyond_top exhausted nv_fail steps heartbeats '
    'stop_frames stop_runs stop_steps refused_reversal watchdog_trips playout_overflow '
    'dropped_on_watchdog dropped_on_probation nv_writes stale_time ahead_time no_clock '
    'clock_jumps clock_forward_us clock_back_us rtc_write_fail lost_frames loss_windows '
    'loss_trips loss_resets'
).split()  # the order of glory_rx2.h's GRX2_C_* (test_firmware_c2.COUNTERS)


def missing_tools() -> str | None:
    """None when the AVR toolchain and simavr are installed, else what is missing and how to
    install it (one line)."""
    need = {
        'avr-gcc (gcc-avr)': shutil.which('avr-gcc'),
        'avr-size (binutils-avr)': shutil.which('avr-size'),
        'avr-libc': Path('/usr/lib/avr/include/avr/io.h').exists(),
        'simavr headers (libsimavr-dev)': Path('/usr/include/simavr/sim_avr.h').exists(),
        'gcc': shutil.which('gcc'),
    }
    missing = [name for name, ok in need.items() if not ok]
    if not missing:
        return None
    return f'missing {", ".join(missing)}: install them with `{APT}` (as root)'


@dataclass
class Build:
    elf: Path
    hil: Path
    flash: int  # bytes: .text + .data
    ram: int  # bytes: .data + .bss (static; the stack comes on top)
    step_rate: int


def build(step_rate: int = 100, out: Path = BUILD) -> Build:
    """The firmware for ``step_rate`` and the harness (``make`` keeps them when up to date)."""
    cmd = ['make', '--no-print-directory', '-C', str(FIRMWARE), f'OUT={out}']
    cmd += [f'STEP_RATE={step_rate}', 'all', 'hil']
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode:
        raise RuntimeError(f'firmware build failed:\n{r.stdout}{r.stderr}')
    name = 'glory_avr' + ('' if step_rate == 100 else f'_{step_rate}')
    elf = out / f'{name}.elf'
    sections = {}
    for line in subprocess.run(
        ['avr-size', '-A', str(elf)], capture_output=True, text=True, check=True
    ).stdout.splitlines():
        parts = line.split()
        if len(parts) >= 2 and parts[0].startswith('.') and parts[1].isdigit():
            sections[parts[0]] = int(parts[1])
    data = sections.get('.data', 0)
    return Build(
        elf, out / 'glory_hil', sections['.text'] + data, data + sections['.bss'], step_rate
    )


def eeprom_image(key: LinkKey | None, cells: list[list[int]] | None = None) -> bytes:
    """The EEPROM the robot is provisioned with: the counter ring (blank: all 0xFF, or
    ``cells`` as ``EepromCounterStore`` holds them) and the key in its last 16 bytes."""
    img = bytearray(b'\xff' * 1024)
    for i, c in enumerate(cells or []):
        img[CELL * i : CELL * i + 5] = c[0].to_bytes(5, 'big')
        img[CELL * i + 5 : CELL * i + 10] = c[1].to_bytes(5, 'big')
    if key is not None:
        img[KEY_ADDR : KEY_ADDR + 16] = key.secret
    return bytes(img)


def cells_of(image: bytes) -> list[list[int]]:
    """The counter ring of an EEPROM image, as ``EepromCounterStore`` cells."""
    return [
        [
            int.from_bytes(image[CELL * i : CELL * i + 5], 'big'),
            int.from_bytes(image[CELL * i + 5 : CELL * i + 10], 'big'),
            0,
        ]
        for i in range(SLOTS)
    ]


def serialize(chunks, world0_us: int, start_us: int = 0) -> list[tuple[int, int]]:
    """(simulation us, byte) for every byte of the (world us, bytes) chunks, as the UART
    receives them: a chunk's last byte at its time, the bytes before it one byte time apart,
    never two closer than a byte time (a chunk that would overlap the previous one is late)."""
    out = []
    last = start_us - BYTE_US
    for t, data in chunks:
        n = len(data)
        for i, b in enumerate(data):
            t_sim = max(t - world0_us - (n - 1 - i) * BYTE_US, last + BYTE_US)
            out.append((t_sim, b))
            last = t_sim
    return out


@dataclass
class Trace:
    world0_us: int
    pins: list[tuple[int, str, int]] = field(default_factory=list)
    received: list[tuple[int, int, int]] = field(default_factory=list)  # cycle, byte, ok
    frames: list[tuple[int, int]] = field(default_factory=list)
    macs: list[tuple[int, int]] = field(default_factory=list)
    ee_writes: list[int] = field(default_factory=list)  # cycle of each EEPROM byte write
    resets: list[int] = field(default_factory=list)
    timer_starts: list[int] = field(default_factory=list)  # the step clock's start, per boot
    boot_eeprom: list[bytes] = field(default_factory=list)
    busy: list[int] = field(default_factory=list)  # busy cycles per simulated second
    summary: dict[str, list[str]] = field(default_factory=dict)

    def world_us(self, cycle: int) -> int:
        return self.world0_us + cycle // CYC_PER_US

    @property
    def counters(self) -> dict[str, int]:
        return dict(zip(COUNTERS, map(int, self.summary['counters']), strict=True))

    @property
    def stack_bytes(self) -> int:
        return int(self.summary['stack_bytes'][0])

    @property
    def eeprom(self) -> bytes:
        return bytes.fromhex(self.summary['eeprom'][0])

    @property
    def ready(self) -> list[int]:
        """The cycle at which each boot's receiver was ready (the READY pin rose)."""
        return [c for c, pin, v in self.pins if pin == 'D3' and v]

    def steps(self) -> list[tuple[int, tuple[int, int, int, int]]]:
        """The steps the motors made: (cycle of the rising STEP edges, directions), the
        direction of each moving motor its DIR pin at that edge."""
        level = dict.fromkeys(('C0', 'C1', 'C2', 'C3'), 0)
        out: list[tuple[int, list[int]]] = []
        for c, pin, v in self.pins:
            if pin in level:
                level[pin] = v
            elif pin in ('B0', 'B1', 'B2', 'B3') and v:
                i = int(pin[1])
                if not out or out[-1][0] != c:
                    out.append((c, [0, 0, 0, 0]))
                out[-1][1][i] = 1 if level[f'C{i}'] else -1
        return [(c, tuple(d)) for c, d in out]

    def var16(self, elf: Path, name: str) -> int:
        """A 16-bit global of the firmware at the end of the run (its RAM, by its symbol)."""
        out = subprocess.run(['avr-nm', str(elf)], capture_output=True, text=True, check=True)
        for line in out.stdout.splitlines():
            parts = line.split()
            if len(parts) == 3 and parts[2] == name:
                ram = bytes.fromhex(self.summary['ram'][0])
                a = int(parts[0], 16) & 0xFFFF
                return ram[a] | ram[a + 1] << 8
        raise KeyError(f'no symbol {name} in {elf}')

    def led(self) -> list[tuple[int, int]]:
        return [(c, v) for c, pin, v in self.pins if pin == 'B5']


def write_script(path: Path, world0_us: int, image: bytes, sched, end_us: int, extra=()) -> None:
    """The harness's script: ``sched`` (simulation us, byte) and ('reset', us) entries."""
    lines = [f'world {world0_us}', f'eeprom {image.hex()}', *extra]
    for t, b in sched:
        lines.append(f'reset {t}' if b == 'reset' else f'b {t} {b}')
    lines.append(f'end {end_us}')
    path.write_text('\n'.join(lines) + '\n')


def run(
    b: Build,
    chunks,
    world0_us: int,
    image: bytes,
    end_us: int,
    resets=(),
    extra=(),
    workdir: Path | None = None,
) -> Trace:
    """Run the firmware from power-up at world time ``world0_us`` on ``chunks`` (world us,
    bytes) until simulation time ``end_us`` [us], with power cycles at the simulation times
    ``resets``; ``extra``: more script lines (rtc_lost, reset_after_ee N, rtc_offset US)."""
    sched: list = [x for x in serialize(chunks, world0_us) if x[0] < end_us]
    sched += [(t, 'reset') for t in resets]
    sched.sort(key=lambda x: (x[0], x[1] != 'reset'))
    with tempfile.TemporaryDirectory(dir=workdir) as tmp:
        script, out = Path(tmp) / 'script', Path(tmp) / 'trace'
        write_script(script, world0_us, image, sched, end_us, extra)
        r = subprocess.run(
            [str(b.hil), str(b.elf), str(script), str(out)], capture_output=True, text=True
        )
        if r.returncode:
            raise RuntimeError(f'glory_hil failed: {r.stderr.strip()}')
        return parse(out.read_text().splitlines(), world0_us)


def parse(lines, world0_us: int) -> Trace:
    tr = Trace(world0_us)
    for line in lines:
        p = line.split()
        k = p[0]
        if k == 'P':
            tr.pins.append((int(p[1]), p[2], int(p[3])))
        elif k == 'R':
            tr.received.append((int(p[1]), int(p[2]), int(p[3])))
        elif k == 'F':
            tr.frames.append((int(p[1]), int(p[2])))
        elif k == 'M':
            tr.macs.append((int(p[1]), int(p[2])))
        elif k == 'W':
            tr.ee_writes.append(int(p[1]))
        elif k == 'T':
            tr.timer_starts.append(int(p[1]))
        elif k == 'Z':
            tr.resets.append(int(p[1]))
        elif k == 'E':
            tr.boot_eeprom.append(bytes.fromhex(p[1]))
        elif k == 'I':
            tr.busy.append(int(p[2]))
        elif k == 'X':
            tr.summary[p[1]] = p[2:]
    return tr


@dataclass
class ModelBoot:
    """The Python reference of one boot: its receiver and its decoder."""

    mcu: McuV2
    decoder: StreamDecoderV2

    def counters(self) -> dict[str, int]:
        """Its counters under the firmware's names (``COUNTERS``)."""
        m = self.mcu
        d = {**self.decoder.stats.as_dict(), **m.stats.as_dict()}
        d.update(m.clock.stats.__dict__, **m.loss.stats.__dict__)
        return {k: d[k] for k in COUNTERS}


def model_steps(
    tr: Trace, key: LinkKey, opts: McuV2Options | None = None
) -> tuple[list[AppliedV2], list[ModelBoot]]:
    """The Python reference on what the firmware received (see the module docstring): every
    step it executes (world us), and each boot's receiver."""
    opts = opts or McuV2Options()
    bounds = [*tr.resets, 1 << 62]
    applied: list[AppliedV2] = []
    boots = []
    for r in tr.ready:
        end = next(z for z in bounds if z > r)
        boot_index = sum(z < r for z in tr.resets)  # boots start at cycle 0 and at each reset
        store = EepromCounterStore(cells=cells_of(tr.boot_eeprom[boot_index]))
        t0 = tr.world_us(r)
        boot = ModelBoot(McuV2(key, opts, store, t0, nv_lead=NV_LEAD), StreamDecoderV2())
        grid = max(c for c in tr.timer_starts if c <= r)  # the firmware's 1 ms ticks from here
        boots.append(boot)
        rx = [(tr.world_us(c), b) for c, b, ok in tr.received if ok and r <= c < end]
        last = end if end < 1 << 62 else int(tr.summary['cycles'][0])
        t_end = tr.world_us(last)
        t_cut = t_end if end < 1 << 62 else 1 << 62
        tick = tr.world_us(grid + (r - grid) // 16_000 * 16_000 + 16_000)
        i = 0
        while tick <= t_end:
            while i < len(rx) and rx[i][0] < tick:
                t, byte = rx[i]
                for f in boot.decoder.feed(bytes([byte])):
                    boot.mcu.on_frame(f, t)
                i += 1
            # a step whose output time (+ the delay) is past a power cut never reached the pins
            applied += [a for a in boot.mcu.tick(tick) if a.t_us + STEP_DELAY_US < t_cut]
            tick += 1000
    return applied, boots


@dataclass
class Match:
    expected: int  # moving steps of the model
    executed: int  # steps on the pins
    equal_directions: bool
    max_dev_us: float  # |pin - (model + delay)|, worst
    first_mismatch: str = ''


def compare(tr: Trace, applied: list[AppliedV2], delay_us: int = STEP_DELAY_US) -> Match:
    """The pin trace against the model's moving steps: the same directions in the same order,
    and each edge's deviation from the model's time plus the output delay."""
    want = [(a.t_us, a.directions) for a in applied if any(a.directions)]
    got = [(tr.world0_us * CYC_PER_US + c, d) for c, d in tr.steps()]
    same = [d for _, d in want] == [d for _, d in got]
    first = ''
    if not same:
        for k, (w, g) in enumerate(zip(want, got, strict=False)):
            if w[1] != g[1]:
                first = f'step {k}: model {w}, pins {g[1]} at {g[0] / CYC_PER_US:.0f}'
                break
        else:
            first = f'model {len(want)} steps, pins {len(got)}'
    devs = [abs(g / CYC_PER_US - delay_us - w) for (w, _), (g, _) in zip(want, got, strict=False)]
    return Match(len(want), len(got), same, max(devs, default=0.0), first)


# ------------------------------------------------------------------ streams for the firmware


def at_link_rate(t0_us: int, frames) -> list[tuple[int, bytes]]:
    """``frames`` delivered back to back from ``t0_us`` as fast as the 6200 bit/s link
    carries them (an attacker's replay is bound by the link's rate too)."""
    out, t = [], t0_us
    for f in frames:
        t += len(f) * BYTE_US
        out.append((t, f))
    return out


def recorded_at_link_rate(key: LinkKey) -> radio_freshness.Scenario:
    """radio_freshness.recorded_while_off with the recording played at the link's rate (that
    scenario plays it at 1 ms per frame, faster than a UART receives it)."""
    b = radio_freshness.Bridge(key)
    recording = b.frames(radio_freshness.T0, radio_freshness.T0 + 3 * radio_freshness.S)
    on = radio_freshness.T0 + 5 * radio_freshness.S
    sc = radio_freshness.Scenario(power_up_us=on, end_us=on)
    sc.chunks = at_link_rate(on, [d for _, _, d in recording])
    sc.held = {c for _, c, _ in recording}
    sc.end_us = sc.chunks[-1][0]
    t = sc.end_us + 100_000
    radio_freshness.deliver(sc, b.frames(t, t + radio_freshness.S))
    radio_freshness.idle(sc, sc.end_us + radio_freshness.S)
    return sc


def reboot_run(fw: Build, key: LinkKey, reset_after_ee: int) -> tuple[Trace, int]:
    """A mission heard live; a power cycle right after EEPROM byte write ``reset_after_ee``;
    the whole mission replayed at the second boot, then live traffic."""
    counter, clock = time_counter(None)
    t0 = radio_freshness.T0 + BOOT_US
    mission = transmit(key, 120, seed=11, counter=counter, clock=clock, t0_us=t0)
    t_replay = end_us(mission) + 1_300_000  # after the reboot (the second boot's second)
    replay = at_link_rate(t_replay, frames_of(mission))
    t_live = replay[-1][0] + 300_000
    live = transmit(key, 60, seed=12, counter=counter, clock=clock, t0_us=t_live)
    chunks = on_time(mission) + replay + on_time(live)
    extra = [f'reset_after_ee {reset_after_ee}'] if reset_after_ee else []
    resets = [] if reset_after_ee else [end_us(mission) + 100_000 - radio_freshness.T0]
    t_end = end_us(live) + 500_000 - radio_freshness.T0
    image = eeprom_image(key)
    return run(fw, chunks, radio_freshness.T0, image, t_end, resets, extra), t_replay
