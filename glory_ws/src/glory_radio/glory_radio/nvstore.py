"""Non-volatile state of protocol v2: the bridge's counter file, the MCU's EEPROM and RTC models.

Both ends keep their frame counter across restarts *without a write per frame*, by reserving:
a stored value ``F`` means "every counter below F may already have been used". A new
reservation ``F = c + reserve`` is written (and made durable) before counter ``c >= F`` is
used, so after a restart (or a power cut at any instant) the counters start at the stored
``F``, above anything ever sent or accepted. Counters are the base station's time in 10 ms
ticks (``protocol_v2``), so a reserve is a span of time (the bridge's 200 ticks: 2 s).

- :class:`BaseClock`: the bridge's time for counters: the system clock, never going back.
- :class:`TxCounter`: the bridge's counter, a one-line file (atomic replace, the file and its
  directory fsync'ed); a failed write raises :class:`CounterWriteError` and nothing is sent.
- :class:`EepromCounterStore`: the microcontroller's storage as the emulator models it, a ring
  of ``slots`` EEPROM cells written round robin (wear levelling), each with an endurance of
  ``endurance`` writes; a cell holds the 40-bit value and its complement, so a blank cell
  (all 0xFF) and a cell torn by a power cut are recognised and ignored. The newest valid cell
  is the largest value. ``write`` returns a status (a value wider than the cell, or a failed
  file write: False), and the receiver accepts no frame whose reservation was not stored.
- :class:`FileRtc`: the robot's battery-backed real-time clock, kept in the same file (it
  survives the emulator's restart as the RTC survives a power cycle).
"""

from __future__ import annotations

from collections.abc import Callable
import json
import os
from pathlib import Path
import time
from typing import Any

from glory_radio.protocol_v2 import COUNTER_MAX, COUNTER_TICK_US, COUNTER_TOP_WINDOW

CELL_MASK = COUNTER_MAX  # a cell stores 40 bits (5 bytes) and their complement


def atomic_write(path: Path, text: str) -> None:
    """Replace ``path`` with ``text`` durably: temporary file fsync'ed, renamed, and the
    directory fsync'ed (so the rename itself survives a power cut). OSError on failure."""
    tmp = path.with_name(f'.{path.name}.{os.getpid()}.tmp')
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_NOFOLLOW, 0o600)
    with os.fdopen(fd, 'w', encoding='ascii') as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    dir_fd = os.open(path.parent, os.O_RDONLY | os.O_DIRECTORY)
    try:
        os.fsync(dir_fd)
    finally:
        os.close(dir_fd)


def system_time_us() -> int:
    """This computer's clock [us since 1970-01-01 UTC]."""
    return time.time_ns() // 1000


class CounterExhaustedError(RuntimeError):
    """The 40-bit frame counter reached its top window: provision a new key ("rekey")."""


class CounterWriteError(RuntimeError):
    """The counter reservation could not be made durable: nothing may be sent."""


class BaseClock:
    """The base station's time for frame counters [us]: ``wall_us()`` (the system clock, or the
    ROS clock in simulation), never going back and never below ``floor_us``.

    When the wall clock steps back, time continues from the last value at the clock's rate
    (an offset, kept until restart; ``steps_back`` counts it). A step forward is followed at
    once (the robot follows it too: docs/radio_protocol.md, "Freshness").
    """

    def __init__(self, wall_us: Callable[[], int] = system_time_us, floor_us: int = 0) -> None:
        self._wall = wall_us
        self._floor = floor_us
        self.offset_us = 0
        self._started = False
        self._last = 0
        self.steps_back = 0
        self.last_step_back_us = 0

    def now_us(self) -> int:
        w = self._wall()
        if w <= 0:  # a simulated clock before its first message: no time yet
            return max(self._last, self._floor)
        if not self._started:
            self._started = True
            self.offset_us = max(0, self._floor - w)
        t = w + self.offset_us
        if t < self._last:
            self.steps_back += 1
            self.last_step_back_us = self._last - t
            self.offset_us += self._last - t
            t = self._last
        self._last = t
        return t


