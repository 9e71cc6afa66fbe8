#!/usr/bin/env python3
"""glory_peer_watch: which nodes of the other host are on the graph; --help."""

from glory_bringup.peer_watch_node import main

if __name__ == '__main__':
    raise SystemExit(main())
