#!/usr/bin/env python3
"""glory_host_clock: a host's own clock in a simulated graph of two hosts; --help."""

from glory_bringup.host_clock_node import main

if __name__ == '__main__':
    raise SystemExit(main())
