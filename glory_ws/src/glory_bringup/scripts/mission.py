#!/usr/bin/env python3
"""Glory missions: goal, record, play, info, report, reindex (--help, docs/missions.md)."""

import sys

from glory_bringup.mission_cli import main

if __name__ == '__main__':
    sys.exit(main())
