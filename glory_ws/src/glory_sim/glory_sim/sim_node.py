"""Simulator node: the robot (glory_sim.model) and its overhead camera (glory_sim.render).

Subscribes the motor topic (``/glory/motor_cmd``, or ``/glory/mcu/applied`` for the radio
path) and publishes ``/clock``, ground truth ``/glory/sim/odom``, ``/glory/weights``, and
``/camera/image_raw`` + ``/camera/camera_info`` at the camera rate. See docs/topics.md.

Two timing modes:

- real time (``lockstep: false``): a wall timer advances one step per step period and takes
  the oldest queued command; with none queued the motors hold.
- lockstep (``lockstep: true``): the simulator is the clock; `glory_sim.lockstep.Lockstep`
  advances as fast as the consumers allow (in its own thread).

Commands that are malformed, reverse a motor in one step, leave the travel or outrun the
step rate are refused (never applied), counted, logged and reported on /diagnostics (the step
and the report: `glory_sim.stepping.SimStepper`).
Commands beyond the queue's depth (overflow) or stamped before their step (stale) are dropped,
counted, and raise the diagnostics to WARN. One commander: the commands are taken from one
publisher (``commander``, or the first matched); while another publishes on the motor topic
every command is refused (the motors hold), logged as an ERROR and reported on /diagnostics
(ERROR). The parameters are `SimConfig`'s fields plus the node's rows (``PARAMS``; ``--help``
prints them). The camera's noise and blur (``sim_core.NEXT_FRAME``) change with
``ros2 param set`` from the next frame; the rest is read-only.
"""

from __future__ import annotations

import threading

from diagnostic_msgs.msg import DiagnosticArray
from glory_common.graph import GatedInput
from glory_common.node import DiagLevel, declare, diag_status, run_node
from glory_common.params import Changes, Param, fill_defaults, make_dynamic, params_of
from glory_common.qos import COMMANDS, sensor
from glory_msgs.msg import MotorCommand, StopSequence, TrackerStatus, WeightState
from glory_vision.imageconv import bgr_to_fields
from nav_msgs.msg import Odometry
import rclpy
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, Image

from glory_sim.lockstep import CommandQueue, Lockstep, LockstepIO, LockstepMember
from glory_sim.model import robot_file_block
from glory_sim.onboard_stop import OnboardStop
from glory_sim.sim_core import NEXT_FRAME, SimConfig, SimCore
from glory_sim.sim_messages import camera_info, odometry, stamp, to_sec, weight_state
from glory_sim.stepping import SimStepper, StepIO

DESCRIPTION = 'Glory simulator: dynamic model + rendered overhead camera (docs/topics.md).'
IMAGE_RELIABILITY = ('best_effort', 'reliable')
#: the block of a robot file (mission.py fit --out) whose keys fill this node's parameters
#: left at their defaults (com_offset, floor_slope, missed_step_prob, camera_latency)
NODE_BLOCK = 'glory_sim'

_TABLE: list[Param] = [
    *params_of(SimConfig),
    Param('motor_topic', 'glory/motor_cmd', 'topic of the executed motor commands'),
    Param(
        'commander',
        '',
        "the node whose motor commands are executed ('' = the first publisher matched alone; "
        'relative names are in this namespace); while another publishes too, every command is '
        'refused (motors hold) and reported (glory_common.single_publisher)',
    ),
    Param(
        'stop_sequence_topic',
        'glory/stop_sequence',
        "stop sequences to run on the command timeout, as the microcontroller does; '' = "
        'none (the radio path: the microcontroller emulator runs them)',
    ),
    Param(
        'image_reliability',
        'best_effort',
        'camera QoS: best_effort (sensor data) or reliable (lockstep: no lost frame)',
        choices=IMAGE_RELIABILITY,
    ),
]
PARAMS: list[Param] = make_dynamic(_TABLE, 'at the next frame', NEXT_FRAME)


