"""The live view's camera channel: which frames are sent, and as what JPEG (no rclpy).

:class:`CameraFeed` gets every camera frame serialized and decides: no client listening or
too soon after the last one sent (``image_rate``) -> skipped and counted, never decoded;
otherwise decoded (the injected ``decode``), turned into BGR by the one image conversion
(:func:`glory_vision.imageconv.image_to_bgr`; mono8 shown grey), the overlay drawn (the
injected ``draw``) when asked, and encoded as JPEG (``jpeg_quality``). The settings are a
frozen :class:`CameraFeedSettings` read at each frame, so a new one takes effect at the next.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
import enum
import threading
import time
from typing import Any

import cv2
from glory_common.params import setting, validate_fields
from glory_vision.imageconv import EncodingError, image_to_bgr
from glory_vision.overlay import draw_pose_overlay
import numpy as np

from .markers import orientation_matrix
from .scene import SceneState

TRAIL_POINTS = 400  # travelled path points drawn in the overlay
COUNTS = ('frames_received', 'frames_sent', 'skipped_rate', 'skipped_no_client', 'bad_frames')


@dataclass(frozen=True)
class CameraFeedSettings:
    """How the camera channel is sent (each field is the viewer's parameter row)."""

    jpeg_quality: int = setting(80, 'JPEG quality of the camera channel', min=1, max=100)
    image_rate: float = setting(
        15.0, 'most camera frames sent per second', unit='Hz', min=0.0, min_open=True, max=60.0
    )
    overlay: bool = setting(
        False, 'draw the tracked outline, stripe axes, goal and trail on the image'
    )

    def __post_init__(self) -> None:
        validate_fields(self)


class FrameFate(enum.Enum):
    """What became of a received frame (the counts' names)."""

    SENT = 'frames_sent'
    NO_CLIENT = 'skipped_no_client'
    RATE = 'skipped_rate'
    BAD = 'bad_frames'


@dataclass(frozen=True)
class JpegFrame:
    """A frame to send: its header stamp [ns], frame id and the JPEG bytes."""

    stamp_ns: int
    frame_id: str
    jpeg: bytes


class CameraFeed:
    """Rate limit, decode, overlay and JPEG of the camera channel, with injected I/O.

    ``decode``: serialized sensor_msgs/Image -> a message with its fields; ``draw``: draws the
    overlay on a BGR frame in place (None: no overlay available); ``warn``: the node's log;
    ``clock``: monotonic seconds.
    """

    def __init__(
        self,
        settings: CameraFeedSettings,
        decode: Callable[[bytes], Any],
        draw: Callable[[np.ndarray], None] | None,
        warn: Callable[[str], None],
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.settings = settings
        self._decode = decode
        self._draw = draw
        self._warn = warn
        self._clock = clock
        self._last_sent = -float('inf')
        self._counts = dict.fromkeys(COUNTS, 0)
        self._counts_lock = threading.Lock()  # the camera's poll thread counts, diagnostics read
        self.latency_s: deque[float] = deque(maxlen=300)

    def offer(self, raw: bytes, has_client: bool) -> JpegFrame | None:
        """One received frame: the JPEG to send, or None (skipped or refused, counted)."""
        frame, fate = self._encode(raw, has_client)
        with self._counts_lock:  # received and its fate together: they always add up
            self._counts['frames_received'] += 1
            self._counts[fate.value] += 1
        return frame

    @property
    def counts(self) -> dict[str, int]:
        """A copy of the frame counts (received = the sum of the fates, at any moment)."""
        with self._counts_lock:
            return dict(self._counts)

    def _encode(self, raw: bytes, has_client: bool) -> tuple[JpegFrame | None, FrameFate]:
        if not has_client:
            return None, FrameFate.NO_CLIENT
        t = self._clock()
        settings = self.settings
        # a quarter period of slack: the viewer polls the camera at image_rate (polling.py),
        # so a poll a little early is no reason to skip its frame
        if t - self._last_sent < 0.75 / settings.image_rate:
            return None, FrameFate.RATE
        msg = self._decode(bytes(raw))  # the only frames decoded are sent ones
        draw = self._draw if settings.overlay else None
        try:
            bgr = image_to_bgr(msg, allow_mono=True, writable=draw is not None)
        except EncodingError as exc:
            self._warn(f'camera frame refused: {exc}')
            return None, FrameFate.BAD
        self._last_sent = t
        if draw is not None:
            draw(bgr)
        ok, jpeg = cv2.imencode('.jpg', bgr, [cv2.IMWRITE_JPEG_QUALITY, settings.jpeg_quality])
        if not ok:
            return None, FrameFate.BAD
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        frame_id = msg.header.frame_id or 'camera_optical_frame'
        return JpegFrame(stamp, frame_id, jpeg.tobytes()), FrameFate.SENT

    def note_latency(self, now_ns: int, frame: JpegFrame) -> None:
        """Remember how old ``frame`` was when it was sent (for the diagnostics)."""
        self.latency_s.append((now_ns - frame.stamp_ns) * 1e-9)

    def latency_percentiles(self) -> tuple[float, float]:
        """(median, 95th percentile) of the recent frames' latency [s]; nan without frames."""
        if not self.latency_s:
            return float('nan'), float('nan')
        lat = np.array(self.latency_s)
        return float(np.median(lat)), float(np.percentile(lat, 95))


def scene_overlay(camera: Any, scene: SceneState) -> Callable[[np.ndarray], None]:
    """A ``draw`` for :class:`CameraFeed`: the scene's tracked pose, goal and trail on a frame,
    through ``camera`` (the glory_vision CameraModel the frames come from)."""

    def draw(frame: np.ndarray) -> None:
        draw_pose_overlay(
            frame,
            camera,
            radius_m=scene.options.shell_radius,
            centre=scene.centre,
            rotation=orientation_matrix(scene.quat_xyzw),
            goal_xy=scene.goal,
            trail=scene.path.points[-TRAIL_POINTS:],
        )

    return draw
