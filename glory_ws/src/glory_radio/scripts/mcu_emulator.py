#!/usr/bin/env python3
"""Glory microcontroller emulator: radio frames on a serial port -> /glory/mcu/applied.

Usage: mcu_emulator.py [--help] [--ros-args -p port:=/dev/ttyUSB1 | -p create_pty:=true]
Defaults: glory_ws/src/glory_radio/config/mcu_emulator.yaml; protocol: docs/radio_protocol.md.
"""

from glory_radio.mcu_emulator_node import main

if __name__ == '__main__':
    raise SystemExit(main())
