"""Synthetic missions of a hidden robot, written as mission bags (for tests and benchmarks).

`record_mission` runs glory_sim's model with the hidden parameters (`FitParams`, missed steps
drawn by the model's seeded generator, a constant floor slope, camera latency) in closed
loop with a controller, and writes what the graph records: ``/glory/motor_cmd`` (stamped
with the step's time), ``/glory/weights`` after every step (step counts), ``/glory/pose``
at the camera rate (true centre + Gaussian noise, stamped capture time + latency, delivered
to the controller at that stamp), and optionally ``/goal_pose`` and ``/glory/planner/status``.

A controller has ``on_pose(stamp, x, y, t)`` (t: delivery time) and ``command(t) -> 4
ints``; `OpenLoop` replays a fixed command array (the excitation). The closed-loop planner
controller lives with the benchmark (glory_sim may not import glory_planner).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from glory_sim.model import RobotParams

from .bagio import APPLIED, MOTOR, POSE, WEIGHTS, BagWriter
from .replay import FitParams, make_model


class OpenLoop:
    """Controller that sends a fixed command array (one row per step)."""

    def __init__(self, commands: np.ndarray, dt: float = 0.01) -> None:
        self.commands = np.asarray(commands, dtype=int)
        self.dt = dt

    def on_pose(self, stamp: float, x: float, y: float, t: float) -> None:
        pass

    def command(self, t: float) -> tuple[int, int, int, int]:
        k = int(round(t / self.dt))
        if 0 <= k < len(self.commands):
            return tuple(int(v) for v in self.commands[k])  # type: ignore[return-value]
        return (0, 0, 0, 0)


@dataclass
class SynthResult:
    """Ground truth of a synthetic mission: true path on the step grid (t, xy)."""

    path: Path
    t: np.ndarray
    xy: np.ndarray
    missed: int
    refused: int


def record_mission(
    out: str | Path,
    robot: RobotParams,
    truth: FitParams,
    controller,
    duration: float,
    *,
    quat0,
    steps0=None,
    position=(0.0, 0.0),
    seed: int = 0,
    pos_noise: float = 0.002,
    camera_rate: float = 30.0,
    dt: float = 0.01,
    t_start: float = 100.0,
    level: str = 'static',
    goal: tuple[float, float] | None = None,
    strategy: str = '',
    with_weights: bool = True,
    events: tuple = (),
    namespace: str = '',
    radio: bool = False,
) -> SynthResult:
    """Simulate the hidden robot `truth` under `controller` and write the bag `out`.

    t_start: clock time of step 0 (stamps are on this simulated clock). events: (t, 'goal',
    x, y) entries that publish a new goal (to make a goal change mid-way). namespace: a robot
    namespace prefixed to every Glory topic ('/robot1'). radio: a sim-radio recording: what the
    robot executed on /glory/mcu/applied, and on /glory/motor_cmd a planner whose commands did
    not all arrive (every fifth dropped: the fit must replay the applied ones).
    """
    model = make_model(
        robot,
        truth,
        position=position,
        quat=quat0,
        level=level,
        dt=dt,
        seed=seed,
        steps=steps0 if steps0 is not None else _mid(robot),
        missed=True,
    )
    w = BagWriter(out)
    weights_topic = namespace + WEIGHTS
    camera = _TrackedCamera(
        w, namespace + POSE, t_start, truth.camera_latency, pos_noise, 1.0 / camera_rate, seed
    )
    n = int(round(duration / dt))
    ts = [0.0]
    xy = [model.position]
    missed = 0
    pending_events = sorted(events)
    if goal is not None:
        w.pose('/goal_pose', t_start, goal[0], goal[1], 0.0, (1.0, 0.0, 0.0, 0.0))
    try:
        for k in range(n):
            t = k * dt
            while pending_events and pending_events[0][0] <= t + 1e-9:
                ev = pending_events.pop(0)
                w.pose('/goal_pose', t_start + t, ev[2], ev[3], 0.0, (1.0, 0.0, 0.0, 0.0))
            camera.capture(t, model.position, robot.shell_radius)
            camera.deliver(t, controller)
            c = controller.command(t)
            _write_command(w, namespace, t_start + t, k, c, radio)
            if with_weights and k == 0:  # the state before the first step, then after each
                w.weights(t_start, model.weight_positions, model.steps, weights_topic)
            if any(c):
                res = model.apply_command(c)
                missed += sum(res.missed)
            model.step()
            if with_weights:
                w.weights(t_start + t + dt, model.weight_positions, model.steps, weights_topic)
            if strategy and k % 10 == 0:
                w.status(t_start + t, 2, goal or (0.0, 0.0), strategy)
            ts.append(t + dt)
            xy.append(model.position)
    finally:
        w.close()
    return SynthResult(Path(out), np.array(ts) + t_start, np.array(xy), missed, model.refused)


def _write_command(
    w: BagWriter, namespace: str, stamp: float, k: int, c: tuple, radio: bool
) -> None:
    """Step k's command at `stamp` (s): on /glory/motor_cmd, or for a sim-radio recording
    on /glory/mcu/applied (what the robot executed) with every fifth lost on the way."""
    if radio:
        w.motor(namespace + APPLIED, stamp, k, c)
        w.motor(namespace + MOTOR, stamp, k, (0, 0, 0, 0) if k % 5 == 4 else c)
    else:
        w.motor(namespace + MOTOR, stamp, k, c)


class _TrackedCamera:
    """The tracker of a synthetic mission: a noisy fix of the centre every `frame_dt` s,
    written to `topic` stamped capture + `latency` (s) and handed to the controller once its
    stamp has passed (`pos_noise` m per axis; seeded)."""

    def __init__(
        self,
        w: BagWriter,
        topic: str,
        t_start: float,
        latency: float,
        pos_noise: float,
        frame_dt: float,
        seed: int,
    ) -> None:
        self.w, self.topic, self.t_start = w, topic, t_start
        self.latency, self.pos_noise, self.frame_dt = latency, pos_noise, frame_dt
        self.rng = np.random.default_rng(seed + 7)
        self.next_frame = 0.0
        self.queue: list[tuple[float, float, float]] = []

    def capture(self, t: float, position: tuple[float, float], radius: float) -> None:
        """A frame at step time `t` (s) when one is due: the fix written and queued."""
        if t < self.next_frame - 1e-9:
            return
        x, y = position
        stamp = t + self.latency
        zx, zy = x + self.rng.normal(0.0, self.pos_noise), y + self.rng.normal(0.0, self.pos_noise)
        self.queue.append((stamp, zx, zy))
        self.w.pose(self.topic, self.t_start + stamp, zx, zy, radius, (1.0, 0.0, 0.0, 0.0))
        self.next_frame += self.frame_dt

    def deliver(self, t: float, controller) -> None:
        """The fixes whose stamp has passed by `t` (s), to `controller.on_pose`."""
        while self.queue and self.queue[0][0] <= t + 1e-9:
            stamp, zx, zy = self.queue.pop(0)
            controller.on_pose(stamp, zx, zy, t)


def _mid(robot: RobotParams) -> tuple[int, int, int, int]:
    s = round(0.5 * (robot.travel_min + robot.travel_max) / robot.step_length)
    return (s, s, s, s)


def hidden_robot(seed: int, robot: RobotParams, camera_rate: float = 30.0) -> FitParams:
    """A seeded hidden robot in the issue's ranges: COM offset up to 4 mm in any direction,
    rolling resistance x0.6..1.6, spin damping x0.5..2, missed steps 0..2 %, floor slope up to
    0.5 deg in any direction, camera latency 0..2 frames."""
    rng = np.random.default_rng(10_000 + seed)
    u = rng.normal(size=3)
    u /= np.linalg.norm(u)
    com = u * 0.004 * rng.uniform(0.3, 1.0)
    slope = np.radians(rng.uniform(0.0, 0.5))
    az = rng.uniform(0.0, 2.0 * np.pi)
    return FitParams(
        com_offset=tuple(float(c) for c in com),  # type: ignore[arg-type]
        rolling_resistance=robot.rolling_resistance * float(rng.uniform(0.6, 1.6)),
        spin_damping=robot.spin_damping * float(np.exp(rng.uniform(np.log(0.5), np.log(2.0)))),
        missed_step_prob=float(rng.uniform(0.0, 0.02)),
        camera_latency=float(rng.integers(0, 3)) / camera_rate,
        floor_slope=(float(np.tan(slope) * np.cos(az)), float(np.tan(slope) * np.sin(az))),
    )
