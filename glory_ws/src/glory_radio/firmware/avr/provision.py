#!/usr/bin/env python3
"""The robot's EEPROM provisioning image (Intel HEX for avrdude): the link key in the EEPROM's
last 16 bytes (1008..1023, where the firmware reads it: config.h EE_KEY_ADDR) and, for a new
robot or a new key, the counter ring's 640 bytes erased (0xFF: blank cells).

    python3 provision.py ~/.config/glory/radio.key robot_eeprom.hex [--erase-ring]
    avrdude -c usbasp -p m328p -U eeprom:w:robot_eeprom.hex:i

The key file is the base station's (32 hex digits on one line, docs/radio_protocol.md, "Keys
and provisioning"). Delete the HEX file once written: it holds the key.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import sys

KEY_ADDR = 1008
RING_BYTES = 640


def hex_records(address: int, data: bytes, width: int = 16) -> list[str]:
    """Intel HEX data records (type 00) for ``data`` at ``address``, then the end record."""
    out = []
    for off in range(0, len(data), width):
        chunk = data[off : off + width]
        a = address + off
        rec = bytes([len(chunk), a >> 8, a & 0xFF, 0]) + chunk
        out.append(f':{rec.hex().upper()}{(-sum(rec)) & 0xFF:02X}')
    return out


def image(key: bytes, erase_ring: bool) -> str:
    lines = hex_records(0, b'\xff' * RING_BYTES) if erase_ring else []
    lines += hex_records(KEY_ADDR, key)
    return '\n'.join([*lines, ':00000001FF']) + '\n'


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('key_file', type=Path)
    ap.add_argument('out', type=Path)
    ap.add_argument('--erase-ring', action='store_true', help='also blank the counter ring')
    a = ap.parse_args(argv)
    try:
        text = a.key_file.read_text(encoding='ascii').strip()
        key = bytes.fromhex(text)
    except (OSError, ValueError) as err:
        print(f"provision: cannot read a key from '{a.key_file}' ({err})", file=sys.stderr)
        return 2
    if len(key) != 16 or key in (b'\0' * 16, b'\xff' * 16):
        print(
            f"provision: '{a.key_file}' must hold 16 bytes (32 hex digits), not all 00 or FF "
            '(the firmware takes those as "no key")',
            file=sys.stderr,
        )
        return 2
    fd = os.open(a.out, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, 'w', encoding='ascii') as f:
        f.write(image(key, a.erase_ring))
    return 0


if __name__ == '__main__':
    sys.exit(main())
