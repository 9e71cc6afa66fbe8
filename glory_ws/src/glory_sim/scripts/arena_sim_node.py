#!/usr/bin/env python3
"""Glory arena simulator node: N robots' dynamics and one overhead camera (issue 26).

Usage: arena_sim_node.py [--help] [--ros-args -p arena_robots:="['robot1', 'robot2']" ...]
Parameters (``--help`` prints them with their ranges): glory_sim/arena_sim_node.py PARAMS.
"""

from glory_sim.arena_sim_node import main

if __name__ == '__main__':
    raise SystemExit(main())
