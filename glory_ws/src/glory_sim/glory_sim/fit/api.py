"""Bag-level entry points of the fit: check a mission, fit it, predict it (no rclpy).

`load_plan(bag, robot, options)` reads and checks a bag and returns its `ReplayPlan`;
`FitInputError` says why a bag is unusable: no commands, no poses, too short, a goal change
mid-way, a bag of the paper strategy (each refusal names what to do instead).
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

from glory_sim.model import RobotParams

from .bagio import FitInputError, MissionRecord, read_mission
from .replay import ReplayPlan

MIN_DURATION_S = 8.0
MIN_POSES = 60
MIN_TRAVEL_M = 0.05
#: planner strategies that drive open loop (the names on PlannerStatus.strategy); glory_sim
#: sits below the planner, so this is a copy of glory_planner's registry.OPEN_LOOP, tested
#: equal there (glory_planner/test/test_registry.py)
OPEN_LOOP_STRATEGIES = frozenset({'paper'})


@dataclass(frozen=True)
class LoadOptions:
    """How a bag is put on the step grid and which bags are accepted."""

    dt: float = 0.01
    initial_orientation: str = 'paper_6_1'
    until: float | None = None  # s after the first pose: fit only up to here
    allow_goal_change: bool = False
    allow_paper: bool = False
    min_duration: float = MIN_DURATION_S
    robot: str = ''  # an arena bag: this robot's topics (robot2: /robot2/glory/pose, ...)


def check_record(rec: MissionRecord, opt: LoadOptions) -> list[str]:
    """Raise FitInputError for an unusable mission; return warnings for a usable one."""
    warnings: list[str] = []
    t_first = float(rec.pose_t[0])
    end = rec.pose_t[-1] if opt.until is None else min(rec.pose_t[-1], t_first + opt.until)
    duration = float(end - t_first)
    n_poses = int(np.sum(rec.pose_t <= end + 1e-9))
    if duration < opt.min_duration or n_poses < MIN_POSES:
        raise FitInputError(
            f'{rec.path}: the track is {duration:.1f} s long with {n_poses} poses: too short '
            f'to identify anything (need >= {opt.min_duration:g} s and >= {MIN_POSES} poses); '
            'record a longer mission, e.g. `mission.py excite` (60 s)'
        )
    sel = rec.pose_t <= end + 1e-9
    travel = float(np.max(np.hypot(*(rec.pose_xy[sel] - rec.pose_xy[0]).T)))
    if travel < MIN_TRAVEL_M:
        raise FitInputError(
            f'{rec.path}: the ball moved at most {travel * 100:.1f} cm from its start: nothing '
            'to identify; record a mission that rolls (e.g. `mission.py excite`)'
        )
    in_cmd = (rec.cmd_t >= t_first - 1.0) & (rec.cmd_t <= end)
    if not np.any(rec.cmd[in_cmd]):
        raise FitInputError(
            f'{rec.path}: {int(in_cmd.sum())} motor commands during the track, none moves a '
            'motor: the fit replays the commands (record /glory/motor_cmd while the robot moves)'
        )
    if rec.strategies & OPEN_LOOP_STRATEGIES and not opt.allow_paper:
        raise FitInputError(
            f'{rec.path}: recorded with the paper strategy (open loop, Sec. 5): one push along '
            'one line with the weights held, so the COM offset along the line, the slope across '
            'it and the rolling resistance are confounded and the track is not the planner '
            "state the fit's initial state assumes; record `mission.py excite` or a closed_loop "
            'mission, or pass --allow-paper to fit it anyway'
        )
    goals = [(t, x, y) for t, x, y in rec.goals if t < end - 1e-6]
    changes = [
        g
        for a, g in zip(goals, goals[1:], strict=False)
        if math.hypot(g[1] - a[1], g[2] - a[2]) > 1e-3 and g[0] > t_first
    ]
    if changes and not opt.allow_goal_change:
        t, x, y = changes[0]
        cut = math.floor(max(t - t_first, 0.0) * 10) / 10
        raise FitInputError(
            f'{rec.path}: the goal changed mid-way, at t = {t - t_first:.1f} s to ({x:g}, {y:g}) '
            'm: the planner was pre-empted, the mission is two missions; fit the first with '
            f'--until {cut:.1f}, or pass --allow-goal-change to fit the whole '
            'track (the replay does not depend on goals)'
        )
    if changes:
        warnings.append(f'{len(changes)} goal change(s) in the fitted span')
    if not rec.has_weights:
        warnings.append('no /glory/weights: weights replayed from the commands from mid travel')
    if rec.cmd_source.endswith('applied'):
        warnings.append('commands from /glory/mcu/applied (what the microcontroller executed)')
    return warnings


def load_plan(
    bag: str, robot: RobotParams, opt: LoadOptions | None = None
) -> tuple[ReplayPlan, list[str], MissionRecord]:
    """Read, check and grid a mission bag: (plan, warnings, record)."""
    opt = opt or LoadOptions()
    rec = read_mission(bag, opt.robot)
    warnings = check_record(rec, opt)
    until = None if opt.until is None else float(rec.pose_t[0]) + opt.until
    plan = ReplayPlan.from_record(
        rec, robot, dt=opt.dt, initial_orientation=opt.initial_orientation, until=until
    )
    return plan, warnings + plan.notes, rec
