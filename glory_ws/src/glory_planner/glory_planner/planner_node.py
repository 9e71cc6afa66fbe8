"""ROS 2 node of the Glory planner: wires topics, parameters, timers and actions to `Planner`
and its pure helpers (stop_worker.py, output_monitor.py, action_goals.py, messages.py,
diagnostics.py, input_guard.py; the parameter table in node_params.py).

Subscribes /goal_pose (PoseStamped, RELIABLE + VOLATILE; a stream of them is a moving goal),
/glory/pose (the tracker's ball centre), /glory/tracker/status (TrackerStatus: the same
image's confidences; LOST), optional /glory/weights. Publishes /glory/motor_cmd (one
MotorCommand per timer tick at the step rate on the node clock, seq 0, 1, ..., stamp = now),
/glory/planner/status, /glory/planner/route (nav_msgs/Path, latched, stamped with the goal's
goal_stamp), /glory/arena (latched), /glory/stop_sequence and /diagnostics. Actions
navigate_to_pose, follow_waypoints, follow_path (shaped after Nav2's). Service ~/stop: brake
and hold; success once at rest, failure after stop_answer_timeout (stop_answer.py). One
tracker, one commander (input_guard.py). Honours use_sim_time (lockstep: one tick = one
simulated step = one command). With ``arena_robots`` (several robots, issue 26) an
`ArenaMember` plans with the other robots' planners (arena_wiring.py, arena_actions.py).
Dynamic rows (``ros2 param set``, node_params.py): at the next goal, the reporting rates at once.
"""

from __future__ import annotations

import functools
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PolygonStamped, PoseStamped, QuaternionStamped
from glory_common.node import declare, diag_status, retime, run_node
from glory_common.params import Changes, fill_defaults
from glory_common.qos import COMMANDS, LATCHED, RELIABLE
from glory_msgs.msg import MotorCommand, PlannerStatus, StopSequence, TrackerStatus, WeightState
from glory_sim.model import RobotParamError, robot_file_block
from nav_msgs.msg import Path
from rclpy.action import CancelResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.clock import Clock
from rclpy.node import Node
from rclpy.task import Future as RclpyFuture
from rclpy.time import Time
from std_srvs.srv import Trigger

from .action_goals import ActionGoals
from .arena_actions import ArenaActions
from .arena_wiring import build_member, wire_arena
from .diagnostics import planner_diagnostics
from .input_guard import PlannerInputs
from .messages import (
    StopPublisher,
    arena_message,
    motor_command,
    prior_message,
    route_message,
    status_message,
)
from .navigation import serve_actions
from .node_params import DESCRIPTION, NODE_NAME, PARAMS, REPORTING, build_config, robot_params
from .outcomes import Phase
from .output_monitor import OutputMonitor
from .planner import Planner, PlannerConfigError
from .slices import SliceRunner
from .stop_answer import StopAnswers, rest_reading
from .stop_worker import StopSequenceWorker


