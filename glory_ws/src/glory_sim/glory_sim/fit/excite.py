"""The excitation mission: 60 s of motor commands that make every fitted parameter show.

Design (docs/fit.md): after 1 s at rest (a slope or a COM offset starts the ball by itself),
eight pushes in the directions 0, 180, 90, 270, 45, 225, 135 and 315 deg of the map, each
`push_s` s long with the centre of mass shifted `shift_m` towards that direction, followed
by `coast_s` s with the weights back at their start positions (the speed decays: rolling
resistance). Opposite pushes brake and reverse the ball (speed changes: camera latency), and
the different directions turn the shell about different axes so that a body-fixed COM
offset (all 3 components) and a world-fixed floor slope separate. Spin is not commanded:
the weights cannot produce a vertical moment on a level floor, so spin damping stays
unidentifiable here, and the fit says so.

The COM shift is held in the map frame while the shell rolls: the commands are planned on
the nominal model (open loop, like the paper's strategy), each motor stepping at most once
per step period towards the least-norm weight displacement, Delta d_i = (3/4) (M / m_w) s_i .
c_body (tetrahedral spokes: S S^T = 4/3 I), with no reversal from one step to the next.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

from glory_common.rotations import quat_wxyz_rotate_inverse
import numpy as np

from glory_sim.model import SPOKES, Model, RobotParams, preset_quaternion

DIRECTIONS_DEG = (0.0, 180.0, 90.0, 270.0, 45.0, 225.0, 135.0, 315.0)


@dataclass(frozen=True)
class ExcitationConfig:
    """Shape of the excitation mission (s, m)."""

    rest_s: float = 1.0
    push_s: float = 3.0
    coast_s: float = 3.5
    shift_m: float = 0.005
    directions_deg: tuple[float, ...] = DIRECTIONS_DEG
    dt: float = 0.01

    @property
    def duration(self) -> float:
        return self.rest_s + len(self.directions_deg) * (self.push_s + self.coast_s) + 7.0


def target_shift(cfg: ExcitationConfig, t: float) -> tuple[float, float]:
    """World-frame COM shift (x, y) wanted at time t, m."""
    if t < cfg.rest_s:
        return (0.0, 0.0)
    k, r = divmod(t - cfg.rest_s, cfg.push_s + cfg.coast_s)
    k = int(k)
    if k >= len(cfg.directions_deg) or r >= cfg.push_s:
        return (0.0, 0.0)
    a = math.radians(cfg.directions_deg[k])
    return (cfg.shift_m * math.cos(a), cfg.shift_m * math.sin(a))


def excitation_commands(
    robot: RobotParams,
    cfg: ExcitationConfig | None = None,
    *,
    quat0=None,
    steps0=None,
    duration: float = 60.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Commands (N x 4 of -1, 0, 1; one per step of cfg.dt) and the nominal model's path
    (N + 1 x 2, m) for the excitation mission from orientation `quat0` (default paper_6_1)
    and step counts `steps0` (default mid travel)."""
    cfg = cfg or ExcitationConfig()
    quat0 = preset_quaternion('paper_6_1') if quat0 is None else tuple(quat0)
    model = Model(robot, quat=quat0, steps=steps0, dt=cfg.dt)
    base = np.array(model.steps, dtype=int)
    gain = 0.75 * robot.total_mass / robot.weight_mass / robot.step_length  # steps per m
    lo, hi = robot.step_min + 5, robot.step_max - 5
    n = int(round(duration / cfg.dt))
    cmds = np.zeros((n, 4), dtype=np.int8)
    path = np.zeros((n + 1, 2))
    path[0] = model.position
    last = [0, 0, 0, 0]
    for k in range(n):
        sx, sy = target_shift(cfg, k * cfg.dt)
        cb = quat_wxyz_rotate_inverse(model.quat, (sx, sy, 0.0))
        cur = model.steps
        c = [0, 0, 0, 0]
        for i, s in enumerate(SPOKES):
            want = int(round(base[i] + gain * (s[0] * cb[0] + s[1] * cb[1] + s[2] * cb[2])))
            want = min(max(want, lo), hi)
            d = int(np.sign(want - cur[i]))
            if d and d == -last[i]:
                d = 0  # no reversal in one step
            c[i] = d
        if any(c):
            model.apply_command(c)
        model.step()
        cmds[k] = c
        last = c
        path[k + 1] = model.position
    return cmds, path
