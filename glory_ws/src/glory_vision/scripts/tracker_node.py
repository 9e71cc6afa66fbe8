#!/usr/bin/env python3
"""Glory overhead camera tracker node (glory_vision.tracker_node; docs/vision.md).

Subscribes /camera/image_raw (or reads an OpenCV source: -p source:=0 | video.mp4 | 'f/*.png'),
publishes /glory/pose, /glory/tracker/status, /diagnostics (and /glory/tracker/overlay with
-p publish_overlay:=true). ``--help`` prints every parameter with its default and range.

Usage: tracker_node.py [--help] [--ros-args -p name:=value ... --params-file FILE.yaml]
"""

from glory_vision.tracker_node import main

if __name__ == '__main__':
    raise SystemExit(main())
