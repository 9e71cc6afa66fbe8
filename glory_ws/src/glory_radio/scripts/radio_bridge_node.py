#!/usr/bin/env python3
"""Glory radio bridge: /glory/motor_cmd -> protocol frames on the serial radio.

Usage: radio_bridge_node.py [--help] [--ros-args -p port:=/dev/ttyUSB0 --params-file FILE]
Defaults: glory_ws/src/glory_radio/config/radio_bridge.yaml; protocol: docs/radio_protocol.md.
"""

from glory_radio.radio_bridge_node import main

if __name__ == '__main__':
    raise SystemExit(main())
