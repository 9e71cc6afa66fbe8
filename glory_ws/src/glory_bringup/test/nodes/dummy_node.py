#!/usr/bin/env python3
"""Test process for the runner (no ROS): behaves as its arguments say.

--die-after S     exit by itself after S seconds (with --exit-code N, default 3)
--ignore-sigint   keep running on SIGINT (the runner must escalate to SIGTERM)
--ignore-sigterm  also ignore SIGTERM (the runner must SIGKILL)
--grandchild      start a sleeping grandchild in the same process group and print its pid
--pty PATH        open PATH (a pty end), write 'hello from NAME\\n', print what comes back
--fail-on-sigint N  on SIGINT print 'cannot stop cleanly: failing' and exit with N
Prints 'ready pid=<pid>', its full argv and the runner-set environment (env ...); everything
after --ros-args is ignored.
"""

import argparse
import os
import signal
import subprocess
import sys
import time


def main() -> int:
    argv = sys.argv[1:]
    if '--ros-args' in argv:
        argv = argv[: argv.index('--ros-args')]
    p = argparse.ArgumentParser()
    p.add_argument('--name', default='dummy')
    p.add_argument('--die-after', type=float, default=None)
    p.add_argument('--exit-code', type=int, default=3)
    p.add_argument('--ignore-sigint', action='store_true')
    p.add_argument('--ignore-sigterm', action='store_true')
    p.add_argument('--grandchild', action='store_true')
    p.add_argument('--pty', default=None)
    p.add_argument('--fail-on-sigint', type=int, default=None)
    args = p.parse_args(argv)
    if args.ignore_sigint:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    if args.ignore_sigterm:
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
    print(f'argv={sys.argv[1:]!r}', flush=True)
    check = os.environ.get('ROS_PYTHON_CHECK_FIELDS', '<unset>')
    print(
        f'env ROS_PYTHON_CHECK_FIELDS={check} GLORY_RESPAWN={os.environ.get("GLORY_RESPAWN", "0")}'
    )
    if args.grandchild:
        gc = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(600)'])
        print(f'grandchild pid={gc.pid}', flush=True)
    print(f'ready pid={os.getpid()}', flush=True)
    if args.pty:
        fd = os.open(args.pty, os.O_RDWR | os.O_NOCTTY)
        os.write(fd, f'hello from {args.name}\n'.encode())
        data = b''
        while not data.endswith(b'\n'):
            data += os.read(fd, 100)
        print(f'received {data.decode().strip()!r}', flush=True)
    start = time.monotonic()
    try:
        while True:
            if args.die_after is not None and time.monotonic() - start > args.die_after:
                print(f'dying with exit code {args.exit_code}', flush=True)
                return args.exit_code
            time.sleep(0.05)
    except KeyboardInterrupt:
        if args.fail_on_sigint is not None:
            print('cannot stop cleanly: failing', flush=True)
            return args.fail_on_sigint
        print('interrupted, exiting cleanly', flush=True)
        return 0


if __name__ == '__main__':
    sys.exit(main())
