"""Non-volatile frame counters of protocol v2: the bridge's file and the MCU's EEPROM model.

Both ends keep their frame counter across restarts *without a write per frame*, by reserving:
a stored value ``F`` means "every counter below F may already have been used". A new
reservation ``F = c + reserve`` is written (and made durable) before counter ``c >= F`` is
used, so after a restart (or a power cut at any instant) the counters start at the stored
``F``, above anything ever sent or accepted. That costs one write per ``reserve`` frames and
skips at most ``reserve`` counters per restart.

- :class:`TxCounter`: the bridge's counter, a one-line file (atomic replace + fsync).
- :class:`EepromCounterStore`: the microcontroller's storage as the emulator models it, a ring
  of ``slots`` EEPROM cells written round robin (wear levelling), each with an endurance of
  ``endurance`` writes; a cell holds the value and its bitwise complement, so a cell torn by
  a power cut is recognised and ignored. The newest valid cell is the largest value. The
  model counts writes per cell and reports the wear.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from glory_radio.protocol_v2 import COUNTER_MAX


def _atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(f'.{path.name}.{os.getpid()}.tmp')
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, 'w', encoding='ascii') as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


class CounterExhaustedError(RuntimeError):
    """The 32-bit frame counter is used up: provision a new key (docs/radio_protocol.md)."""


class TxCounter:
    """The transmitter's frame counter, persisted by reservation in ``path`` (None: in memory).

    ``next()`` returns 1, 2, 3, ... across restarts (with a jump of at most ``reserve`` after a
    restart). ``writes`` counts the reservations written.
    """

    def __init__(self, path: str | Path | None, reserve: int = 1024, start: int = 1) -> None:
        if reserve < 1:
            raise ValueError(f'reserve must be >= 1, got {reserve}')
        self.path = None if path is None else Path(path).expanduser()
        self.reserve = reserve
        self.writes = 0
        self.created = False
        stored = start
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
        self._next = max(stored, start)
        self._limit = self._next  # nothing reserved yet

    @property
    def value(self) -> int:
        """The counter the next frame gets."""
        return self._next

    def __call__(self) -> int:
        c = self._next
        if c > COUNTER_MAX:
            raise CounterExhaustedError('frame counter exhausted (2^32): provision a new key')
        if c >= self._limit:
            self._limit = min(c + self.reserve, COUNTER_MAX + 1)
            if self.path is not None:
                _atomic_write(self.path, f'{self._limit}\n')
            self.writes += 1
        self._next = c + 1
        return c


class EepromCounterStore:
    """The MCU's counter reservation in a wear-levelled EEPROM ring (file-backed model).

    ``load()`` gives the stored reservation (0 when blank); ``write(value)`` stores a larger
    one in the next cell. ``path`` None keeps the cells in memory (a "power cycle" is a new
    object on the same cells via :meth:`cells`).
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
        # Per cell: [value, complement, writes]; a blank cell is [0xFFFFFFFF, 0xFFFFFFFF, 0].
        self._cells = cells if cells is not None else self._read()

    def _blank(self) -> list[list[int]]:
        return [[0xFFFFFFFF, 0xFFFFFFFF, 0] for _ in range(self.slots)]

    def _read(self) -> list[list[int]]:
        if self.path is None:
            return self._blank()
        try:
            data = json.loads(self.path.read_text(encoding='ascii'))
            cells = [list(map(int, c)) for c in data['cells']]
            if len(cells) != self.slots:
                raise ValueError('slot count changed')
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
        return [
            (c[0], i)
            for i, c in enumerate(self._cells)
            if c[0] ^ c[1] == 0xFFFFFFFF and c[0] != 0xFFFFFFFF
        ]

    def load(self) -> int:
        """The stored reservation: every counter below it may have been used (0: blank)."""
        valid = self._valid()
        return max(valid)[0] if valid else 0

    def write(self, value: int) -> None:
        """Store ``value`` (> the stored one) in the cell after the newest one."""
        valid = self._valid()
        slot = (max(valid)[1] + 1) % self.slots if valid else 0
        cell = self._cells[slot]
        cell[0], cell[1], cell[2] = value, value ^ 0xFFFFFFFF, cell[2] + 1
        if self.path is not None:
            _atomic_write(self.path, json.dumps({'cells': self._cells}) + '\n')

    @property
    def writes(self) -> int:
        return sum(c[2] for c in self._cells)

    @property
    def wear(self) -> float:
        """Fraction of the most worn cell's endurance used."""
        return max(c[2] for c in self._cells) / self.endurance
