"""What every rclpy command-line tool of glory_bringup shares: init, signals, types, names.

The tools (``mission.py`` verbs, :mod:`glory_bringup.bagtool`) are not long-running nodes in the
house pattern; they are short programs that create one node, so rclpy's own signal handler is
off and SIGINT/SIGTERM only set a flag that the tool's loop checks (a bag is then closed).
"""

from __future__ import annotations

from collections.abc import Sequence
import importlib
import signal
import threading
from typing import Any

from glory_common.dds import apply_dds_profile


class Stop:
    """SIGINT/SIGTERM -> a flag (rclpy's own signal handling is off)."""

    def __init__(self) -> None:
        self.event = threading.Event()
        self.signum: int | None = None
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._on)

    def _on(self, signum: int, _frame: Any) -> None:
        self.signum = signum
        self.event.set()


def init_ros(argv: Sequence[str] | None) -> Any:
    """rclpy, initialised with ``argv``'s ``--ros-args`` and the Glory DDS profile."""
    apply_dds_profile()  # before the first participant: large frames via shared memory
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(args=list(argv or []), signal_handler_options=SignalHandlerOptions.NO)
    return rclpy


def msg_class(msgtype: str) -> type:
    """'pkg/msg/Name' -> the generated Python class (ImportError when not installed)."""
    pkg, kind, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{pkg}.{kind}'), name)


def ns_topic(ns: str, topic: str) -> str:
    """``topic`` under the robot namespace ``ns`` (absolute topics are prefixed too)."""
    ns = '/' + ns.strip('/') if ns.strip('/') else ''
    return ns + topic if topic.startswith('/') else topic


def duration(seconds: float) -> Any:
    """rclpy Duration of ``seconds``."""
    from rclpy.duration import Duration

    return Duration(nanoseconds=int(seconds * 1e9))
