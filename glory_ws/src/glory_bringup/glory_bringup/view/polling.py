"""A bare rclpy node whose subscriptions are polled at a fixed rate in a thread of its own.

The viewer's CPU (issue 24 Sec. 2: 18-26 % of a core on a full-rate camera, target 10 %) was
mostly rclpy waking up: every message of a 100 Hz topic, every camera frame, rebuilt the
executor's wait set and ran a Python callback, and half the frames were then dropped by the
rate limit. A :class:`PolledNode` instead wakes up ``rate`` times a second and takes what is
there: with KEEP_LAST 1 subscriptions only the newest message of a topic is ever taken (the
older ones are overwritten inside DDS, never copied into Python), and a camera polled at the
rate the viewer sends images takes only the frames it sends. ``active()`` (optional) skips a
poll when nobody would use what it takes (no client on the image channel). The node has no
parameter services and no rosout (a wake-up walks its few entities only). ``after``
(optional) runs after each poll: what is sent once per poll (the newest pose's transform).
"""

from __future__ import annotations

from collections.abc import Callable
import threading
import time
from typing import Any

import rclpy
from rclpy._rclpy_pybind11 import RCLError
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor


class PolledNode:
    """A node (``name``, in ``namespace``) polled ``rate`` times a second (module docstring).

    Subscribe with :meth:`subscribe`; :meth:`start` starts the thread, :meth:`stop` ends it
    and the node.
    """

    def __init__(
        self,
        context: Any,
        name: str,
        namespace: str,
        rate: float,
        active: Callable[[], bool] | None = None,
        after: Callable[[], None] | None = None,
    ) -> None:
        self.node = rclpy.create_node(
            name,
            namespace=namespace,
            context=context,
            start_parameter_services=False,
            use_global_arguments=False,
            enable_rosout=False,
        )
        self.period = 1.0 / rate
        self._active = active
        self._after = after
        self._context = context
        self._executor = SingleThreadedExecutor(context=context)
        self._executor.add_node(self.node)
        self._stopping = threading.Event()
        self._ran = False
        self._thread = threading.Thread(target=self._loop, name=f'poll-{name}', daemon=True)
        self.polls = 0

    def subscribe(self, msg_type: Any, topic: str, callback: Callable, qos: Any, **kw) -> Any:
        """A subscription whose callback runs at the next poll (``kw``: e.g. ``raw=True``)."""

        def run(msg: Any) -> None:
            self._ran = True
            callback(msg)

        return self.node.create_subscription(msg_type, topic, run, qos, **kw)

    create_subscription = subscribe  # what glory_bringup.view.scene_ros.subscribe_scene calls

    def start(self) -> None:
        self._thread.start()

    def _loop(self) -> None:
        next_at = time.monotonic()
        try:
            while self._context.ok() and not self._stopping.is_set():
                if self._active is None or self._active():
                    self._drain()
                    self.polls += 1
                    if self._after is not None:
                        self._after()
                next_at = max(next_at + self.period, time.monotonic() - self.period)
                self._stopping.wait(max(0.0, next_at - time.monotonic()))
        except (ExternalShutdownException, RCLError):
            pass  # shutting down

    def _drain(self) -> None:
        """Every callback that is ready now (one wait, then each ready entity in turn)."""
        for _ in range(1000):
            self._ran = False
            self._executor.spin_once(timeout_sec=0.0)
            if not self._ran:
                return

    def stop(self) -> None:
        self._stopping.set()
        if self._thread.is_alive():
            self._thread.join(2.0)
        self._executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
