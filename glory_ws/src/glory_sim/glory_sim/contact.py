"""Contact between balls, from the truth (pure; several robots, issue 26).

Two shells of radius R touch when their centres are closer than 2R. `ContactMonitor` is fed
the true centres once per step and keeps the closest approach (pair, distance, time) and
every contact as an event (`Contact`: its start, the pair and the smallest distance while
it lasted); a contact that lasts is one event, not one per step. The simulator node reports
each as an ERROR on /diagnostics (later phase); the in-process arena mission counts them.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
import math

import numpy as np


@dataclass(frozen=True)
class Contact:
    """Two shells touching: from ``t`` (s), robots ``a`` and ``b``, their smallest centre
    distance while touching (m)."""

    t: float
    a: str
    b: str
    distance: float


@dataclass(frozen=True)
class ClosestApproach:
    """The smallest centre distance seen (m), when (s) and between whom."""

    distance: float
    t: float
    a: str
    b: str


def centre_distances(positions: np.ndarray) -> np.ndarray:
    """Pairwise centre distances (N, N) m of centres (N, 2) m (inf on the diagonal)."""
    p = np.asarray(positions, dtype=float).reshape(-1, 2)
    d = np.hypot(p[:, None, 0] - p[None, :, 0], p[:, None, 1] - p[None, :, 1])
    np.fill_diagonal(d, math.inf)
    return d


class ContactMonitor:
    """Closest approach and contacts of named balls of shell radius ``radius`` (m)."""

    def __init__(self, names: Sequence[str], radius: float) -> None:
        if len(set(names)) != len(names) or len(names) < 2:
            raise ValueError(f'contact monitor: need >= 2 distinct robot names, got {names!r}')
        if not (math.isfinite(radius) and radius > 0):
            raise ValueError(f'contact monitor: shell radius {radius!r} m must be > 0')
        self.names = tuple(names)
        self.radius = float(radius)
        self.closest = ClosestApproach(math.inf, math.nan, '', '')
        self.contacts: list[Contact] = []
        self._touching: dict[tuple[int, int], tuple[float, float]] = {}  # pair -> (t0, dmin)

    def tick(self, t: float, positions: np.ndarray) -> list[Contact]:
        """The true centres (N, 2) m at ``t`` (s); the contacts that began now."""
        d = centre_distances(positions)
        if d.shape != (len(self.names),) * 2:
            raise ValueError(f'contact monitor: {len(d)} centres for {len(self.names)} robots')
        i, j = np.unravel_index(int(np.argmin(d)), d.shape)
        if d[i, j] < self.closest.distance:
            a, b = sorted((self.names[i], self.names[j]))
            self.closest = ClosestApproach(float(d[i, j]), float(t), a, b)
        began = []
        for i in range(len(self.names)):
            for j in range(i + 1, len(self.names)):
                key = (i, j)
                if d[i, j] < 2.0 * self.radius:
                    t0, dmin = self._touching.get(key, (float(t), math.inf))
                    if key not in self._touching:
                        began.append(Contact(float(t), self.names[i], self.names[j], d[i, j]))
                    self._touching[key] = (t0, min(dmin, float(d[i, j])))
                elif key in self._touching:
                    t0, dmin = self._touching.pop(key)
                    self.contacts.append(Contact(t0, self.names[i], self.names[j], dmin))
        return began

    def all_contacts(self) -> list[Contact]:
        """Every contact so far, the ones still lasting included (with their smallest
        distance so far)."""
        lasting = [
            Contact(t0, self.names[i], self.names[j], dmin)
            for (i, j), (t0, dmin) in self._touching.items()
        ]
        return sorted(self.contacts + lasting, key=lambda c: c.t)