class PlannerNode(Node):
    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        values = self.values = declare(self, PARAMS, self.on_params)
        # a robot file written by `mission.py fit` carries the fitted assumptions too
        where = f'robot_params {values["robot_params"]}'
        block = robot_file_block(values['robot_params'], NODE_NAME)
        taken = fill_defaults(PARAMS, values, block, f'{where}: {NODE_NAME}')
        if taken:
            self.log.info(f'from {where}: ' + ', '.join(f'{n} = {values[n]}' for n in taken))
        cfg = build_config(values)
        params = robot_params(values['robot_params'], self.log.warning)
        pl = self.planner = Planner(cfg, params)
        member = build_member(self, pl, values)  # arena_robots: several robots (arena_wiring)
        self.seq = self.poses = self.goals = 0  # commands sent, fixes used, goals accepted
        self.goal_stamp = Time(clock_type=self.get_clock().clock_type).to_msg()
        self.request_stamp = self.goal_stamp  # of the last /goal_pose answered
        self.pub_cmd = self.create_publisher(MotorCommand, 'glory/motor_cmd', COMMANDS)
        self.pub_status = self.create_publisher(PlannerStatus, 'glory/planner/status', RELIABLE)
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', RELIABLE)
        self.pub_prior = self.create_publisher(
            QuaternionStamped, 'glory/tracker/orientation_prior', RELIABLE
        )
        self.pub_stop = self.create_publisher(StopSequence, 'glory/stop_sequence', RELIABLE)
        self.pub_arena = self.create_publisher(PolygonStamped, 'glory/arena', LATCHED)
        self.pub_arena.publish(arena_message(pl, self.stamp()))
        self.pub_route = self.create_publisher(Path, 'glory/planner/route', LATCHED)
        self.create_subscription(PoseStamped, 'goal_pose', self.on_goal, RELIABLE)
        self.graph_inputs = PlannerInputs(self, pl, self._pose_used)  # one tracker, one commander
        sub = self.create_subscription
        sub(PoseStamped, 'glory/pose', self.graph_inputs.on_pose, RELIABLE)
        sub(TrackerStatus, 'glory/tracker/status', self.graph_inputs.on_tracker, RELIABLE)
        sub(WeightState, 'glory/weights', self.graph_inputs.on_weights, RELIABLE)
        bridge = values['bridge_diagnostics_name']
        self.monitor = OutputMonitor(
            values['sink_timeout'], bridge, values['bridge_diagnostics_timeout']
        )
        if bridge:
            self.create_subscription(DiagnosticArray, '/diagnostics', self.on_other, RELIABLE)
        log = self.log
        status = self.publish_status
        self.answers = StopAnswers(
            cfg.reached_speed, values['stop_rest_time'], values['stop_answer_timeout']
        )
        # on the wall clock, so that a stop is answered also when /clock stops (stop_answer.py)
        self.create_timer(0.1, self.check_stop_answers, clock=Clock())
        self.arena = member and wire_arena(self, member, self._accepted, status, RELIABLE)
        self.actions = (
            ArenaActions(self.arena, self.now, self.stamp, RclpyFuture, log)
            if self.arena
            else ActionGoals(pl, self.now, self.stamp, RclpyFuture, status, self._accepted, log)
        )
        # the stop answer waits (a coroutine) while ticks run
        group = ReentrantCallbackGroup()
        self.create_service(Trigger, '~/stop', self.on_stop, callback_group=group)
        self.action_servers = serve_actions(self, self._executor_for, self.on_cancel)
        # the stop sequence (issue 13, 24): a snapshot every stop_sequence_period, computed a
        # slice after each step's command (stop_worker.py), stamped with its snapshot's time
        self.stop_runner = SliceRunner()
        self.stop_out = StopPublisher(self.pub_stop, self.stamp_at, cfg.frame_id)
        warn = functools.partial(log.warning, throttle_duration_sec=5.0)
        out, submit = self.stop_out, self.stop_runner.submit
        self.stops = StopSequenceWorker(pl, submit, out, time.perf_counter, warn, log.error)
        log.info(f'stop sequence: integrator compiled in {self.stops.warm_cpu_s:.2f} s CPU')
        period = cfg.stop_sequence.stop_sequence_period
        self.create_timer(period, lambda: self.stops.tick(self.now()))
        rate = cfg.step_rate
        self.create_timer(1.0 / rate, self.on_tick)
        self.status_every = max(1, int(round(rate / values['status_rate'])))
        self.diag_timer = self.create_timer(values['diagnostics_period'], self.on_diagnostics)
        self.log.info(
            f'planner ready: strategy {cfg.strategy}, {rate:g} steps/s, cruise '
            f'{pl.strategy.cruise_speed_cap():.3f} m/s, arena {pl.arena.describe()}'
        )

    @property
    def log(self):
        return self.get_logger()

    def now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def stamp(self):
        return self.get_clock().now().to_msg()

    def stamp_at(self, t: float):
        """The node clock's message stamp of ``t`` s."""
        return Time(nanoseconds=round(t * 1e9), clock_type=self.get_clock().clock_type).to_msg()

    def _accepted(self, new: bool = True) -> None:
        """A goal accepted (topic or action): counted, its acceptance stamped (not a moving
        goal's next position: ``new`` False), its route published (latched) with that stamp."""
        self.goals += 1
        if new:
            self.goal_stamp = self.stamp()
        self.pub_route.publish(route_message(self.planner, self.goal_stamp))

    def on_params(self, changes: Changes) -> None:
        """``ros2 param set``: the config built again (a bad combination is refused) for the
        next goal; the reporting rates at once."""
        if set(changes) - set(REPORTING):
            self.planner.configure(build_config({**self.values, **changes}))
        if 'status_rate' in changes:
            self.status_every = max(1, round(self.planner.cfg.step_rate / changes['status_rate']))
        if 'diagnostics_period' in changes:
            retime(self.diag_timer, changes['diagnostics_period'])

    # ------------------------------------------------------------------ callbacks
    def on_goal(self, msg: PoseStamped) -> None:
        p = msg.pose.position
        now = self.now()
        self.request_stamp = msg.header.stamp
        if self.arena:  # planned with the others; the verdicts come as status (arena_wiring)
            self.arena.request_goal(float(p.x), float(p.y), msg.header.frame_id, now)
            return
        moving = self.planner.goals.moving
        was_moving = moving.streaming
        res = self.planner.set_goal(float(p.x), float(p.y), msg.header.frame_id, now)
        if res.accepted:
            new = not (was_moving and moving.streaming)  # a moving goal keeps its first stamp
            self._accepted(new)
            if new:
                self.log.info(f'goal accepted: ({p.x:.3f}, {p.y:.3f}) m')
        else:
            self.log.warning(f'goal rejected: {res.reason}')
        self.publish_status(now, None if res.accepted else res.reason)

    def _pose_used(self, used: bool) -> None:
        if used:
            self.poses += 1
            if self.poses <= 10:  # early: the tracker needs the prior to resolve the stripes
                self.publish_prior()

    def on_other(self, msg: DiagnosticArray) -> None:
        for st in msg.status:
            level = st.level[0] if isinstance(st.level, bytes) else int(st.level)
            self.monitor.on_status(st.name, level, st.message, self.now())

    def check_output(self, now: float) -> None:
        """Issue 13: commands that go nowhere, issue 24: another node commanding on our topic
        -> HOLDING, ERROR diagnostics."""
        commanders = self.graph_inputs.check()
        reason = self.monitor.check(now, self.pub_cmd.get_subscription_count()) or commanders
        if reason != self.planner.output_lost:
            if reason:
                self.log.error(reason)
            else:
                self.log.info('motor commands delivered again')
            self.planner.output_lost = reason

    async def on_stop(self, request, response):
        """Decelerate and hold; the answer waits until the ball is at rest (stop_answer.py)."""
        (self.arena.stop if self.arena else self.planner.stop)(self.now())
        self.log.info('stop requested: decelerating and holding')
        answer = RclpyFuture()
        self.answers.request(self.now(), answer.set_result, time.monotonic())
        response.success, response.message = await answer
        if response.success:
            self.log.info(f'stop: {response.message}')
        else:
            self.log.error(f'stop: {response.message}')
        return response

    def check_stop_answers(self) -> None:
        if self.answers.pending or self.answers.rest_since is not None:
            now = self.now()
            self.answers.check(now, rest_reading(self.planner, now), time.monotonic())

    def _executor_for(self, action):
        """The execute callback of one action (a coroutine function, as rclpy awaits it)."""

        async def execute(handle):
            return await self.actions.execute(action, handle)

        return execute

    def on_cancel(self, handle) -> CancelResponse:
        return CancelResponse.ACCEPT if self.actions.cancel(handle) else CancelResponse.REJECT

    def on_tick(self) -> None:
        now_msg = self.get_clock().now()
        now = now_msg.nanoseconds * 1e-9
        self.check_output(now)
        pl = self.planner
        prev_phase = pl.phase
        self.pub_cmd.publish(motor_command(self.seq, now_msg.to_msg(), pl.step(now)))
        self.seq += 1
        self.stop_runner.tick(1.0 / self.planner.cfg.step_rate)  # a stop-sequence slice
        if self.actions.runs:
            self.actions.check(now)
        if pl.phase != prev_phase:
            if pl.phase == Phase.HOLDING:
                self.log.warning(pl.text)
            else:
                self.log.info(f'phase {pl.phase.name}: {pl.text}')
        if pl.phase != prev_phase or self.seq % self.status_every == 0:
            self.publish_status(now)
            self.actions.publish_feedback(now)

    def destroy_node(self) -> None:
        self.stop_out.closed = True
        self.stop_runner.shutdown()
        super().destroy_node()

    def publish_status(self, now: float, rejected_text: str | None = None) -> None:
        """The planner's status (``rejected_text``: a goal just refused, reported once)."""
        args = (self.stamp(), self.goal_stamp, rejected_text, self.request_stamp)
        msg = status_message(self.planner, now, *args)
        if self.arena:
            self.arena.dress(msg, now)
        self.pub_status.publish(msg)

    def publish_prior(self) -> None:
        msg = prior_message(self.planner, self.stamp())
        if msg is not None:
            self.pub_prior.publish(msg)

    def on_diagnostics(self) -> None:
        self.publish_prior()
        stats = {**self.stops.stats.as_dict(), **self.stop_runner.counts()}
        level, text, values = planner_diagnostics(self.planner, self.seq, self.goals, stats)
        values.update(self.graph_inputs.values(), stop_answers_pending=self.answers.pending)
        name = NODE_NAME
        if self.arena:  # the member's counters, every peer's health (arena_wiring.py)
            name, level, text = self.arena.diagnostics(level, text, values)
        arr = DiagnosticArray()
        arr.header.stamp = self.stamp()
        arr.status = [diag_status(name, 'glory', level, text, values)]
        self.pub_diag.publish(arr)


def main(args=None) -> int:
    """Entry point: the planner node until SIGINT; exit 2 on a bad parameter."""
    errors = (PlannerConfigError, RobotParamError)
    return run_node(PlannerNode, DESCRIPTION, PARAMS, args, errors=errors, name=NODE_NAME)


if __name__ == '__main__':
    raise SystemExit(main())
