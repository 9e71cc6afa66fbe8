"""The microcontroller emulator's byte source, without rclpy: a pseudo-terminal it creates
(its slave end published through a symlink) or a serial port it opens (pyserial, with the
errors logged once each). ``read(wait)`` returns the bytes that came within ``wait`` seconds.
"""

from __future__ import annotations

import contextlib
import os
import select
import tty
from typing import Any, Protocol

import serial


class Logger(Protocol):
    def info(self, msg: str) -> Any: ...
    def error(self, msg: str) -> Any: ...


class PtyEndpoint:
    """A pseudo-terminal pair; ``link`` is a symlink to its slave (the bridge's port)."""

    def __init__(self, link: str) -> None:
        self.link = link
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        self.name = os.ttyname(self.slave)
        tmp = f'{link}.{os.getpid()}.tmp'
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        os.symlink(self.name, tmp)
        os.replace(tmp, link)
        self.port_state, self.port_error = 'open', ''

    def read(self, wait: float) -> bytes:
        ready, _, _ = select.select([self.master], [], [], wait)
        return os.read(self.master, 4096) if ready else b''

    def close(self) -> None:
        with contextlib.suppress(OSError):
            if os.readlink(self.link) == self.name:
                os.unlink(self.link)
        os.close(self.master)
        os.close(self.slave)


class SerialSource:
    """A serial port (or pyserial URL) opened on first read; OSError/SerialException when it
    is missing or lost (the caller retries with backoff after ``lost``)."""

    def __init__(self, port: str, baud: int, log: Logger, poll: float) -> None:
        self.port, self.baud, self.log, self.poll = port, baud, log, poll
        self._serial: serial.SerialBase | None = None
        self.port_state, self.port_error = 'closed', ''

    def read(self, wait: float) -> bytes:
        if self._serial is None:
            try:
                self._serial = serial.serial_for_url(
                    self.port, baudrate=self.baud, timeout=self.poll
                )
            except (serial.SerialException, OSError, ValueError) as err:
                if self.port_error != str(err):
                    self.log.error(f"cannot open port '{self.port}': {err}; retrying with backoff")
                self.port_state, self.port_error = 'missing', str(err)
                raise serial.SerialException(str(err)) from None
            self.port_state, self.port_error = 'open', ''
            self.log.info(f"reading port '{self.port}'")
        fd = getattr(self._serial, 'fd', None)  # a POSIX serial port: wait with select
        if fd is not None and not select.select([fd], [], [], wait)[0]:
            return b''
        return self._serial.read(max(1, self._serial.in_waiting))

    def lost(self, err: Exception) -> None:
        """The port failed mid-read: close it (the next read reopens it)."""
        if self._serial is not None:
            self.log.error(f'port lost: {err}; reconnecting')
            with contextlib.suppress(serial.SerialException, OSError):
                self._serial.close()
            self._serial = None
            self.port_state, self.port_error = 'lost', str(err)

    def close(self) -> None:
        if self._serial is not None:
            with contextlib.suppress(serial.SerialException, OSError):
                self._serial.close()
