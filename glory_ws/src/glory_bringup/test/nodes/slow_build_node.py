#!/usr/bin/env python3
"""Test node for the runner: a Glory node (glory_common.node.run_node) whose build takes
``--build-s`` seconds, as a display node's does on a loaded machine (the runner must wait for
it while it builds, not escalate to SIGTERM). Prints 'building pid=N', 'built', and on its
clean end 'stopped cleanly'."""

import argparse
import os
import sys
import time

from glory_common.node import run_node
from rclpy.node import Node


def main() -> int:
    argv = sys.argv[1:]
    own = argv[: argv.index('--ros-args')] if '--ros-args' in argv else argv
    p = argparse.ArgumentParser()
    p.add_argument('--build-s', type=float, default=3.0)
    build_s = p.parse_args(own).build_s

    def make() -> Node:
        print(f'building pid={os.getpid()}', flush=True)
        end = time.monotonic() + build_s
        while time.monotonic() < end:  # busy, as an import-heavy build is
            sum(range(1000))
        node = Node('slow_build')
        print('built', flush=True)
        return node

    code = run_node(make, 'a node that takes a while to build', [], [sys.argv[0], *argv])
    print('stopped cleanly' if code == 0 else f'exit {code}', flush=True)
    return code


if __name__ == '__main__':
    sys.exit(main())
