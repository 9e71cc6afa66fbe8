"""Arena simulator node ``glory_arena_sim``: N robots and one overhead camera (issue 26 B).

A thin node around `glory_sim.arena_sim.ArenaSim` (the robots, the camera, contact from the
truth). Real time: a wall timer takes one step of every robot per ``dt`` /
``real_time_factor``. Lockstep (``lockstep: true``, profile ``arena-lockstep``): the
simulator is the clock; `glory_sim.lockstep.Lockstep` (its own thread, one member per robot)
waits before each step for ``/robotK/glory/tracker/status`` of every robot for the frame it
published and for every robot's command, each at most ``consumer_timeout``; a robot whose
command did not come holds its motors (its stop sequence runs) and is counted
(``command_timeouts`` on its /diagnostics status) and not waited for until it sends again.
Per robot K of ``arena_robots`` (absolute names, no namespace on this
node; `glory_common.arena_names.robot_topic` builds them): subscribes
``/robotK/glory/motor_cmd`` (commands QoS; taken only from ``/robotK/glory_planner``, the
one commander: another publisher's commands are refused, the motors hold, ERROR on
/diagnostics) and ``/robotK/glory/stop_sequence``; publishes ``/robotK/glory/sim/odom`` (the
truth) and ``/robotK/glory/weights``. Shared: ``/camera/image_raw`` +
``/camera/camera_info`` (every ball), ``/clock``, ``/diagnostics`` (one status per robot,
the arena's with the closest approach so far, one ERROR per contact, at once when one
begins and every second). See docs/topics.md ("Several robots") and docs/camera.md.
"""

from __future__ import annotations

import threading

from diagnostic_msgs.msg import DiagnosticArray
from glory_common.arena_names import robot_topic
from glory_common.graph import GatedInput
from glory_common.node import DiagLevel, declare, diag_status, run_node
from glory_common.params import Param, params_of
from glory_common.qos import COMMANDS, sensor
from glory_msgs.msg import MotorCommand, StopSequence, TrackerStatus, WeightState
from glory_vision.imageconv import bgr_to_fields
from nav_msgs.msg import Odometry
import numpy as np
import rclpy
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, Image

from glory_sim.arena_sim import (
    COMMANDER,
    ArenaIO,
    ArenaRobot,
    ArenaSim,
    ArenaSimConfig,
)
from glory_sim.contact import Contact
from glory_sim.lockstep import Lockstep, LockstepIO, LockstepMember
from glory_sim.sim_messages import camera_info, odometry, stamp, to_sec, weight_state

DESCRIPTION = (
    'Glory arena simulator: N robots (arena_robots), one rendered overhead camera, contact '
    'from the truth (docs/topics.md, "Several robots").'
)
IMAGE_RELIABILITY = ('best_effort', 'reliable')
TRACKER_STATUS = 'glory/tracker/status'  # each robot's, in its namespace (lockstep)

PARAMS: list[Param] = [
    *params_of(ArenaSimConfig),
    Param('motor_topic', 'glory/motor_cmd', "each robot's motor commands, in its namespace"),
    Param(
        'commander',
        COMMANDER,
        "the node of each robot's namespace whose commands are executed (/robotK/<this>); "
        "'' = the first publisher matched alone",
    ),
    Param(
        'stop_sequence_topic',
        'glory/stop_sequence',
        "each robot's stop sequences (its namespace), run when its commands stop; '' = none",
    ),
    Param(
        'image_reliability',
        'best_effort',
        'camera QoS: best_effort (sensor data) or reliable',
        choices=IMAGE_RELIABILITY,
    ),
]