class SimNode(Node):
    """Thin ROS wrapper of `SimCore` and `Lockstep`."""

    def __init__(self) -> None:
        super().__init__('glory_sim')
        p = self.values = declare(self, PARAMS, self.on_params)
        # a robot file written by `mission.py fit` carries the fitted disturbances too
        taken = fill_defaults(
            PARAMS,
            p,
            robot_file_block(p['robot_file'], NODE_BLOCK),
            f'robot_file {p["robot_file"]}: {NODE_BLOCK}',
        )
        self.config = SimConfig.from_mapping(p)
        self.core = SimCore(self.config)
        self.queue: CommandQueue[MotorCommand] = CommandQueue(
            self.config.command_queue, self.config.command_max_age
        )
        self.pub_clock = self.create_publisher(Clock, '/clock', 10)
        self.pub_odom = self.create_publisher(Odometry, 'glory/sim/odom', 10)
        self.pub_weights = self.create_publisher(WeightState, 'glory/weights', 10)
        qos = sensor(p['image_reliability'] == 'reliable')
        self.pub_image = self.create_publisher(Image, 'camera/image_raw', qos)
        self.pub_info = self.create_publisher(CameraInfo, 'camera/camera_info', qos)
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.sub_cmd = self.create_subscription(
            MotorCommand, p['motor_topic'], self.on_command, COMMANDS
        )
        self.commander = GatedInput(
            self, self.sub_cmd.topic_name, p['commander'], self.get_logger().error
        )
        # the robot without a microcontroller: the MCU's stop-sequence rule (issue 13)
        self.onboard: OnboardStop | None = None
        if p['stop_sequence_topic']:
            self.onboard = OnboardStop(self.config.watchdog_timeout, self.config.stop_max_age)
            self.create_subscription(
                StopSequence, p['stop_sequence_topic'], self.on_stop_sequence, 10
            )
        self.sub_tracker = self.create_subscription(
            TrackerStatus, 'glory/tracker/status', self.on_tracker_status, 10
        )
        self.create_timer(1.0, self.publish_diagnostics, clock=rclpy.clock.Clock())
        log = self.get_logger()
        self.lockstep = Lockstep(
            self.config,
            self.core,
            [LockstepMember('', self.queue)],
            LockstepIO(
                image_subscribers=self.pub_image.get_subscription_count,
                tracker_publishers=lambda _: self.count_publishers('glory/tracker/status'),
                command_publishers=lambda _: self.count_publishers(self.sub_cmd.topic_name),
                publish_frame=self._publish_frame,
                publish_clock=self._publish_clock,
                advance=lambda cmds: self.stepper.advance(cmds[0], clock_published=True),
                warn=log.warning,
                info=log.info,
            ),
        )
        self.stepper = SimStepper(
            self.config,
            self.core,
            self.queue,
            self.onboard,
            StepIO(self._publish_frame, self._publish_clock, self._publish_state, log.warning),
            finished=self.lockstep.finished,
        )
        self._thread: threading.Thread | None = None
        if self.config.lockstep:
            self._thread = threading.Thread(target=self._lockstep_loop, daemon=True)
            self._thread.start()
        else:
            self.create_timer(
                self.config.dt / self.config.real_time_factor,
                self._realtime_tick,
                clock=rclpy.clock.Clock(),
            )
        if taken:
            log.info(
                f'from robot_file {p["robot_file"]}: ' + ', '.join(f'{n} = {p[n]}' for n in taken)
            )
        log.info(
            f'simulator ready: {"lockstep" if self.config.lockstep else "real time"}, '
            f'dt {self.config.dt} s, camera {self.config.camera_rate} Hz, '
            f'motor topic {p["motor_topic"]}'
        )

    def on_params(self, changes: Changes) -> None:
        """``ros2 param set`` on the camera's noise or blur: the config built again from the
        same table (refused as at start), taken by the renderer from the next frame."""
        config = SimConfig.from_mapping({**self.values, **changes})
        self.core.reconfigure(config)
        self.config = config

    # ----- inputs -------------------------------------------------------------------
    def on_command(self, msg: MotorCommand, info: dict) -> None:
        if not self.commander.admit(info):
            return  # another publisher: refused, reported (one commander, issue 24)
        if not self.queue.push(msg, to_sec(msg.header.stamp)):
            self.stepper.log_drops()

    def on_stop_sequence(self, msg: StopSequence) -> None:
        # the lockstep thread reads it too: the GIL makes store() atomic enough (one tuple)
        why = self.onboard.store(msg.direction, self.core.t, to_sec(msg.header.stamp))
        if why:
            self.get_logger().error(f'{why}; the previous one is kept', throttle_duration_sec=5.0)

    def on_tracker_status(self, msg: TrackerStatus) -> None:
        self.lockstep.tracker.seen(to_sec(msg.header.stamp))

    # ----- stepping -------------------------------------------------------------------
    def _realtime_tick(self) -> None:
        try:
            self.stepper.advance(self.queue.pop(self.core.t))
        except Exception:
            if self._shutting_down():
                return  # SIGINT invalidated the publishers mid-step
            raise

    def _shutting_down(self) -> bool:
        return self.lockstep.stopping.is_set() or not rclpy.ok(context=self.context)

    def _lockstep_loop(self) -> None:
        try:
            self.lockstep.run(lambda: rclpy.ok(context=self.context))
        except Exception:
            # SIGINT shuts the context down under this thread's feet: end quietly then.
            if self._shutting_down():
                return
            raise

    # ----- outputs ------------------------------------------------------------------
    def _publish_clock(self) -> None:
        self.pub_clock.publish(Clock(clock=stamp(self.core.t)))

    def _publish_state(self) -> None:
        s = self.core.snapshot()
        self.pub_odom.publish(odometry(s, self.core.radius, *self.core.body_twist()))
        self.pub_weights.publish(weight_state(s))

    def _publish_frame(self) -> float | None:
        """Publish the due camera frame and its camera_info; returns its stamp, s."""
        frame, t = self.core.render_frame()
        if frame is None:
            return None
        img = Image(**bgr_to_fields(frame))
        img.header.stamp = stamp(t)
        img.header.frame_id = 'camera_optical_frame'
        self.pub_image.publish(img)
        info = camera_info(img.header, self.core.camera_info)
        self.pub_info.publish(info)
        return t

    def publish_diagnostics(self) -> None:
        if self._shutting_down():
            return
        ls = self.lockstep.counters
        d = self.stepper.diagnostics(ls.command_timeouts, ls.tracker_timeouts)
        level = DiagLevel.WARN if d.problems else DiagLevel.OK
        summary, values = d.summary, {**d.values, **self.commander.values('commander')}
        intruder = self.commander.alarm()
        if intruder:  # another node on the motor topic (one commander, issue 24)
            level, summary = DiagLevel.ERROR, ', '.join((intruder, *d.problems))
        status = diag_status('glory_sim: simulator', 'simulation', level, summary, values)
        arr = DiagnosticArray(status=[status])
        arr.header.stamp = self.get_clock().now().to_msg()
        try:
            self.pub_diag.publish(arr)
        except Exception:
            if not self._shutting_down():
                raise

    def destroy_node(self) -> None:
        self.lockstep.stop()
        if self._thread is not None:
            self._thread.join(2.0)
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    # Single-threaded on purpose: the callbacks are short, the lockstep loop has its own
    # thread, and rclpy's MultiThreadedExecutor busy-waits while a callback runs.
    # Bad parameters or unreadable robot/camera/scenario files: one line, exit 2.
    return run_node(
        SimNode, DESCRIPTION, PARAMS, args, errors=(ValueError, OSError), name='glory_sim'
    )


if __name__ == '__main__':
    raise SystemExit(main())
