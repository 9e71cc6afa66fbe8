"""The paper's error sources as the model takes them (Sec. 6, (i)-(ii)), all seeded:
`Disturbances` (COM offset, floor field and slope, missed steps; validated at construction)
and `FloorField`, the floor's height field that tilts the local gravity. No ROS."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
import math
import random

from glory_common.rotations import Vec3

from .params import RobotParamError


@dataclass(frozen=True)
class Disturbances:
    """The paper's error sources (Sec. 6, (i)-(ii)), all seeded; nothing else is hidden.

    com_offset: static centre-of-mass offset, body frame, m.
    floor_max_slope: bound of the floor slope magnitude, rad (0: flat floor). The floor is a
        smooth height field h(x, y), a sum of `floor_components` sinusoids of wavelengths in
        [0.5, 1.5] * floor_wavelength m with seeded directions and phases; it tilts the local
        gravity direction to (-h_x, -h_y, -1) / norm (the contact stays on z = 0).
    floor_slope: a constant floor gradient (dh/dx, dh/dy), dimensionless (= the slope angle in
        rad for small slopes), added to the field: a tilted floor (what `mission.py fit`
        fits); its magnitude must stay below 0.3.
    missed_step_prob: probability that an accepted motor step is not executed (0..1).
    """

    com_offset: Vec3 = (0.0, 0.0, 0.0)
    floor_max_slope: float = 0.0
    floor_wavelength: float = 1.0
    floor_components: int = 4
    missed_step_prob: float = 0.0
    floor_slope: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        if len(self.com_offset) != 3 or not all(math.isfinite(c) for c in self.com_offset):
            raise RobotParamError(f'disturbance com_offset = {self.com_offset!r}: need 3 finite m')
        if not (math.isfinite(self.floor_max_slope) and 0.0 <= self.floor_max_slope < 0.3):
            raise RobotParamError(
                f'disturbance floor_max_slope = {self.floor_max_slope!r}: need 0 <= slope < 0.3'
            )
        if not (math.isfinite(self.floor_wavelength) and self.floor_wavelength > 0.0):
            raise RobotParamError(
                f'disturbance floor_wavelength = {self.floor_wavelength!r}: need > 0 m'
            )
        if not (isinstance(self.floor_components, int) and self.floor_components >= 1):
            raise RobotParamError(
                f'disturbance floor_components = {self.floor_components!r}: need an int >= 1'
            )
        fs = self.floor_slope
        if not (len(fs) == 2 and all(math.isfinite(c) for c in fs) and math.hypot(*fs) < 0.3):
            raise RobotParamError(
                f'disturbance floor_slope = {fs!r}: need 2 finite gradients (dh/dx, dh/dy) '
                'of magnitude < 0.3'
            )
        p = self.missed_step_prob
        if not (isinstance(p, (int, float)) and math.isfinite(p) and 0.0 <= p <= 1.0):
            raise RobotParamError(f'disturbance missed_step_prob = {p!r}: need 0 <= p <= 1')


class FloorField:
    """Floor height field h(x, y) (m): a constant gradient (dh/dx, dh/dy) plus smooth
    sinusoids with slopes bounded by `max_slope` (rad)."""

    def __init__(
        self,
        max_slope: float,
        wavelength: float,
        components: int,
        seed: int | None,
        gradient: Sequence[float] = (0.0, 0.0),
    ):
        rng = random.Random(None if seed is None else (int(seed) * 7919 + 17))
        self.waves = []
        self.gradient = (float(gradient[0]), float(gradient[1]))
        if max_slope <= 0.0:
            return
        for _ in range(components):
            lam = wavelength * rng.uniform(0.5, 1.5)
            k = 2.0 * math.pi / lam
            ang = rng.uniform(0.0, 2.0 * math.pi)
            amp = max_slope / components / k  # slope amplitude of each = max_slope/components
            self.waves.append((amp, k * math.cos(ang), k * math.sin(ang), rng.uniform(0, 6.3)))

    def height(self, x: float, y: float) -> float:
        """Floor height h(x, y), m."""
        plane = self.gradient[0] * x + self.gradient[1] * y
        return plane + sum(a * math.sin(kx * x + ky * y + p) for a, kx, ky, p in self.waves)

    def slope(self, x: float, y: float) -> tuple[float, float]:
        """Gradient (dh/dx, dh/dy), dimensionless."""
        hx, hy = self.gradient
        for a, kx, ky, p in self.waves:
            c = a * math.cos(kx * x + ky * y + p)
            hx += c * kx
            hy += c * ky
        return hx, hy