class TxCounter:
    """The transmitter's frame counter, persisted by reservation in ``path`` (None: in memory).

    A call returns the next counter: ``max(last + 1, clock time in ticks)``, above everything
    ever reserved (across restarts). ``writes`` counts the reservations written. Raises
    :class:`CounterWriteError` when a needed reservation cannot be stored (nothing is used then;
    a later call retries) and :class:`CounterExhaustedError` near the top.
    """

    def __init__(
        self,
        path: str | Path | None,
        reserve: int = 200,
        wall_us: Callable[[], int] = system_time_us,
    ) -> None:
        if reserve < 1:
            raise ValueError(f'reserve must be >= 1, got {reserve}')
        self.path = None if path is None else Path(path).expanduser()
        self.reserve = reserve
        self.writes = 0
        self.created = False
        stored = 0
        if self.path is not None:
            try:
                stored = int(self.path.read_text(encoding='ascii').strip())
            except FileNotFoundError:
                self.created = True
            except (OSError, ValueError) as err:
                raise ValueError(
                    f"counter_file '{self.path}' is unreadable ({err.__class__.__name__}): "
                    'restore it, or provision a new key (a lost counter reopens nothing, but '
                    'the robot rejects counters it has seen)'
                ) from None
        self.stored = stored
        self.clock = BaseClock(wall_us, stored * COUNTER_TICK_US)
        self._next = stored  # the lowest counter still unused
        self._limit = stored  # nothing reserved yet

    @property
    def value(self) -> int:
        """The lowest counter the next frame may get."""
        return self._next

    def __call__(self) -> int:
        c = max(self._next, self.clock.now_us() // COUNTER_TICK_US)
        if c > COUNTER_MAX - COUNTER_TOP_WINDOW:
            raise CounterExhaustedError(
                f'frame counter at its top ({c} of 2^40): provision a new key (rekey)'
            )
        if c >= self._limit:
            limit = c + self.reserve
            if self.path is not None:
                try:
                    atomic_write(self.path, f'{limit}\n')
                except OSError as err:
                    raise CounterWriteError(
                        f"counter_file '{self.path}' cannot be written ({err}): nothing is sent "
                        'until it can (a counter must never be used twice)'
                    ) from None
            self._limit = limit
            self.writes += 1
        self._next = c + 1
        return c


class EepromCounterStore:
    """The MCU's counter reservation in a wear-levelled EEPROM ring (file-backed model).

    ``load()`` gives the stored reservation (0 when blank); ``write(value)`` stores a larger
    one in the next cell and returns whether it is stored. ``path`` None keeps the cells in
    memory (a "power cycle" is a new object on the same cells via :meth:`cells`). The file also
    holds the RTC's state (:class:`FileRtc`), as the robot's board holds both.
    """

    def __init__(
        self,
        path: str | Path | None = None,
        slots: int = 64,
        endurance: int = 100_000,
        cells: list[list[int]] | None = None,
    ) -> None:
        if slots < 1 or endurance < 1:
            raise ValueError('slots and endurance must be >= 1')
        self.path = None if path is None else Path(path).expanduser()
        self.slots = slots
        self.endurance = endurance
        self.rtc_state: dict[str, Any] | None = None
        self.write_failures = 0
        # Per cell: [value, complement, writes]; a blank cell is all ones: [MASK, MASK, 0].
        self._cells = cells if cells is not None else self._read()

    def _blank(self) -> list[list[int]]:
        return [[CELL_MASK, CELL_MASK, 0] for _ in range(self.slots)]

    def _read(self) -> list[list[int]]:
        if self.path is None:
            return self._blank()
        try:
            data = json.loads(self.path.read_text(encoding='ascii'))
            cells = [list(map(int, c)) for c in data['cells']]
            if len(cells) != self.slots:
                raise ValueError('slot count changed')
            self.rtc_state = data.get('rtc')
            return cells
        except FileNotFoundError:
            return self._blank()
        except (OSError, ValueError, KeyError, TypeError) as err:
            raise ValueError(
                f"storage_file '{self.path}' is not an EEPROM image of {self.slots} cells "
                f'({err}); move it away only if the key is also replaced'
            ) from None

    @property
    def cells(self) -> list[list[int]]:
        return self._cells

    def _valid(self) -> list[tuple[int, int]]:
        """(value, slot) of every cell whose complement matches (blank and torn cells fail)."""
        return [
            (c[0], i)
            for i, c in enumerate(self._cells)
            if 0 <= c[0] <= CELL_MASK and c[0] ^ c[1] == CELL_MASK
        ]

    def load(self) -> int:
        """The stored reservation: every counter below it may have been used (0: blank)."""
        valid = self._valid()
        return max(valid)[0] if valid else 0

    def write(self, value: int) -> bool:
        """Store ``value`` (> the stored one) in the cell after the newest one; True when it is
        durable. False (nothing changed) for a value the 40-bit cell cannot hold or a failed
        write: the receiver then refuses the frame that needed it."""
        if not 0 <= value <= CELL_MASK:
            self.write_failures += 1
            return False
        valid = self._valid()
        slot = (max(valid)[1] + 1) % self.slots if valid else 0
        cell = self._cells[slot]
        old = list(cell)
        cell[0], cell[1], cell[2] = value, value ^ CELL_MASK, cell[2] + 1
        if not self.save():
            cell[:] = old
            return False
        return True

    def save(self) -> bool:
        """Write the image (cells and RTC state) to the file; False when that failed."""
        if self.path is None:
            return True
        data: dict[str, Any] = {'cells': self._cells}
        if self.rtc_state is not None:
            data['rtc'] = self.rtc_state
        try:
            atomic_write(self.path, json.dumps(data) + '\n')
        except OSError:
            self.write_failures += 1
            return False
        return True

    @property
    def writes(self) -> int:
        return sum(c[2] for c in self._cells)

    @property
    def wear(self) -> float:
        """Fraction of the most worn cell's endurance used."""
        return max(c[2] for c in self._cells) / self.endurance


class FileRtc:
    """The emulated robot's battery-backed RTC (a DS3231 in the design: +-2 ppm), kept in the
    EEPROM model's file: its time is the world's clock ``world_us()`` (the host's clock, or the
    ROS clock in simulation) plus the offset it was last set to, drifting ``drift_ppm``.

    A file without an RTC state is a freshly provisioned robot: its RTC set to the world's time
    (docs/radio_protocol.md, "Provisioning"). ``valid: false`` in the file models an RTC that
    lost time (its oscillator stopped, a flat battery): it reads None until it is set.
    """

    def __init__(
        self,
        store: EepromCounterStore,
        world_us: Callable[[], int] = system_time_us,
        drift_ppm: float = 0.0,
    ) -> None:
        self.store = store
        self._world = world_us
        self._drift = self.drift_ppm = drift_ppm
        self._provision()

    def _provision(self) -> bool:
        """Set a new RTC to the world's time (once the world has one: a simulated clock reads
        0 before its first message); False while it cannot be."""
        st = self.store.rtc_state
        if st is None:
            world = self._world()
            if world <= 0:
                return False
            st = self.store.rtc_state = {'offset_us': 0, 'set_world_us': world, 'valid': True}
            st['drift_ppm'] = self._drift
            self.store.save()
        self.drift_ppm = float(st.setdefault('drift_ppm', self._drift))
        return True

    def read_us(self) -> int | None:
        if not self._provision():
            return None
        st = self.store.rtc_state
        if not st.get('valid', True):
            return None
        world = self._world()
        drift = round((world - int(st['set_world_us'])) * self.drift_ppm * 1e-6)
        return world + int(st['offset_us']) + drift

    def write_us(self, t_us: int) -> bool:
        if not self._provision():
            return False
        world = self._world()
        old = dict(self.store.rtc_state)
        self.store.rtc_state.update(offset_us=t_us - world, set_world_us=world, valid=True)
        if self.store.save():
            return True
        self.store.rtc_state = old
        return False
