#!/usr/bin/env python3
"""Glory planner node: goal -> one motor command per stepper step (paper Sec. 5).

Usage: planner_node.py [--help] [--ros-args -p name:=value --params-file config/planner.yaml]
Topics, parameters and their ranges: --help, docs/planner.md, docs/topics.md.
"""

from glory_planner.planner_node import main

if __name__ == '__main__':
    raise SystemExit(main())
