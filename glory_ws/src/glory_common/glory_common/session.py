"""What Glory's short rclpy command-line tools share: start-up, signals, types by name, names.

The tools (``mission.py``'s verbs, glory_bag's record and play, glory_cli's ``ros2``, the demo)
are not long-running nodes in the house pattern (:func:`glory_common.node.run_node`): each
makes a node or two and runs its own loop. So rclpy's signal handlers are off and
SIGINT/SIGTERM only set a :class:`StopFlag` that the loop checks (a bag is then closed, a goal
cancelled, the graph stopped). rclpy is imported when first needed: importing this module
costs nothing.
"""

from __future__ import annotations

from collections.abc import Sequence
import importlib
import signal
import threading
from types import FrameType, ModuleType
from typing import Any

from glory_common.dds import apply_dds_profile

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class MessageTypeError(LookupError):
    """A message type name that is malformed or not installed (one-line message)."""


class StopFlag:
    """SIGINT/SIGTERM set ``event`` (and ``signum``) instead of raising; install on creation."""

    def __init__(self, signals: Sequence[signal.Signals] = STOP_SIGNALS) -> None:
        self.event = threading.Event()
        self.signum: int | None = None
        for sig in signals:
            signal.signal(sig, self._on_signal)

    def _on_signal(self, signum: int, _frame: FrameType | None) -> None:
        self.signum = signum
        self.event.set()

    def is_set(self) -> bool:
        """True once a stop signal arrived."""
        return self.event.is_set()


def init_ros(argv: Sequence[str] | None = None) -> ModuleType:
    """rclpy, initialised once with the Glory DDS profile and its signal handlers off.

    ``argv``: the ``--ros-args`` command line rclpy parses (None: ``sys.argv``, rclpy's
    default). The DDS profile (:func:`glory_common.dds.apply_dds_profile`) is applied before the
    first participant, so children started afterwards inherit it too. Already initialised: the
    same rclpy, untouched.
    """
    apply_dds_profile()
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    if not rclpy.ok():
        args = None if argv is None else list(argv)
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    return rclpy


def message_class(msgtype: str) -> type:
    """``'pkg/msg/Name'`` -> the generated Python class; MessageTypeError when it is not there.

    The types rosidl derives from an action or a service are found too, as ros2cli finds
    them: ``pkg/action/Name_FeedbackMessage`` (an action topic's type), ``..._Goal``,
    ``..._SendGoal_Request``, ``..._GetResult_Event``, ``pkg/srv/Name_Event`` (a service
    event) are classes of the module that defines ``Name``.
    """
    parts = msgtype.split('/')
    if len(parts) != 3 or not all(p.isidentifier() for p in parts):
        raise MessageTypeError(f"message type {msgtype!r}: expected 'package/msg/Name'")
    pkg, kind, name = parts
    try:
        module = importlib.import_module(f'{pkg}.{kind}')
    except ImportError as exc:
        raise MessageTypeError(f'message type {msgtype} is not installed ({exc})') from None
    found = getattr(module, name, None)
    if found is None and kind in ('action', 'srv'):
        found = _derived_class(module, name)
    if found is None:
        raise MessageTypeError(
            f'message type {msgtype} is not installed (module {pkg}.{kind} has no {name})'
        )
    return found


def _derived_class(module: ModuleType, name: str) -> type | None:
    """``Name_Suffix`` from the module of the interface ``Name`` of an action/srv package."""
    for attr in dir(module):
        if name.startswith(attr + '_'):
            owner = importlib.import_module(getattr(module, attr).__module__)
            found = getattr(owner, name, None)
            if isinstance(found, type):
                return found
    return None


def ns_topic(ns: str, topic: str) -> str:
    """``topic`` under the robot namespace ``ns`` ('robot1', '/robot1/'; '' = none).

    Absolute topics are prefixed too (``/glory/pose`` -> ``/robot1/glory/pose``); relative
    ones are left to rcl's own namespace remapping.
    """
    prefix = '/' + ns.strip('/') if ns.strip('/') else ''
    return prefix + topic if topic.startswith('/') else topic


def duration(seconds: float) -> Any:
    """An rclpy Duration of ``seconds`` [s]."""
    from rclpy.duration import Duration

    return Duration(nanoseconds=int(seconds * 1e9))
