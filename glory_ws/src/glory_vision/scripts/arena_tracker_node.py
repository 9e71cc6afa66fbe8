#!/usr/bin/env python3
"""Glory arena tracker node (glory_vision.arena_tracker_node; docs/vision.md, issue 26).

Subscribes the shared /camera/image_raw; for each robot K of arena_robots publishes
/robotK/glory/pose and /robotK/glory/tracker/status; a ball of no robot goes to /diagnostics.
``--help`` prints every parameter with its default and range.

Usage: arena_tracker_node.py [--help] [--ros-args -p name:=value ... --params-file FILE.yaml]
"""

from glory_vision.arena_tracker_node import main

if __name__ == '__main__':
    raise SystemExit(main())
