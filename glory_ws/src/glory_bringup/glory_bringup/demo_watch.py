"""The demo's missions followed live: the goal until REACHED (exp62), the free roll (exp61).

:class:`GoalFollower` is the rule (no rclpy): from each planner status and the mission clock's
start it says whether the Sec. 6.2 mission goes on, was REACHED (then 1.5 s of simulated
time are still recorded, the settled ball), was rejected, or ran out of simulated or wall
time. :func:`watch_goal` and :func:`watch_free` poll the demo's
:class:`~glory_bringup.mission_clock.Watcher` and the graph, print the live lines and
return the mission's figures.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
import sys
import threading
import time
from typing import Any

from .mission_clock import Watcher, stamp_s
from .planner_phase import PlannerPhase, phase_name
from .process_group import ProcessGroup

SETTLE_SIM_S = 1.5  # simulated seconds recorded after REACHED (the settled ball)
SETTLE_WALL_S = 10.0  # ... or at most this long on the wall clock
EXP61_START = (0.0, 0.0)  # the simulator's initial_position [m]
SETTLED_SPEED = 0.005  # exp61: settled below this speed [m/s] over the last simulated second


def wait_until(pred: Any, timeout: float, interrupted: threading.Event) -> bool:
    """Poll ``pred`` every 50 ms until it holds, ``timeout`` s pass or ``interrupted`` is set;
    its last value (the demo's waits for a process or a topic)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and not interrupted.is_set():
        if pred():
            return True
        time.sleep(0.05)
    return bool(pred())


def progress(text: str, final: bool = False) -> None:
    """A live line: rewritten in place on a terminal, one line each otherwise."""
    if sys.stdout.isatty():
        print('\r' + text.ljust(100), end='\n' if final else '', flush=True)
    else:
        print(text, flush=True)


def _live_period() -> float:
    return 0.25 if sys.stdout.isatty() else 1.0


@dataclass(frozen=True)
class FollowStep:
    """What one look at the planner says: ``done``, ``failure`` (the result's text) and the
    line to print for it, ``reached`` (REACHED was seen just now)."""

    done: bool = False
    failure: str | None = None
    say: str = ''
    reached: bool = False


class GoalFollower:
    """When the demo's goal mission ends (``timeout`` simulated s after the clock's start,
    ``wall_timeout`` s of wall time), from the planner's statuses."""

    def __init__(self, timeout: float, wall_timeout: float, t0_wall: float) -> None:
        self.timeout = timeout
        self.wall_timeout = wall_timeout
        self.t0_wall = t0_wall
        self.reached_wall: float | None = None  # wall time REACHED was first seen
        self.reached_stamp: float | None = None  # its status's stamp [s, simulated]

    @staticmethod
    def sim_time(status: Any, start: float | None) -> float:
        """Simulated seconds since the mission clock's ``start`` (0 before it)."""
        return stamp_s(status) - start if status is not None and start is not None else 0.0

    def step(self, status: Any, start: float | None, now_wall: float) -> FollowStep:
        """The mission after ``status`` (None: none yet) at wall time ``now_wall``."""
        if status is not None and status.phase == PlannerPhase.REJECTED and start is None:
            return FollowStep(
                True, f'rejected: {status.text}', f'demo: goal rejected: {status.text}'
            )
        reached = False
        if (
            status is not None
            and start is not None
            and status.phase == PlannerPhase.REACHED
            and self.reached_wall is None
        ):
            self.reached_wall, self.reached_stamp = now_wall, stamp_s(status)
            reached = True
        if self.reached_wall is not None and (
            stamp_s(status) - self.reached_stamp >= SETTLE_SIM_S
            or now_wall - self.reached_wall >= SETTLE_WALL_S
        ):
            return FollowStep(done=True, reached=reached)
        sim_t = self.sim_time(status, start)
        if sim_t > self.timeout or now_wall - self.t0_wall > self.wall_timeout:
            what = (
                f'{self.timeout:g} s simulated'
                if sim_t > self.timeout
                else f'{self.wall_timeout:g} s wall'
            )
            failure, say = f'timeout {what}', f'demo: goal not reached within {what}'
            return FollowStep(True, failure, say, reached)
        return FollowStep(reached=reached)


def _live_line(status: Any, sim_t: float, wall_t: float) -> str:
    return (
        f'[{sim_t:5.1f} s sim, {wall_t:5.1f} s wall] {phase_name(status.phase):<13} distance '
        f'remaining {status.distance_remaining:6.3f} m  speed {status.speed:5.3f} m/s  '
        f'cross-track {status.cross_track:+.3f} m'
    )


def watch_goal(
    watcher: Watcher,
    runner: ProcessGroup,
    goal: tuple,
    timeout: float,
    tol: float,
    interrupted: threading.Event,
    wall_timeout: float = 600.0,
) -> tuple[bool, dict]:
    """Follow the planner until REACHED (+1.5 s simulated to settle), REJECTED or timeout.

    The clock starts at the goal's acceptance (``Watcher.goal_start``); ``timeout`` is
    simulated time since then, so a slow machine in lockstep only takes longer;
    ``wall_timeout`` caps the wall time. Returns (reached within ``tol``, the figures).
    """
    follower = GoalFollower(timeout, wall_timeout, time.monotonic())
    last_print = 0.0
    said_source = False
    result: dict[str, Any] = {'goal': goal}
    while not interrupted.is_set():
        now = time.monotonic()
        st, start = watcher.status, watcher.goal_start
        if start is not None and not said_source:
            said_source = True
            progress(
                f'demo: mission clock starts at {start:.3f} s (simulated), from '
                f'{watcher.goal_start_source}',
                final=True,
            )
        sim_t, wall_t = follower.sim_time(st, start), now - follower.t0_wall
        if not runner.alive():
            progress('demo: the graph stopped', final=True)
            print(runner.tail(), file=sys.stderr)
            result['failure'] = 'graph stopped'
            break
        if st is not None and now - last_print >= _live_period():
            last_print = now
            progress(_live_line(st, sim_t, wall_t))
        step = follower.step(st, start, now)
        if step.reached:
            progress(f'[{sim_t:5.1f} s sim, {wall_t:5.1f} s wall] REACHED', final=True)
        if step.failure is not None:
            progress(step.say, final=True)
            result['failure'] = step.failure
        if step.done:
            break
        time.sleep(0.05)
    return _goal_figures(watcher, follower, goal, tol, result)


def _goal_figures(
    watcher: Watcher, follower: GoalFollower, goal: tuple, tol: float, result: dict[str, Any]
) -> tuple[bool, dict]:
    """The final error (ground truth), the mission times, and whether the goal was reached."""
    truth = watcher.truth_xy()
    if truth is not None:
        result['final_error_m'] = math.hypot(truth[0] - goal[0], truth[1] - goal[1])
        result['final_position_m'] = truth
    if watcher.status is not None:
        result['tracked_distance_remaining_m'] = watcher.status.distance_remaining
    start = watcher.goal_start
    if start is not None:
        result['clock_start'] = watcher.goal_start_source
        entered = watcher.truth_reached(tol)
        if entered is not None:
            result['mission_time_sim_s'] = entered - start
        if follower.reached_stamp is not None:
            result['planner_reached_sim_s'] = follower.reached_stamp - start
    if follower.reached_wall is not None:
        result['mission_time_wall_s'] = follower.reached_wall - follower.t0_wall
    err = result.get('final_error_m', result.get('tracked_distance_remaining_m', math.inf))
    ok = follower.reached_wall is not None and err < tol
    result['reached'] = ok
    result['tolerance_m'] = tol
    return ok, result


def watch_free(
    watcher: Watcher, runner: ProcessGroup, duration: float, interrupted: threading.Event
) -> tuple[bool, dict]:
    """Watch ``duration`` s of SIMULATED time (odometry stamps); wall cap 4x + 30 s."""
    t0 = time.monotonic()
    wall_cap = 4 * duration + 30.0
    speeds: list[tuple[float, float]] = []  # (sim time, speed)
    last_print = 0.0
    sim_t = 0.0
    while not interrupted.is_set() and time.monotonic() - t0 < wall_cap:
        if not runner.alive():
            print(runner.tail(), file=sys.stderr)
            return False, {'failure': 'graph stopped'}
        now = time.monotonic()
        odom = watcher.odom
        if odom is not None and watcher.odom_first is not None:
            sim_t = stamp_s(odom) - stamp_s(watcher.odom_first)
            speeds.append((sim_t, watcher.truth_speed()))
            if sim_t >= duration:
                break
            if now - last_print >= _live_period():
                last_print = now
                b = odom.pose.pose.position
                dist = math.hypot(b.x - EXP61_START[0], b.y - EXP61_START[1])
                progress(
                    f'[{sim_t:6.1f} s simulated] distance from start {dist:.3f} m  '
                    f'speed {watcher.truth_speed():.3f} m/s'
                )
        time.sleep(0.05)
    progress('', final=True)
    if watcher.odom_first is None or watcher.odom is None:
        return False, {'failure': 'no ground truth odometry'}
    b = watcher.odom.pose.pose.position
    travelled = math.hypot(b.x - EXP61_START[0], b.y - EXP61_START[1])
    recent = [v for t, v in speeds if t > sim_t - 1.0]
    settled = bool(recent) and max(recent) < SETTLED_SPEED
    result = {
        'distance_from_start_m': travelled,
        'final_position_m': (b.x, b.y),
        'settled': settled,
        'final_speed_mps': watcher.truth_speed(),
        'simulated_s': sim_t,
    }
    if sim_t < duration:
        result['failure'] = f'only {sim_t:.1f} s simulated within {wall_cap:g} s'
    return settled and travelled > 0.05, result
