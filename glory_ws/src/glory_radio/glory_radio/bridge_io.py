"""The radio bridge's serial writer (a thread, no rclpy): it owns the port, opens it (retrying
with backoff while it is missing), writes what the scheduler releases at the link's byte rate,
and on a write error closes the port, drops what is queued and reconnects.

Injected: the scheduler and the condition that guards it (the node's subscriptions offer steps
under it), a logger (``info``/``warning``/``error``, as rclpy's), the port opener and the
monotonic clock. Pacing uses the monotonic clock (the radio is real time).
"""

from __future__ import annotations

from collections.abc import Callable
import contextlib
import threading
import time
from typing import Any, Protocol

import serial

from glory_radio.link import TxScheduler
from glory_radio.serial_io import Backoff


class Logger(Protocol):
    def info(self, msg: str) -> Any: ...
    def warning(self, msg: str) -> Any: ...
    def error(self, msg: str) -> Any: ...


def open_serial(port: str, baud: int, write_timeout: float) -> serial.SerialBase:
    """A pyserial port or URL (socket://...) for writing."""
    return serial.serial_for_url(port, baudrate=baud, timeout=0, write_timeout=write_timeout)


class RadioWriter:
    """Writes the scheduler's frames to the port in a background thread (module docstring)."""

    def __init__(
        self,
        sched: TxScheduler,
        cond: threading.Condition,
        log: Logger,
        port: str,
        baud: int,
        write_timeout: float,
        backoff: Backoff,
        opener: Callable[[str, int, float], serial.SerialBase] = open_serial,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.sched, self.cond, self.log = sched, cond, log
        self.port, self.baud, self.write_timeout = port, baud, write_timeout
        self.backoff, self._opener, self._clock = backoff, opener, clock
        self.port_state = 'closed'
        self.port_error = ''
        self.reconnects = 0
        self.write_errors = 0
        self._serial: serial.SerialBase | None = None
        self._opened_once = False
        self._silences_logged = 0
        self._counter_error_logged = ''
        self._quit = threading.Event()
        self._thread = threading.Thread(target=self._run, name='radio_tx', daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._quit.set()
        with self.cond:
            self.cond.notify_all()
        self._thread.join(2.0)

    def _open(self) -> bool:
        try:
            ser = self._opener(self.port, self.baud, self.write_timeout)
        except (serial.SerialException, OSError, ValueError) as err:
            state = 'missing' if not self._opened_once else 'lost'
            if self.port_state != state or self.port_error != str(err):
                self.log.error(
                    f"cannot open radio port '{self.port}': {err}. Check that the radio is "
                    "plugged in and the 'port' parameter; retrying with backoff up to "
                    f'{self.backoff.maximum} s'
                )
            self.port_state, self.port_error = state, str(err)
            return False
        self._serial = ser
        with self.cond:
            self.sched.set_connected(True, self._clock())
        if self._opened_once:
            self.reconnects += 1
        self._opened_once = True
        self.port_state, self.port_error = 'open', ''
        self.log.info(f"radio port '{self.port}' open at {self.baud} baud")
        return True

    def _close(self, reason: str) -> None:
        ser, self._serial = self._serial, None
        with self.cond:
            self.sched.set_connected(False, self._clock())
        if ser is not None:
            with contextlib.suppress(serial.SerialException, OSError):
                ser.close()
        self.port_state, self.port_error = 'lost', reason

    def _next(self) -> bytes | None:
        """The scheduler's next bytes (waiting up to 50 ms for them); logs what it reports."""
        with self.cond:
            data, wait = self.sched.poll(self._clock())
            silences = self.sched.stats.planner_silences
            counter_error = self.sched.counter_error
            if data is None:
                self.cond.wait(min(wait, 0.05))
        if silences != self._silences_logged:
            self._silences_logged = silences
            self.log.warning(
                f'no command from the planner for {self.sched.options.command_timeout:g} s: '
                'nothing is sent any more (no heartbeat, no stop frame), so the robot stops '
                'on its own watchdog (its stop sequence if fresh, else a hold)'
            )
        if counter_error != self._counter_error_logged:
            self._counter_error_logged = counter_error
            if counter_error:
                self.log.error(f'{counter_error}; the robot stops on its watchdog')
            else:
                self.log.info('counter reserved again: sending')
        return data

    def _write(self, data: bytes, timeouts: int) -> int:
        """Write; the count of consecutive write timeouts after it."""
        assert self._serial is not None
        try:
            self._serial.write(data)
            return 0
        except serial.SerialTimeoutException:
            self.write_errors += 1
            if timeouts + 1 >= 3:
                self.log.warning('radio port write timed out 3 times: reopening it')
                self._close('write timeouts')
                return 0
            return timeouts + 1
        except (serial.SerialException, OSError) as err:
            self.write_errors += 1
            self.log.error(
                f"radio port '{self.port}' lost: {err}; reconnecting (queued steps dropped)"
            )
            self._close(str(err))
            return 0

    def _run(self) -> None:
        timeouts = 0
        while not self._quit.is_set():
            if self._serial is None:
                if self._open():
                    self.backoff.reset()
                else:
                    self._quit.wait(self.backoff.next_delay())
                continue
            data = self._next()
            if data is not None:
                timeouts = self._write(data, timeouts)
        if self._serial is not None:
            self._close('shutdown')
