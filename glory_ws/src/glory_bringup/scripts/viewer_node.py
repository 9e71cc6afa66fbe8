#!/usr/bin/env python3
"""glory_viewer: the graph live in Foxglove (ws://127.0.0.1:8765); parameters with --help."""

from glory_bringup.view.viewer_node import main

if __name__ == '__main__':
    raise SystemExit(main())
