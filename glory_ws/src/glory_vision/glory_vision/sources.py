"""Frame sources read with OpenCV: a camera device, a video file or image files (no ROS).

``open_source(spec)``: ``spec`` is a device index (``0`` or ``device:0``, also
``/dev/videoN``), a video file path, or a glob / list of image files (``frames/*.png``).
Errors (missing file, unreadable video, no images) raise :class:`SourceError` with what and
where. :class:`SourcePump` reads one frame per call of its ``tick`` (a node's timer) and
hands it on: the one-ball tracker's and the arena tracker's ``source`` parameter.
"""

from __future__ import annotations

from collections.abc import Callable
import glob as globmod
import os
from pathlib import Path
import re

import cv2
import numpy as np

__all__ = ['FrameSource', 'SourcePump', 'SourceError', 'open_source']

_IMAGE_EXT = {'.png', '.jpg', '.jpeg', '.bmp', '.tif', '.tiff', '.ppm', '.pgm'}


class SourceError(RuntimeError):
    """A frame source that cannot be opened or read."""


class FrameSource:
    """Iterates BGR frames. ``read()`` returns (frame or None at the end, label)."""

    def __init__(self, spec: str, size: tuple[int, int] | None = None) -> None:
        self.spec = str(spec).strip()
        self.kind = ''
        self.files: list[str] = []
        self._index = 0
        self._cap: cv2.VideoCapture | None = None
        self.fps = 0.0
        m = re.fullmatch(r'(?:device:)?(\d+)|/dev/video(\d+)', self.spec)
        if m:
            dev = int(m.group(1) or m.group(2))
            self._cap = cv2.VideoCapture(dev)
            if not self._cap.isOpened():
                raise SourceError(
                    f'camera device {dev} could not be opened (is it connected, /dev/video{dev} '
                    'readable by this user?)'
                )
            if size is not None:
                # ask the camera for the calibrated size (a camera may ignore it: frames of
                # another size are then refused by the tracker with a clear message)
                self._cap.set(cv2.CAP_PROP_FRAME_WIDTH, int(size[0]))
                self._cap.set(cv2.CAP_PROP_FRAME_HEIGHT, int(size[1]))
            self.kind = 'device'
            self.fps = float(self._cap.get(cv2.CAP_PROP_FPS) or 0.0)
            return
        if any(c in self.spec for c in '*?[') or Path(self.spec).is_dir():
            pattern = os.path.join(self.spec, '*') if Path(self.spec).is_dir() else self.spec
            self.files = sorted(
                f for f in globmod.glob(pattern) if Path(f).suffix.lower() in _IMAGE_EXT
            )
            if not self.files:
                raise SourceError(f'no image files match {self.spec!r}')
            self.kind = 'images'
            return
        p = Path(self.spec)
        if not p.is_file():
            raise SourceError(f'video/image source not found: {self.spec!r} (no such file)')
        if p.suffix.lower() in _IMAGE_EXT:
            self.files = [str(p)]
            self.kind = 'images'
            return
        self._cap = cv2.VideoCapture(str(p))
        if not self._cap.isOpened():
            raise SourceError(f'video file {self.spec!r} could not be opened (not a video?)')
        ok, frame = self._cap.read()
        if not ok or frame is None:
            raise SourceError(f'video file {self.spec!r} has no readable frame')
        self._first = frame
        self.kind = 'video'
        self.fps = float(self._cap.get(cv2.CAP_PROP_FPS) or 0.0)

    def read(self) -> tuple[np.ndarray | None, str]:
        """The next frame (BGR uint8) and a label (file name or frame number); None at the end.

        Raises SourceError when an image file of the list cannot be read (the caller may skip
        it and go on).
        """
        if self.kind == 'images':
            if self._index >= len(self.files):
                return None, ''
            f = self.files[self._index]
            self._index += 1
            img = cv2.imread(f, cv2.IMREAD_COLOR)
            if img is None:
                raise SourceError(f'image file {f!r} could not be read')
            return img, f
        assert self._cap is not None
        if getattr(self, '_first', None) is not None:
            frame, self._first = self._first, None
        else:
            ok, frame = self._cap.read()
            if not ok:
                return None, ''
        self._index += 1
        return frame, f'{self.spec}#{self._index - 1}'

    def close(self) -> None:
        if self._cap is not None:
            self._cap.release()
            self._cap = None


def open_source(spec: str, size: tuple[int, int] | None = None) -> FrameSource:
    """Open a frame source (see the module docstring). Raises SourceError.

    ``size`` (width, height) px is requested from a camera device (the calibrated size).
    """
    return FrameSource(spec, size)


class SourcePump:
    """An opened source read one frame per :meth:`tick` (a node's timer), handed on.

    ``on_frame(frame)``: a BGR frame; ``on_error(text)``: a frame that could not be read (the
    next tick goes on); ``on_end()``: the source ended (closed here; later ticks do nothing).
    Opening raises SourceError (fatal at a node's start).
    """

    def __init__(
        self,
        spec: str,
        size: tuple[int, int] | None,
        on_frame: Callable[[np.ndarray], None],
        on_error: Callable[[str], None],
        on_end: Callable[[], None],
    ) -> None:
        self.spec = spec
        self.source: FrameSource | None = open_source(spec, size)
        self.kind = self.source.kind
        self.fps = self.source.fps
        self._on_frame, self._on_error, self._on_end = on_frame, on_error, on_end

    def tick(self) -> None:
        if self.source is None:
            return
        try:
            frame, _label = self.source.read()
        except SourceError as exc:
            self._on_error(str(exc))
            return
        if frame is None:
            self.close()
            self._on_end()
            return
        self._on_frame(frame)

    def close(self) -> None:
        if self.source is not None:
            self.source.close()
            self.source = None
