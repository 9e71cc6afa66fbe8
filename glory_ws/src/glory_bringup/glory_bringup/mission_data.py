"""A mission bag's series as the report reads them (pure numpy, no ROS): `Series` (one topic's
samples) and `MissionData` (every series of a mission, its goals, and the mission time of a
sample: log times mapped onto the track's clock). Read from a bag by report.load_mission."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from glory_common.mission_goals import MissionGoal
import numpy as np


@dataclass
class Series:
    """Samples of one topic: log times [s], header stamps [s] (nan if none), values."""

    log: np.ndarray = field(default_factory=lambda: np.zeros(0))
    stamp: np.ndarray = field(default_factory=lambda: np.zeros(0))
    values: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))

    def __len__(self) -> int:
        return len(self.log)


@dataclass
class MissionData:
    """Everything the report needs, in SI units, times in s from the mission start."""

    bag: Path
    odom: Series  # x, y, vx, vy, vz
    pose: Series  # x, y
    goal: Series  # x, y of every goal (glory_common.mission_goals: any source)
    weights: Series  # 4 positions [m]
    motor: Series  # 4 directions
    status: Series  # phase, distance_remaining, speed, goal x, goal y
    t0: float = 0.0  # log time of t = 0 [s]
    time_map: tuple[np.ndarray, np.ndarray] | None = None  # (log, stamp) pairs
    goals: tuple[MissionGoal, ...] = ()  # the goals of ``goal``, one for one
    robot: str = ''  # the arena robot whose topics these are ('' = a one-robot bag)

    def t(self, s: Series) -> np.ndarray:
        """Mission time [s] of a series' samples.

        A series whose header stamps are on the track's clock uses them; the others (e.g. a
        goal stamped with the wall clock by another machine) are placed by their log time,
        mapped onto that clock.
        """
        if self.time_map is None:
            return s.log - self.t0
        t0 = self._map(np.array([self.t0]))[0]
        if _same_clock(s.stamp, self.time_map[1]):
            return s.stamp - t0
        return self._map(s.log) - t0

    def t_of_log(self, log_ns: int) -> float:
        """Mission time [s] of a bag (log) time [ns] (an event without a stamp)."""
        return float(self.t(Series(np.array([log_ns * 1e-9]), np.array([np.nan])))[0])

    def _map(self, log_times: np.ndarray) -> np.ndarray:
        log, stamp = self.time_map
        ts = np.interp(log_times, log, stamp)
        before, after = log_times < log[0], log_times > log[-1]
        ts[before] = stamp[0] - (log[0] - log_times[before])
        ts[after] = stamp[-1] + (log_times[after] - log[-1])
        return ts


def _same_clock(stamps: np.ndarray, ref: np.ndarray, margin: float = 30.0) -> bool:
    if not len(stamps) or not np.all(np.isfinite(stamps)) or np.any(stamps <= 0):
        return False
    return bool(stamps.min() >= ref.min() - margin and stamps.max() <= ref.max() + margin)
