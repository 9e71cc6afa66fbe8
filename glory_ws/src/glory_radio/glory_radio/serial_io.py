"""What both radio nodes do with their serial ports, without rclpy: the retry schedule.

(The port loops themselves are in ``bridge_io`` and ``emulator_io``.)
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class Backoff:
    """Retry delays [s] for reopening a port: initial, doubling, capped at ``maximum``."""

    initial: float = 0.5
    maximum: float = 5.0

    def __post_init__(self) -> None:
        if not 0 < self.initial <= self.maximum:
            raise ValueError(f'need 0 < initial <= maximum, got {self.initial}, {self.maximum}')
        self._next = self.initial

    def next_delay(self) -> float:
        delay = self._next
        self._next = min(self._next * 2.0, self.maximum)
        return delay

    def reset(self) -> None:
        self._next = self.initial
