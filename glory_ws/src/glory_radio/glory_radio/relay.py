"""A virtual radio: two pseudo-terminals joined through a noisy channel (no rclpy).

The transmitter (radio bridge) opens ``in_link`` like a serial port, the receiver (the
microcontroller emulator, or anything else) opens ``out_link``. Bytes written to the
first come out of the second after ``glory_radio.channel.NoisyChannel`` (bit flips,
dropped and inserted bytes, garbage bursts). Used by tests and ``scripts/radio_channel.py``
to run the whole ROS path over a bad link.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path
import select
import threading
import tty

from glory_radio.channel import ChannelOptions, NoisyChannel


def _pty_at(link: str | Path) -> tuple[int, int, str]:
    master, slave = os.openpty()
    tty.setraw(slave)
    name = os.ttyname(slave)
    link = Path(link)
    tmp = link.with_name(f'.{link.name}.{os.getpid()}.tmp')
    with contextlib.suppress(FileNotFoundError):
        tmp.unlink()
    tmp.symlink_to(name)
    os.replace(tmp, link)
    return master, slave, name


class NoisyPtyRelay:
    """Relays ``in_link`` -> channel -> ``out_link`` in a background thread."""

    def __init__(
        self, in_link: str | Path, out_link: str | Path, channel: ChannelOptions | None = None
    ) -> None:
        self.in_link, self.out_link = Path(in_link), Path(out_link)
        self.channel = NoisyChannel(channel)
        self._in_master, self._in_slave, _ = _pty_at(self.in_link)
        self._out_master, self._out_slave, _ = _pty_at(self.out_link)
        os.set_blocking(self._out_master, False)
        self.bytes_in = 0
        self.bytes_out = 0
        self.bytes_lost_full = 0  # nobody reading out_link: the pty buffer was full
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name='pty_relay', daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            ready, _, _ = select.select([self._in_master], [], [], 0.05)
            if not ready:
                continue
            data = os.read(self._in_master, 4096)
            self.bytes_in += len(data)
            out = self.channel.apply(data)
            self.bytes_out += len(out)
            try:
                n = os.write(self._out_master, out)
            except BlockingIOError:
                n = 0
            self.bytes_lost_full += len(out) - n

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        for link in (self.in_link, self.out_link):
            with contextlib.suppress(OSError):
                link.unlink()
        for fd in (self._in_master, self._in_slave, self._out_master, self._out_slave):
            with contextlib.suppress(OSError):
                os.close(fd)

    def __enter__(self) -> NoisyPtyRelay:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
