"""Two linked pseudo-terminals for the graph runner, like ``socat pty pty`` (no rclpy).

A profile's ``pty_pairs`` (e.g. the radio bridge's serial port and the microcontroller
emulator's) become one :class:`LinkedPtyPair` each: the nodes open the slave device paths it
gives as if they were the two ends of a serial cable.
"""

from __future__ import annotations

import contextlib
import os
import select
import threading
import tty


class LinkedPtyPair:
    """Two linked pseudo-terminals (what ``socat pty pty`` makes) without socat.

    Each end is an ``os.openpty()`` pair in raw mode; a thread copies bytes between the two
    masters. ``paths`` are the slave device paths handed to the two processes.
    """

    def __init__(self, name: str, ends: tuple[str, str]) -> None:
        self.name = name
        self._fds = []
        self.paths: dict[str, str] = {}
        for end in ends:
            master, slave = os.openpty()
            tty.setraw(slave)
            os.set_blocking(master, False)
            self._fds.append((master, slave))
            self.paths[f'{name}.{end}'] = os.ttyname(slave)
        self.bytes_relayed = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f'pty-{name}', daemon=True)
        self._thread.start()

    def _run(self) -> None:
        (ma, _), (mb, _) = self._fds
        peer = {ma: mb, mb: ma}
        pending = {ma: b'', mb: b''}  # bytes waiting to be written INTO that master
        while not self._stop.is_set():
            want_write = [fd for fd, data in pending.items() if data]
            try:
                readable, writable, _ = select.select([ma, mb], want_write, [], 0.1)
            except (OSError, ValueError):
                return
            for fd in readable:
                try:
                    data = os.read(fd, 65536)
                except (BlockingIOError, InterruptedError):
                    continue
                except OSError:  # EIO: no slave open at the moment
                    continue
                if data:
                    pending[peer[fd]] += data
                    self.bytes_relayed += len(data)
            for fd in writable:
                try:
                    n = os.write(fd, pending[fd])
                    pending[fd] = pending[fd][n:]
                except (BlockingIOError, InterruptedError):
                    pass
                except OSError:
                    pending[fd] = b''

    def close(self) -> None:
        self._stop.set()
        self._thread.join(1.0)
        for master, slave in self._fds:
            for fd in (master, slave):
                with contextlib.suppress(OSError):
                    os.close(fd)
