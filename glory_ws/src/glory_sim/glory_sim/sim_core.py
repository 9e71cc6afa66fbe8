"""ROS-free core of the simulator node: the model, the camera renderer and their timing.

`SimConfig` (frozen) carries every option; `SimCore` advances the model one step at a time,
decides when a camera frame or a state message is due, and renders frames. `NEXT_FRAME`: the
options a running simulator takes from its next frame on (`SimCore.reconfigure`).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields, replace
import math
from typing import Any

from glory_common.params import ParamError, config_kwargs, setting, validate_fields
from glory_common.rotations import (
    quat_wxyz_normalize,
    quat_wxyz_rotate_inverse,
    quat_wxyz_to_matrix,
)
import numpy as np

from glory_sim.model import (
    LEVELS,
    CommandResult,
    Disturbances,
    Model,
    State,
    load_params,
    preset_quaternion,
)

#: The options a running simulator takes at its next frame (the node's dynamic rows), and why
#: that is safe: the camera's noise and blur are applied to each rendered frame, no state
#: depends on them. Everything else builds the model, the camera or the timing at start.
NEXT_FRAME: dict[str, str] = {
    'image_noise': 'applied to each rendered frame',
    'image_blur': 'applied to each rendered frame',
}


@dataclass(frozen=True)
class SimConfig:
    """Options of the simulator (units: m, s, rad, Hz); each field is a node parameter row.

    The ranges are enforced here (``validate_fields``), so a bad value is refused by every
    user of the core, not only by the node: a ``ParamError`` naming the field, the value and
    the allowed range.
    """

    robot_file: str = setting('', 'robot parameters YAML ("" = glory_sim config/robot.yaml)')
    scenario_file: str = setting('', 'scenario YAML for the initial state and disturbances')
    camera_file: str = setting('', 'camera calibration YAML ("" = glory_vision default)')
    ball_file: str = setting('', 'ball appearance YAML ("" = glory_vision default)')
    model_level: str = setting(
        'static', 'dynamic model: static (Eq. 2) or complete (Eq. 1)', choices=LEVELS
    )
    dt: float = setting(
        0.01, 'integration and stepper step period', unit='s', min=0.0, min_open=True, max=0.1
    )
    camera_rate: float = setting(
        30.0, 'camera frame rate; 0 disables images', unit='Hz', min=0.0, max=240.0
    )
    lockstep: bool = setting(False, 'advance as fast as the consumers allow (sim is the clock)')
    consumer_timeout: float = setting(
        2.0,
        'lockstep: longest wait for a command or a tracker status',
        unit='s',
        min=0.0,
        min_open=True,
        max=3600.0,
    )
    real_time_factor: float = setting(
        1.0, 'real-time mode speed-up', min=0.0, min_open=True, max=1000.0
    )
    initial_position: tuple[float, float] = setting(
        (0.0, 0.0), 'initial centre x, y', unit='m', lengths=(2,), min=-1000.0, max=1000.0
    )
    initial_orientation: str = setting(
        'paper_6_1', 'preset name (paper_6_1, identity, spoke1_down) or "w x y z" quaternion'
    )
    initial_weights: tuple[float, float, float, float] = setting(
        (0.0, 0.0, 0.0, 0.0),
        'initial weight positions from the centre; all 0 = every weight mid-travel',
        unit='m',
        lengths=(4,),
        min=0.0,
        max=1.0,
    )
    seed: int = setting(0, 'seed of disturbances and image noise', min=0)
    com_offset: tuple[float, float, float] = setting(
        (0.0, 0.0, 0.0),
        'static centre-of-mass offset, body frame',
        unit='m',
        lengths=(3,),
        min=-0.2,
        max=0.2,
    )
    floor_max_slope: float = setting(
        0.0, 'largest floor slope', unit='rad', min=0.0, max=0.3, max_open=True
    )
    floor_slope: tuple[float, float] = setting(
        (0.0, 0.0),
        'constant floor gradient (dh/dx, dh/dy) added to the floor field (mission.py fit)',
        lengths=(2,),
        min=-0.2,
        max=0.2,
    )
    missed_step_prob: float = setting(
        0.0, 'probability that an accepted motor step is not executed', min=0.0, max=1.0
    )
    camera_latency: float = setting(
        0.0,
        'a frame captured at t is published at t + this, stamped t + this (a camera stamped '
        'on arrival; 0 = stamped at capture)',
        unit='s',
        min=0.0,
        max=0.5,
    )
    image_noise: float = setting(0.0, 'camera noise std', unit='grey levels', min=0.0, max=255.0)
    image_blur: int = setting(0, 'camera blur kernel (odd), 0 = none', unit='px', min=0, max=99)
    duration: float = setting(0.0, 'stop after this simulated time; 0 = never', unit='s', min=0.0)
    weights_rate: float = setting(
        100.0, 'odometry and weight publish rate', unit='Hz', min=0.0, min_open=True, max=1000.0
    )
    command_queue: int = setting(
        100, 'commands held for later steps; the oldest is dropped (and counted) beyond', min=1
    )
    command_max_age: float = setting(
        0.05,
        'a queued command stamped this long before the step about to run is stale: dropped '
        'and counted (0 stamps are never stale)',
        unit='s',
        min=0.0,
        min_open=True,
        max=10.0,
    )
    startup_delay: float = setting(
        0.5,
        'lockstep: pause for readers to match before the first frame',
        unit='s',
        min=0.0,
        max=60.0,
    )
    expect_tracker: bool = setting(
        False, 'lockstep: wait for a tracker (image reader + status writer) before stepping'
    )
    expect_planner: bool = setting(
        False, 'lockstep: wait for a motor command publisher before stepping'
    )
    startup_timeout: float = setting(
        60.0,
        'lockstep: longest wait for the expected consumers',
        unit='s',
        min=0.0,
        min_open=True,
        max=3600.0,
    )
    watchdog_timeout: float = setting(
        0.3,
        'no command for this long after commands: run the stored stop sequence, then hold '
        "(the microcontroller's watchdog; only with a stop_sequence_topic)",
        unit='s',
        min=0.0,
        min_open=True,
        max=10.0,
    )
    stop_max_age: float = setting(
        1.0,
        'run the stop sequence only if received at most this long (+ watchdog_timeout) before',
        unit='s',
        min=0.0,
        min_open=True,
        max=10.0,
    )

    def __post_init__(self) -> None:
        validate_fields(self)
        self.quaternion()  # a bad initial_orientation is refused here too

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> SimConfig:
        """Build from node parameters (other keys ignored); raises ParamError naming a value."""
        return cls(**config_kwargs(cls, values))

    def quaternion(self) -> tuple[float, float, float, float]:
        """Initial orientation (w, x, y, z) from a preset name or four numbers."""
        text = self.initial_orientation.strip()
        try:
            return preset_quaternion(text)
        except (KeyError, ValueError):
            pass
        try:
            values = [float(v) for v in text.replace(',', ' ').split()]
        except ValueError:
            values = []
        if len(values) != 4 or not all(math.isfinite(v) for v in values) or not any(values):
            raise ParamError(
                f'parameter initial_orientation = {text!r}: give a preset name '
                f'(paper_6_1, identity) or a quaternion "w x y z"'
            )
        return quat_wxyz_normalize(values)


class SimCore:
    """The simulated robot and camera, advanced one step at a time."""

    def __init__(self, config: SimConfig) -> None:
        self.config = config
        self.model = self._make_model(config)
        self.radius = self.model.params.shell_radius
        self.step_index = 0
        self._next_frame = 0.0
        self._next_state = 0.0
        self._renderer = None
        # frames rendered at capture, waiting camera_latency s to be published (at most
        # camera_latency * camera_rate + 1 of them)
        self._captured: deque[tuple[np.ndarray, float]] = deque()
        self.camera_info: dict[str, Any] = {}
        if config.camera_rate > 0:
            self._renderer, self.camera_info = _make_renderer(config)

    @staticmethod
    def _make_model(config: SimConfig) -> Model:
        if config.scenario_file:
            from glory_sim.scenario import load_scenario

            return load_scenario(config.scenario_file).make_model()
        params = load_params(config.robot_file or None)
        weights = None
        if any(config.initial_weights):
            weights = config.initial_weights
        disturbances = Disturbances(
            com_offset=config.com_offset,
            floor_max_slope=config.floor_max_slope,
            missed_step_prob=config.missed_step_prob,
            floor_slope=config.floor_slope,
        )
        return Model(
            params,
            level=config.model_level,
            position=config.initial_position,
            quat=config.quaternion(),
            weight_positions=weights,
            disturbances=disturbances,
            seed=config.seed,
            dt=config.dt,
        )

    def reconfigure(self, config: SimConfig) -> None:
        """Take ``config`` from the next frame on; only `NEXT_FRAME` options may differ
        (ParamError naming the others, or a blur the renderer refuses; nothing changes)."""
        fixed = [
            f.name
            for f in fields(SimConfig)
            if getattr(self.config, f.name) != getattr(config, f.name) and f.name not in NEXT_FRAME
        ]
        if fixed:
            raise ParamError(f'simulator: {", ".join(fixed)} cannot change while it runs')
        if self._renderer is not None:
            try:
                options = replace(
                    self._renderer.options,
                    noise_std=config.image_noise,
                    blur_ksize=config.image_blur,
                )
            except ValueError as exc:
                raise ParamError(f"parameter 'image_blur': {exc}") from None
            self._renderer.options = options
        self.config = config

    @property
    def t(self) -> float:
        """Simulated time [s]."""
        return self.step_index * self.config.dt

    def apply(self, direction: Sequence[int]) -> CommandResult:
        """Queue one motor status for the next step (refused ones are never applied)."""
        return self.model.apply_command([int(v) for v in direction])

    def step(self) -> State:
        state = self.model.step(self.config.dt)
        self.step_index += 1
        return state

    def snapshot(self) -> State:
        s = self.model.state
        return State(self.t, s.position, s.quat, s.omega, s.steps, s.weight_positions)

    def body_twist(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """Linear velocity of the centre and angular velocity, in the body frame."""
        q = self.model.quat
        return tuple(quat_wxyz_rotate_inverse(q, self.model.velocity)), tuple(
            self.model.omega_body
        )

    def frame_due(self) -> bool:
        """A frame is to be published now (`render_frame`): the one captured camera_latency s
        ago. Renders the capture when its time has come (call once per step, before it)."""
        if self._renderer is None:
            return False
        if self.t >= self._next_frame - 1e-9:
            while self._next_frame <= self.t + 1e-9:
                self._next_frame += 1.0 / self.config.camera_rate
            x, y = self.model.position
            center = np.array([x, y, self.radius])
            rotation = quat_wxyz_to_matrix(self.model.quat)
            self._captured.append((self._renderer.render(center, rotation), self.t))
        latency = self.config.camera_latency
        return bool(self._captured) and self._captured[0][1] + latency <= self.t + 1e-9

    def state_due(self) -> bool:
        if self.t >= self._next_state - 1e-9:
            self._next_state += 1.0 / self.config.weights_rate
            return True
        return False

    def render_frame(self) -> tuple[np.ndarray | None, float]:
        """The oldest captured frame and its stamp: capture time + camera_latency, s (a camera
        stamped on arrival); (None, t) when no frame is waiting."""
        if not self._captured:
            return None, self.t
        frame, t_capture = self._captured.popleft()
        return frame, t_capture + self.config.camera_latency


def _make_renderer(config: SimConfig):
    from glory_vision.ball import load_ball

    ball = load_ball(config.ball_file or None)
    return make_renderer(
        config.camera_file, ball, config.image_noise, config.image_blur, config.seed
    )


def make_renderer(
    camera_file: str, ball: Any, noise_std: float, blur_ksize: int, seed: int
) -> tuple[Any, dict[str, Any]]:
    """The simulated camera: an `OverheadRenderer` of the calibration ``camera_file`` ('' =
    glory_vision's) drawing ``ball`` (a BallAppearance) with Gaussian noise ``noise_std``
    (grey levels), blur ``blur_ksize`` (px) and ``seed``; and its CameraInfo fields."""
    from glory_vision.camera import load_camera

    from glory_sim.render import OverheadRenderer, RenderOptions

    camera = load_camera(camera_file or None)
    options = RenderOptions(noise_std=noise_std, blur_ksize=blur_ksize, seed=seed)
    return OverheadRenderer(camera, ball, options), camera.camera_info_fields()
