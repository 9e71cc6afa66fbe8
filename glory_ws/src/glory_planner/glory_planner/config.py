"""The planner's configuration (SI units; every range enforced at construction, no ROS)."""

from __future__ import annotations

from dataclasses import dataclass, field
import math

from glory_common.params import ParamError, set_hint, setting, validate_fields
from glory_common.rotations import quat_wxyz_normalize
from glory_sim.model import PRESETS, preset_quaternion

from .arena import Arena, ArenaError
from .closed_loop import ClosedLoopConfig
from .estimator import EstimatorConfig
from .paper import PaperConfig
from .path import PathConfig
from .registry import STRATEGIES
from .stop_sequence import StopSequenceConfig


class PlannerConfigError(ParamError):
    """A planner setting is invalid (names the setting, the value and what is allowed)."""


@dataclass(frozen=True)
class PlannerConfig:
    """Planner options (SI units); ranges enforced here. config/planner.yaml: the node's."""

    strategy: str = setting(
        'closed_loop', "'closed_loop' (default) or 'paper' (Sec. 5, open loop)", choices=STRATEGIES
    )
    step_rate: float = setting(
        100.0,
        'stepper step rate: one MotorCommand per step period',
        unit='steps/s',
        min=1.0,
        max=1000.0,
    )
    frame_id: str = setting('map', 'the only frame goals and poses may be given in')
    accept_empty_frame: bool = setting(
        True, "take a /goal_pose with an empty frame_id as being in 'map'"
    )
    arena: tuple[float, ...] = setting(
        (0.0,),
        'ball-centre area: [x_min, x_max, y_min, y_max] or a convex polygon [x0, y0, x1, y1, '
        '...] (map); [0] = the floor the camera sees minus the ball radius and arena_margin',
        unit='m',
        item='float',
    )
    arena_margin: float = setting(
        0.05, 'margin inside the camera-derived arena', unit='m', min=0.0, max=1.0
    )
    camera_calibration: str = setting(
        '', "camera YAML for the default arena; '' = glory_vision's config/camera.yaml"
    )
    moving_goal_window: float = setting(
        0.5,
        '/goal_pose messages closer than this in time form a moving goal (followed with its '
        'estimated velocity); 0 = never',
        unit='s',
        min=0.0,
        max=5.0,
    )
    pose_timeout: float = setting(
        0.15,
        'camera loss: no usable /glory/pose for this long (silent, or only fixes below '
        'min_pose_confidence), or a LOST tracker status: HOLDING, braking on dead reckoning',
        unit='s',
        min=0.0,
        min_open=True,
        max=5.0,
    )
    min_pose_confidence: float = setting(
        0.35,
        'a /glory/pose whose TrackerStatus confidence is below this is not used (a decoy: '
        'a stripeless blob is at most 0.2); only such fixes count as camera loss',
        min=0.0,
        max=1.0,
    )
    dead_reckoning_time: float = setting(
        5.0,
        'after the camera loss the closed loop brakes the ball to rest and rebalances the '
        'weights on its own prediction for this long, then freezes them',
        unit='s',
        min=0.0,
        max=30.0,
    )
    loss_brake_decel: float = setting(
        0.5,
        'camera-loss brake: bound of the braking acceleration (harder than brake_decel)',
        unit='m/s^2',
        min=0.0,
        min_open=True,
        max=2.0,
    )
    loss_brake_com_max: float = setting(
        0.012,
        'camera-loss brake: bound of the horizontal COM offset',
        unit='m',
        min=0.0,
        min_open=True,
        max=0.02,
    )
    loss_brake_com_z: float = setting(
        -0.009,
        'camera-loss brake: vertical COM target (below the centre: frozen weights then '
        'hold the ball like a pendulum)',
        unit='m',
        min=-0.013,
        max=0.0,
    )
    # steps kept free at each end of the travel: missed steps make the real weight lag the
    # commanded count, so a command at the very limit could be beyond it in reality
    travel_margin: int = setting(20, "steps kept free at each end of the weights' travel", min=0)
    goal_tolerance: float = setting(
        0.01, 'REACHED inside this distance of the goal', unit='m', min=0.0, min_open=True
    )
    reached_speed: float = setting(
        0.01, 'REACHED only below this speed', unit='m/s', min=0.0, min_open=True
    )
    friction: float = setting(
        -1.0,
        'rolling resistance the planner assumes (< 0: the robot parameters)',
        unit='N m s/rad',
        min=-1.0,
    )
    initial_orientation: str = setting(
        'paper_6_1',
        'orientation preset at start (glory_sim presets)',
        choices=tuple(sorted(PRESETS)),
    )
    initial_quat: tuple[float, ...] = setting(
        (0.0,), 'initial orientation (w, x, y, z) body->map; [0] = use the preset', lengths=(1, 4)
    )
    initial_steps: tuple[int, ...] = setting(
        (0,),
        'initial weight steps (4 ints); [0] = middle of the travel',
        lengths=(1, 4),
        item='int',
    )
    estimator: EstimatorConfig = field(default_factory=EstimatorConfig)
    closed_loop: ClosedLoopConfig = field(default_factory=ClosedLoopConfig)
    paper: PaperConfig = field(default_factory=PaperConfig)
    paths: PathConfig = field(default_factory=PathConfig)
    stop_sequence: StopSequenceConfig = field(default_factory=StopSequenceConfig)

    def __post_init__(self) -> None:
        if self.initial_steps is None:  # older callers: None = middle of the travel
            object.__setattr__(self, 'initial_steps', (0,))
        validate_fields(self)
        if len(self.arena) != 1:
            try:
                Arena.from_values(self.arena)
            except ArenaError as exc:
                raise ParamError(
                    f"parameter 'arena': {exc}; set it with {set_hint('arena', '[...]')}"
                ) from None
        if len(self.initial_quat) == 4 and math.hypot(*self.initial_quat) < 1e-9:
            raise ParamError(
                f"parameter 'initial_quat': {list(self.initial_quat)} is not a rotation; "
                'give a unit (w, x, y, z) or [0] for the preset'
            )

    def validate(self) -> PlannerConfig:
        """Kept for callers: the ranges are enforced at construction."""
        return self

    def start_quat(self) -> tuple[float, float, float, float]:
        """The start orientation (w, x, y, z): initial_quat, else the preset."""
        if len(self.initial_quat) == 4:
            return quat_wxyz_normalize(self.initial_quat)
        return tuple(preset_quaternion(self.initial_orientation))
