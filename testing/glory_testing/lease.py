"""A number held exclusively on this machine by a file lock (no ROS): the tests' DDS domains
(`glory_testing.DomainLease`) and network labs (`glory_testing.netns.NetLab`) both lease one,
so that parallel test workers and benches never share it."""

from __future__ import annotations

import fcntl
import os
from pathlib import Path


class FileLease:
    """The first free number of ``numbers`` (searched from a start that depends on the pid,
    so that workers rarely contend), held by ``flock`` on ``lock_dir/<number>.lock`` until
    `release` (or the process ends). ``what`` names them in the error when all are taken."""

    def __init__(self, lock_dir: Path, numbers: range, what: str) -> None:
        lock_dir.mkdir(parents=True, exist_ok=True)
        self._fd = -1
        start = (os.getpid() * 7919) % len(numbers)
        for i in range(len(numbers)):
            number = numbers[(start + i) % len(numbers)]
            fd = os.open(lock_dir / f'{number}.lock', os.O_CREAT | os.O_RDWR, 0o666)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                continue
            self.number, self._fd = number, fd
            return
        raise RuntimeError(f'every {what} in {numbers} is taken (locks in {lock_dir})')

    def release(self) -> None:
        """Free the number (idempotent)."""
        if self._fd >= 0:
            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            self._fd = -1
