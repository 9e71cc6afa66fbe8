#!/usr/bin/env python3
"""glory_markers: /glory/markers (MarkerArray) for RViz; parameters with --help."""

from glory_bringup.view.markers_node import main

if __name__ == '__main__':
    raise SystemExit(main())
