"""``python -m glory_cli ...`` is ``ros2 ...`` (what .venv/bin/ros2 runs).

The launcher starts Python with SIGINT ignored (GLORY_ROS2_SIGINT=1), so that a Ctrl-C during
interpreter start-up cannot print a traceback; Ctrl-C is handled again from here on.
"""

import os
import signal

if os.environ.pop('GLORY_ROS2_SIGINT', '') == '1':
    signal.signal(signal.SIGINT, signal.default_int_handler)

from glory_cli import interrupted

try:
    from glory_cli.cli import main

    rc = main()
except KeyboardInterrupt:
    rc = int(signal.SIGINT)
except Exception as exc:
    if not interrupted(exc):  # a Ctrl-C inside an import comes out as its ImportError
        raise
    rc = int(signal.SIGINT)
raise SystemExit(rc)
