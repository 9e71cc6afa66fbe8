"""The v2 C receiver's fuzz loop (firmware/fuzz_rx2.c) under AddressSanitizer and UBSan: build
it, make its seed traffic with the Python encoder, run it for a time. Used by
``bench/fuzz_radio.py`` and, for 20 s, by a slow test."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
import shutil
import subprocess
import tempfile

from glory_radio.keys import LinkKey
from glory_radio.nvstore import TxCounter
from glory_radio.protocol_v2 import FrameEncoderV2, FrameKind
import numpy as np

from glory_testing.radio_injection import planner_like_codes

FIRMWARE = Path(__file__).resolve().parents[2] / 'glory_ws' / 'src' / 'glory_radio' / 'firmware'
SANITIZE = ['-fsanitize=address,undefined', '-fno-sanitize-recover=all', '-fno-omit-frame-pointer']
US_PER_BYTE = 1613  # 620 B/s


@dataclass(frozen=True)
class FuzzResult:
    iterations: int
    bytes: int
    frames_ok: int
    steps: int
    violations: int
    returncode: int
    stderr: str


def build(out_dir: Path) -> Path:
    """The fuzz binary, sanitizers on; FileNotFoundError without a C compiler."""
    cc = shutil.which('gcc') or shutil.which('cc')
    if cc is None:
        raise FileNotFoundError('no C compiler (gcc or cc)')
    exe = out_dir / 'fuzz_rx2'
    sources = [str(FIRMWARE / n) for n in ('fuzz_rx2.c', 'glory_rx2.c', 'grx2_blake2s.c')]
    flags = ['-std=c99', '-O1', '-g', '-Wall', '-Wextra', '-Werror', *SANITIZE]
    subprocess.run([cc, *flags, *sources, '-o', str(exe)], check=True, capture_output=True)
    return exe


def seed_traffic(key: LinkKey, n_frames: int, seed: int = 0) -> bytes:
    """Valid frames whose counters are their send time, byte k sent at k * 1613 us: steps,
    heartbeats, stop sequences, a long frame every 33."""
    rng = np.random.default_rng(seed)
    wire = bytearray()
    clock = {'us': 0}
    enc = FrameEncoderV2(key, TxCounter(None, wall_us=lambda: clock['us']))
    codes = planner_like_codes(3 * n_frames, seed=seed, p_heartbeat=0.0).tolist()
    for k in range(n_frames):
        clock['us'] = len(wire) * US_PER_BYTE
        if k % 25 == 24:
            body = [int(c) for c in rng.integers(0, 81, size=int(rng.integers(0, 8)))]
            wire += enc.encode(FrameKind.STOP, body, k % 33 == 0)
        else:
            wire += enc.encode(FrameKind.STEPS, codes[3 * k : 3 * k + 3], k % 33 == 0)
    return bytes(wire)


def run(seconds: float, seed: int = 1, key: LinkKey | None = None) -> FuzzResult:
    key = key or LinkKey(bytes.fromhex('5a17c0de00112233445566778899aabb'))
    with tempfile.TemporaryDirectory() as tmp:
        exe = build(Path(tmp))
        seeds = Path(tmp) / 'seeds'
        seeds.write_bytes(seed_traffic(key, 20_000, seed))
        proc = subprocess.run(
            [str(exe), str(seeds), key.secret.hex(), str(seconds), str(seed)],
            capture_output=True,
            text=True,
            timeout=seconds + 120,
        )
    vals = dict(line.split() for line in proc.stdout.splitlines() if len(line.split()) == 2)
    get = lambda k: int(vals.get(k, -1))  # noqa: E731
    return FuzzResult(
        get('iterations'),
        get('bytes'),
        get('frames_ok'),
        get('steps'),
        get('violations'),
        proc.returncode,
        proc.stderr[-4000:],
    )
