#!/usr/bin/env python3
"""Glory simulator node: the robot's dynamics and its overhead camera.

Usage: sim_node.py [--help] [--ros-args -p lockstep:=true --params-file config/sim.yaml ...]
Parameters (``--help`` prints them with their ranges): glory_sim/sim_node.py PARAMS.
"""

from glory_sim.sim_node import main

if __name__ == '__main__':
    raise SystemExit(main())
