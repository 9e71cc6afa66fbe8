"""The trackers' image intake: the newest frame to a worker thread, never a queue (no ROS).

Both tracker nodes (``tracker_node``, ``arena_tracker_node``) take images the same way: the
subscription callback (:meth:`FrameIntake.put`) leaves the message in a one-message slot (a
message replaced there before the worker took it is counted as dropped) and a worker thread
decodes it (:func:`glory_vision.imageconv.fields_to_bgr`) and hands the BGR frame to the
node's ``on_frame``; an image that does not decode goes to ``on_refused`` with a one-line
reason, and whatever a frame raises is reported (:class:`ErrorOnce`) without ending the
worker: nothing a frame contains stops the node.

The messages are duck-typed (``header``, ``encoding``, ``height``, ``width``, ``step``,
``data``: sensor_msgs/Image), so this module needs no ROS.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
import threading
from typing import Any

import numpy as np

from .imageconv import EncodingError, fields_to_bgr

__all__ = ['ErrorOnce', 'FrameCounts', 'FrameIntake']


class ErrorOnce:
    """Errors logged once per text (``log``: e.g. a node logger's ``error``); the last one
    is kept for the next /diagnostics (:meth:`take_last`)."""

    def __init__(self, log: Callable[[str], Any]) -> None:
        self._log = log
        self._seen: set[str] = set()
        self._last = ''

    def report(self, text: str) -> None:
        """Keep ``text`` as the last error; log it the first time it is seen."""
        self._last = text
        if text not in self._seen:
            self._seen.add(text)
            self._log(text + ' (logged once)')

    def take_last(self) -> str:
        """The last error since the previous call ('' = none), forgotten once taken."""
        text, self._last = self._last, ''
        return text


@dataclass(frozen=True)
class FrameCounts:
    """Frames since start: received (from the topic or a source), dropped (not processed:
    replaced in the slot, or refused) and refused (did not decode, or the tracker refused
    them)."""

    received: int
    dropped: int
    refused: int


class FrameIntake:
    """The newest image to ``on_frame(frame, header)`` in a worker thread (module docstring).

    Args:
        on_frame: called in the worker with the BGR frame (H, W, 3) uint8 and the header.
        on_refused: called in the worker with the header and the one-line reason when the
            image does not decode (its counts are already taken).
        errors: where an exception of ``on_frame`` is reported.
        name: the worker thread's name.
    """

    def __init__(
        self,
        on_frame: Callable[[np.ndarray, Any], None],
        on_refused: Callable[[Any, str], None],
        errors: ErrorOnce,
        name: str = 'tracker',
    ) -> None:
        self._on_frame = on_frame
        self._on_refused = on_refused
        self._errors = errors
        self._lock = threading.Lock()
        self._slot: Any = None
        self._received = self._dropped = self._refused = 0
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._work, name=name, daemon=True)

    @property
    def counts(self) -> FrameCounts:
        """The counts so far."""
        with self._lock:
            return FrameCounts(self._received, self._dropped, self._refused)

    def start(self) -> None:
        """Start the worker."""
        self._thread.start()

    def stop(self, timeout: float = 5.0) -> None:
        """Stop the worker (it may be publishing) and wait for it at most ``timeout`` s."""
        self._stop.set()
        self._wake.set()
        if self._thread.is_alive():
            self._thread.join(timeout)

    def put(self, msg: Any) -> None:
        """An image message (the subscription callback): into the slot, the previous one
        dropped if the worker did not take it."""
        with self._lock:
            self._received += 1
            if self._slot is not None:
                self._dropped += 1
            self._slot = msg
        self._wake.set()

    def count_received(self) -> None:
        """A frame received another way (an OpenCV source), processed by the caller."""
        with self._lock:
            self._received += 1

    def count_refusal(self) -> None:
        """A frame refused (not processed): dropped and refused."""
        with self._lock:
            self._dropped += 1
            self._refused += 1

    def _work(self) -> None:
        while not self._stop.is_set():
            if not self._wake.wait(0.1):
                continue
            with self._lock:
                msg, self._slot = self._slot, None
                self._wake.clear()
            if msg is None or self._stop.is_set():
                continue
            try:
                try:
                    frame = fields_to_bgr(msg.encoding, msg.height, msg.width, msg.step, msg.data)
                except EncodingError as exc:
                    self.count_refusal()
                    self._on_refused(msg.header, f'image refused: {exc}')
                    continue
                self._on_frame(frame, msg.header)
            except Exception as exc:  # noqa: BLE001 - the worker must outlive any one frame
                self._errors.report(f'frame handling failed: {type(exc).__name__}: {exc}')
