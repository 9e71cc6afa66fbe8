"""``python -m glory_cli ...`` is ``ros2 ...`` (what .venv/bin/ros2 runs)."""

from glory_cli.cli import main

raise SystemExit(main())
