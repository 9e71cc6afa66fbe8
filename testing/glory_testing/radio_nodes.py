"""Helpers for tests that run the real radio nodes: a pty the test owns (it sees the bridge's
bytes), a relay that forwards them to the emulator or holds them back (the RollJam pattern),
a planner thread, and the newest diagnostics of a node."""

from __future__ import annotations

import contextlib
import os
from pathlib import Path
import select
import threading
import time
import tty

from glory_msgs.msg import MotorCommand, StopSequence
from rclpy.clock import Clock


def diag_values(collector, name: str) -> dict[str, str] | None:
    """Key/values of the newest DiagnosticStatus called ``name`` (with '_message', '_level')."""
    for msg in reversed(collector.messages):
        for status in msg.status:
            if status.name == name:
                level = status.level[0] if isinstance(status.level, bytes) else status.level
                return {kv.key: kv.value for kv in status.values} | {
                    '_message': status.message,
                    '_level': str(level),
                }
    return None


class HoldingRelay:
    """The bridge writes to a pty this relay owns (``link``); the relay forwards every byte to
    the emulator's pty (``out_link``) or, while holding, keeps them (jammed for the robot,
    recorded by the attacker). ``release(data)`` delivers recorded bytes later."""

    def __init__(self, link: Path) -> None:
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        tmp = link.with_suffix('.tmp')
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        tmp.symlink_to(os.ttyname(self.slave))
        os.replace(tmp, link)
        self.out: int | None = None
        self.holding = True
        self.held = bytearray()
        self.forwarded = 0
        self.last_byte = time.monotonic()
        self._quit = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def connect(self, out_link: Path) -> None:
        """Deliver to the emulator's pty from now on (and stop holding)."""
        self.out = os.open(out_link, os.O_WRONLY | os.O_NOCTTY)
        self.holding = False

    def hold(self) -> None:
        self.held.clear()
        self.holding = True

    def forward(self) -> None:
        self.holding = False

    def release(self, data: bytes) -> None:
        assert self.out is not None
        os.write(self.out, data)

    def _run(self) -> None:
        while not self._quit.is_set():
            if not select.select([self.master], [], [], 0.05)[0]:
                continue
            data = os.read(self.master, 4096)
            self.last_byte = time.monotonic()
            if self.holding or self.out is None:
                self.held += data
            else:
                os.write(self.out, data)
                self.forwarded += len(data)

    def close(self) -> None:
        self._quit.set()
        self._thread.join(2.0)
        for fd in (self.master, self.slave, self.out):
            if fd is not None:
                with contextlib.suppress(OSError):
                    os.close(fd)


class PlannerThread:
    """A planner as the bridge sees it: ``steps`` (a direction) every ``period`` and, if given,
    the stop sequence ``stop`` every 0.3 s stamped with ``clock``'s time (the bridge judges its
    age by it; default: ROS time = the system clock, a bridge without use_sim_time), while
    ``running``; silent otherwise."""

    def __init__(self, pub, stop_pub=None, stop=None, period: float = 0.01, clock=None) -> None:
        self.pub, self.stop_pub, self.stop, self.period = pub, stop_pub, stop, period
        self.clock = clock or Clock()
        self.steps = [0, 1, 0, 0]
        self.running = threading.Event()
        self._quit = threading.Event()
        self.sent = 0
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        last_stop = 0.0
        while not self._quit.is_set():
            if not self.running.wait(0.05):
                continue
            if self.stop is not None and time.monotonic() - last_stop >= 0.3:
                msg = StopSequence()
                msg.header.stamp = self.clock.now().to_msg()
                msg.direction = [d for s in self.stop for d in s]
                self.stop_pub.publish(msg)
                last_stop = time.monotonic()
            cmd = MotorCommand()
            cmd.seq = self.sent
            cmd.direction = list(self.steps)
            self.pub.publish(cmd)
            self.sent += 1
            self._quit.wait(self.period)

    def close(self) -> None:
        self._quit.set()
        self._thread.join(5.0)