class ArenaSimNode(Node):
    """Thin ROS wrapper of `ArenaSim`."""

    def __init__(self) -> None:
        super().__init__('glory_arena_sim')
        p = self.values = declare(self, PARAMS)
        self.config = ArenaSimConfig.from_mapping(p)
        log = self.get_logger()
        self.pub_clock = self.create_publisher(Clock, '/clock', 10)
        qos = sensor(p['image_reliability'] == 'reliable')
        self.pub_image = self.create_publisher(Image, '/camera/image_raw', qos)
        self.pub_info = self.create_publisher(CameraInfo, '/camera/camera_info', qos)
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        io = ArenaIO(
            self._publish_frame,
            self._publish_clock,
            self._publish_state,
            self._on_contact,
            log.warning,
        )
        self.sim = ArenaSim(self.config, io)
        self.pub_odom, self.pub_weights, self.commanders = {}, {}, {}
        self.lockstep = self._lockstep()
        for name in self.sim.names:
            self._wire(name, p)
        self.create_timer(1.0, self.publish_diagnostics, clock=rclpy.clock.Clock())
        self._thread: threading.Thread | None = None
        if self.config.lockstep:
            self._thread = threading.Thread(target=self._lockstep_loop, daemon=True)
            self._thread.start()
        else:
            period = self.config.dt / self.config.real_time_factor
            self.create_timer(period, self._tick, clock=rclpy.clock.Clock())
        starts = ', '.join(f'{r.name} ({r.centre[0]:g}, {r.centre[1]:g})' for r in self.sim.robots)
        log.info(
            f'arena simulator ready: {len(self.sim.robots)} robots: {starts}; '
            f'{"lockstep" if self.config.lockstep else "real time"}, dt {self.config.dt} s, '
            f'camera {self.config.camera_rate} Hz'
        )

    def _lockstep(self) -> Lockstep:
        """The lockstep loop of every robot (used only with ``lockstep: true``)."""
        sim, log = self.sim, self.get_logger()
        members = [LockstepMember(r.name, r.queue) for r in sim.robots]
        self.command_topic = {n: robot_topic(n, self.values['motor_topic']) for n in sim.names}
        io = LockstepIO(
            image_subscribers=self.pub_image.get_subscription_count,
            tracker_publishers=lambda n: self.count_publishers(robot_topic(n, TRACKER_STATUS)),
            command_publishers=lambda n: self.count_publishers(self.command_topic[n]),
            publish_frame=sim.publish_frame,
            publish_clock=lambda: self._publish_clock(sim.t),
            advance=sim.advance,
            warn=log.warning,
            info=log.info,
        )
        return Lockstep(self.config, sim, members, io)

    def _wire(self, name: str, p: dict) -> None:
        """One robot's topics (absolute names from `robot_topic`)."""
        self.pub_odom[name] = self.create_publisher(
            Odometry, robot_topic(name, 'glory/sim/odom'), 10
        )
        self.pub_weights[name] = self.create_publisher(
            WeightState, robot_topic(name, 'glory/weights'), 10
        )
        topic = robot_topic(name, p['motor_topic'])
        self.create_subscription(
            MotorCommand, topic, lambda m, info: self.on_command(name, m, info), COMMANDS
        )
        wanted = robot_topic(name, p['commander']) if p['commander'] else ''
        if self.config.lockstep:
            gate = self.lockstep.member(name).tracker
            self.create_subscription(
                TrackerStatus,
                robot_topic(name, TRACKER_STATUS),
                lambda m: gate.seen(to_sec(m.header.stamp)),
                10,
            )
        self.commanders[name] = GatedInput(self, topic, wanted, self.get_logger().error)
        if p['stop_sequence_topic']:
            self.create_subscription(
                StopSequence,
                robot_topic(name, p['stop_sequence_topic']),
                lambda m: self.on_stop_sequence(name, m),
                10,
            )

    # ----- inputs -------------------------------------------------------------------
    def on_command(self, name: str, msg: MotorCommand, info: dict) -> None:
        if not self.commanders[name].admit(info):
            return  # another publisher: refused, reported (one commander per robot)
        robot = self.sim.robot(name)
        if not robot.queue.push(msg, to_sec(msg.header.stamp)):
            robot.stepper.log_drops()

    def on_stop_sequence(self, name: str, msg: StopSequence) -> None:
        robot = self.sim.robot(name)
        why = robot.onboard.store(msg.direction, robot.core.t, to_sec(msg.header.stamp))
        if why:
            self.get_logger().error(f'{name}: {why}; the previous one is kept')

    # ----- stepping and outputs -----------------------------------------------------
    def _tick(self) -> None:
        try:
            self.sim.tick()
        except Exception:
            if not rclpy.ok(context=self.context):
                return  # SIGINT invalidated the publishers mid-step
            raise

    def _lockstep_loop(self) -> None:
        try:
            self.lockstep.run(lambda: rclpy.ok(context=self.context))
        except Exception:
            # SIGINT shuts the context down under this thread's feet: end quietly then.
            if self.lockstep.stopping.is_set() or not rclpy.ok(context=self.context):
                return
            raise

    def _publish_clock(self, t: float) -> None:
        self.pub_clock.publish(Clock(clock=stamp(t)))

    def _publish_state(self, robot: ArenaRobot) -> None:
        s = robot.core.snapshot()
        self.pub_odom[robot.name].publish(odometry(s, robot.core.radius, *robot.core.body_twist()))
        self.pub_weights[robot.name].publish(weight_state(s))

    def _publish_frame(self, frame: np.ndarray, t: float) -> None:
        img = Image(**bgr_to_fields(frame))
        img.header.stamp = stamp(t)
        img.header.frame_id = 'camera_optical_frame'
        self.pub_image.publish(img)
        self.pub_info.publish(camera_info(img.header, self.sim.camera_info))

    def _on_contact(self, c: Contact) -> None:
        self.get_logger().error(
            f'contact: {c.a} and {c.b} at t = {c.t:.3f} s, centres {c.distance:.3f} m apart '
            f'(< 2R = {2.0 * self.sim.radius:.3f} m); both held for the rest of the run'
        )
        self.publish_diagnostics()

    def publish_diagnostics(self) -> None:
        if not rclpy.ok(context=self.context):
            return
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        for s in self.sim.statuses(self.lockstep if self.config.lockstep else None):
            level, message, values = DiagLevel[s.level], s.message, s.values
            gate = self.commanders.get(s.hardware_id)
            if gate is not None:
                values = {**values, **gate.values('commander')}
                if gate.alarm():  # another node on this robot's motor topic
                    level, message = DiagLevel.ERROR, f'{gate.alarm()}, {message}'
            arr.status.append(diag_status(s.name, s.hardware_id, level, message, values))
        try:
            self.pub_diag.publish(arr)
        except Exception:
            if rclpy.ok(context=self.context):
                raise

    def destroy_node(self) -> None:
        self.lockstep.stop()
        if self._thread is not None:
            self._thread.join(2.0)
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    # Bad parameters, an arena file or robot file refused: one line, exit 2.
    return run_node(
        ArenaSimNode,
        DESCRIPTION,
        PARAMS,
        args,
        errors=(ValueError, OSError),
        name='glory_arena_sim',
    )


if __name__ == '__main__':
    raise SystemExit(main())
