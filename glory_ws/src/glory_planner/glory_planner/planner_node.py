"""ROS 2 node of the Glory planner: wires topics, parameters, timers and actions to `Planner`.

Subscribes /goal_pose (PoseStamped, RELIABLE + VOLATILE; a stream of them is a moving goal),
/glory/pose (PoseStamped, the tracker's ball centre), /glory/tracker/status (TrackerStatus:
the confidences of the same image's pose, which waits for it while the topic has a publisher;
LOST), optional /glory/weights (WeightState). Publishes
/glory/motor_cmd (MotorCommand, exactly one per timer tick at the step rate on the node clock,
seq 0, 1, ..., header.stamp = now), /glory/planner/status (PlannerStatus), /glory/arena
(PolygonStamped, latched) and /diagnostics. Actions (relative names) navigate_to_pose,
follow_waypoints, follow_path (glory_msgs/action, shaped after Nav2's). Service ~/stop
(std_srvs/Trigger): decelerate and hold. Honours use_sim_time (the timer runs on the node
clock: with the lockstep simulator one tick = one simulated step = one command).
"""

from __future__ import annotations

from concurrent.futures import Future, ProcessPoolExecutor
import math
import multiprocessing
import os
import signal
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Point32, PolygonStamped, PoseStamped, QuaternionStamped
from glory_common.node import DiagLevel, declare, diag_status, run_node
from glory_common.params import Param, config_kwargs, fill_defaults, params_of
from glory_common.qos import COMMANDS, LATCHED, RELIABLE
from glory_common.rotations import matrix_to_quat_wxyz
from glory_msgs.msg import MotorCommand, PlannerStatus, StopSequence, TrackerStatus, WeightState
from glory_sim.model import (
    RobotParamError,
    default_robot_yaml,
    load_params,
    make_params,
    robot_file_block,
)
import numpy as np
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from rclpy.task import Future as RclpyFuture
from rclpy.time import Time
from std_srvs.srv import Trigger

from .closed_loop import ClosedLoopConfig
from .estimator import EstimatorConfig
from .navigation import ACTIONS, RunningGoal, feedback_of, request_of, result_of
from .outcomes import GoalError, Phase
from .paper import PaperConfig
from .path import PathConfig
from .planner import Planner, PlannerConfig, PlannerConfigError
from .stop_sequence import StopSequenceConfig, cruise_for

DESCRIPTION = 'Glory planner: goal -> one motor command per stepper step (paper Sec. 5).'
NODE_NAME = 'glory_planner'


def _rows(cls, names: tuple[str, ...]) -> list[Param]:
    rows = {p.name: p for p in params_of(cls)}
    return [rows[n] for n in names]


#: The node's parameter table: the core configs' rows (ranges enforced there) + node rows.
PARAMS: list[Param] = [
    *params_of(PlannerConfig),
    *_rows(
        EstimatorConfig,
        ('pos_noise', 'orientation_min_confidence', 'bias_prior', 'bias_prior_mean'),
    ),
    *_rows(ClosedLoopConfig, ('cruise_fraction', 'adaptive_cruise', 'brake_decel')),
    *_rows(PaperConfig, ('moment_fraction', 'optimum_speed')),
    *_rows(
        PathConfig, ('corner_deviation', 'lateral_accel_max', 'max_waypoints', 'max_path_points')
    ),
    *params_of(StopSequenceConfig),
    Param('robot_params', '', "robot YAML (glory_sim format); '' = glory_sim's config/robot.yaml"),
    Param(
        'status_rate',
        10.0,
        'rate of /glory/planner/status',
        unit='Hz',
        min=0.0,
        min_open=True,
        max=1000.0,
    ),
    Param('diagnostics_period', 1.0, 'period of /diagnostics', unit='s', min=0.01),
    Param(
        'sink_timeout',
        1.0,
        'no subscriber on glory/motor_cmd for this long: HOLDING, '
        'ERROR on /diagnostics (the commands go nowhere)',
        unit='s',
        min=0.05,
    ),
    Param(
        'bridge_diagnostics_name',
        'glory_radio: radio_bridge',
        "the radio bridge's "
        "/diagnostics status (its ERROR, or silence once seen: HOLDING); '' = not watched",
    ),
    Param(
        'bridge_diagnostics_timeout',
        3.0,
        'the bridge status older than this (once seen) is stale',
        unit='s',
        min=0.1,
    ),
]


def build_config(values: dict) -> PlannerConfig:
    """The core config from the declared values (each sub-config takes its own rows)."""
    return PlannerConfig(
        **config_kwargs(PlannerConfig, values),
        estimator=EstimatorConfig(**config_kwargs(EstimatorConfig, values)),
        closed_loop=ClosedLoopConfig(**config_kwargs(ClosedLoopConfig, values)),
        paper=PaperConfig(**config_kwargs(PaperConfig, values)),
        paths=PathConfig(**config_kwargs(PathConfig, values)),
        stop_sequence=StopSequenceConfig(**config_kwargs(StopSequenceConfig, values)),
    )


def _low_priority() -> None:
    """The stop-sequence worker process yields the CPU to the nodes (nice 10) and leaves
    SIGINT to the node (which shuts it down; it also ends when the node's pipe closes)."""
    os.nice(10)
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _ready() -> bool:
    """Nothing: started at once so that the worker's imports are done before the first goal."""
    return True


def stamp_seconds(msg) -> float:
    """Header stamp of a message, s."""
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


class PlannerNode(Node):
    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        values = declare(self, PARAMS)
        # a robot file written by `mission.py fit` carries the fitted assumptions too
        taken = fill_defaults(
            PARAMS,
            values,
            robot_file_block(values['robot_params'], NODE_NAME),
            f'robot_params {values["robot_params"]}: {NODE_NAME}',
        )
        if taken:
            self.get_logger().info(
                f'from robot_params {values["robot_params"]}: '
                + ', '.join(f'{n} = {values[n]}' for n in taken)
            )
        cfg = build_config(values)
        self.planner = Planner(cfg, self._robot_params(values['robot_params']))
        self.seq = 0
        self.poses = 0
        self.goals = 0
        self.goal_stamp = Time(clock_type=self.get_clock().clock_type).to_msg()
        self.pub_cmd = self.create_publisher(MotorCommand, 'glory/motor_cmd', COMMANDS)
        self.pub_status = self.create_publisher(PlannerStatus, 'glory/planner/status', RELIABLE)
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', RELIABLE)
        self.create_subscription(PoseStamped, 'goal_pose', self.on_goal, RELIABLE)
        self.create_subscription(PoseStamped, 'glory/pose', self.on_pose, RELIABLE)
        self.create_subscription(TrackerStatus, 'glory/tracker/status', self.on_tracker, RELIABLE)
        self.create_subscription(WeightState, 'glory/weights', self.on_weights, RELIABLE)
        self.sink_timeout = values['sink_timeout']
        self.bridge_name = values['bridge_diagnostics_name']
        self.bridge_timeout = values['bridge_diagnostics_timeout']
        self.bridge_seen: tuple[float, int, str] | None = None  # (time, level, message)
        self._unmatched_since: float | None = None
        if self.bridge_name:
            self.create_subscription(
                DiagnosticArray, '/diagnostics', self.on_other_diagnostics, RELIABLE
            )
        self.pub_prior = self.create_publisher(
            QuaternionStamped, 'glory/tracker/orientation_prior', RELIABLE
        )
        self.create_service(Trigger, '~/stop', self.on_stop)
        self.pub_arena = self.create_publisher(PolygonStamped, 'glory/arena', LATCHED)
        self.publish_arena()
        self.runs: dict[int, RunningGoal] = {}
        group = ReentrantCallbackGroup()  # an execute coroutine waits while ticks run
        self.action_servers = [
            ActionServer(
                self,
                action,
                name,
                execute_callback=self._executor_for(action),
                goal_callback=lambda _goal: GoalResponse.ACCEPT,
                cancel_callback=self.on_cancel,
                callback_group=group,
            )
            for action, name in ACTIONS
        ]
        # the stop sequence (issue 13): a snapshot every stop_sequence_period, computed in a
        # low-priority worker process (a few model rollouts: longer than a step, and pure
        # Python: in a thread it would hold the GIL against the step timer), published when done
        self.pub_stop = self.create_publisher(StopSequence, 'glory/stop_sequence', RELIABLE)
        self.stop_stats = {
            'published': 0,
            'cleared': 0,
            'refused': 0,
            'skipped_busy': 0,
            'steps': 0,
            'compute_ms': 0.0,
        }
        self._stop_pool = ProcessPoolExecutor(
            max_workers=1,
            mp_context=multiprocessing.get_context('spawn'),
            initializer=_low_priority,
        )
        self._stop_future: Future | None = self._stop_pool.submit(_ready)
        self._stop_wall = 0.0  # smoothed wall time of one computation, s
        self._stop_last: StopSequence | None = None  # the last one published
        self._stop_quit = False
        self.create_timer(cfg.stop_sequence.stop_sequence_period, self.on_stop_sequence_timer)
        rate = cfg.step_rate
        self.create_timer(1.0 / rate, self.on_tick)
        self.status_every = max(1, int(round(rate / values['status_rate'])))
        self.create_timer(values['diagnostics_period'], self.on_diagnostics)
        self.get_logger().info(
            f'planner ready: strategy {cfg.strategy}, {rate:g} steps/s, cruise '
            f'{self.planner.closed.cruise_speed:.3f} m/s, arena {self.planner.arena.describe()}'
        )

    # ------------------------------------------------------------------ helpers
    def _robot_params(self, path: str):
        """Robot parameters: the given YAML, else glory_sim's config/robot.yaml (source tree,
        or share/glory_sim/config when installed), else Table 1 defaults (warned)."""
        if path:
            return load_params(path)
        try:
            return load_params(default_robot_yaml())
        except RobotParamError as exc:
            self.get_logger().warning(f'{exc}: using the Table 1 defaults of glory_sim')
            return make_params()

    def now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    # ------------------------------------------------------------------ callbacks
    def on_goal(self, msg: PoseStamped) -> None:
        p = msg.pose.position
        now = self.now()
        moving = self.planner.moving
        res = self.planner.set_goal(float(p.x), float(p.y), msg.header.frame_id, now)
        if res.accepted:
            self.goals += 1
            if not (moving and self.planner.moving):  # a moving goal keeps its first stamp
                self.goal_stamp = self.get_clock().now().to_msg()
                self.get_logger().info(f'goal accepted: ({p.x:.3f}, {p.y:.3f}) m')
        else:
            self.get_logger().warning(f'goal rejected: {res.reason}')
        self.publish_status(now, rejected_text=None if res.accepted else res.reason)

    def on_pose(self, msg: PoseStamped) -> None:
        frame = msg.header.frame_id
        if frame not in (self.planner.cfg.frame_id, ''):
            self.get_logger().warning(
                f'glory/pose in frame {frame!r} ignored (expected {self.planner.cfg.frame_id!r})',
                throttle_duration_sec=5.0,
            )
            return
        o = msg.pose.orientation
        pos = msg.pose.position
        # a pose waits for its TrackerStatus (the position's confidence) when one will come
        self.planner.tracker_status_expected = self.count_publishers('glory/tracker/status') > 0
        quat = (float(o.w), float(o.x), float(o.y), float(o.z))
        unpaired = self.planner.pairing.unpaired_poses
        self._pose_used(
            self.planner.on_pose_message(
                stamp_seconds(msg), float(pos.x), float(pos.y), quat, self.now()
            )
        )
        if self.planner.pairing.unpaired_poses > unpaired:
            self.get_logger().warning(
                'glory/pose without a glory/tracker/status of the same stamp: not used (its '
                'confidence is unknown); is the status published?',
                throttle_duration_sec=5.0,
            )

    def on_tracker(self, msg: TrackerStatus) -> None:
        used = self.planner.on_tracker_status(
            stamp_seconds(msg),
            msg.state == TrackerStatus.LOST,
            float(msg.confidence),
            float(msg.orientation_confidence),
            self.now(),
        )
        self._pose_used(used)

    def _pose_used(self, used: bool) -> None:
        if used:
            self.poses += 1
            if self.poses <= 10:  # early: the tracker needs the prior to resolve the stripes
                self.publish_prior()

    def on_weights(self, msg: WeightState) -> None:
        steps = np.asarray(msg.steps, dtype=np.int64)
        if not self.planner.on_weights(stamp_seconds(msg), steps):
            self.get_logger().warning(
                f'glory/weights stamped {stamp_seconds(msg):.3f} s with steps '
                f'{steps.tolist()} ignored: wrong size, outside the travel, or a stamp far from '
                'the commands sent (same clock? use_sim_time)',
                throttle_duration_sec=5.0,
            )

    def on_other_diagnostics(self, msg: DiagnosticArray) -> None:
        for st in msg.status:
            if st.name == self.bridge_name:
                level = st.level[0] if isinstance(st.level, bytes) else int(st.level)
                self.bridge_seen = (self.now(), int(level), st.message)

    def check_output(self, now: float) -> None:
        """Issue 13: notice when the commands go nowhere (no subscriber on glory/motor_cmd,
        or the radio bridge reporting ERROR or gone silent) -> HOLDING, ERROR diagnostics."""
        reason = ''
        if self.pub_cmd.get_subscription_count() == 0:
            if self._unmatched_since is None:
                self._unmatched_since = now
            elif now - self._unmatched_since > self.sink_timeout:
                reason = 'no subscriber on glory/motor_cmd: the commands go nowhere; holding'
        else:
            self._unmatched_since = None
        if not reason and self.bridge_seen is not None:
            t, level, message = self.bridge_seen
            if level >= int(DiagLevel.ERROR):
                reason = f'radio bridge reports ERROR ({message}): holding'
            elif now - t > self.bridge_timeout:
                reason = f'radio bridge diagnostics silent for {now - t:.1f} s: holding'
        if reason != self.planner.output_lost:
            if reason:
                self.get_logger().error(reason)
            else:
                self.get_logger().info('motor commands delivered again')
            self.planner.output_lost = reason

    def on_stop(self, request, response):
        self.planner.stop(self.now())
        self.get_logger().info('stop requested: decelerating and holding')
        response.success = True
        response.message = f'stopping ({self.planner.phase.name})'
        return response

    # ------------------------------------------------------------------ actions
    def _executor_for(self, action):
        """The execute callback of one action (a coroutine function, as rclpy awaits it)."""

        async def execute(handle):
            return await self.execute(action, handle)

        return execute

    async def execute(self, action, handle):
        """One action goal: start it on the planner, wait for its end, return the result."""
        now = self.now()
        res = self.planner.start_goal(request_of(action, handle.request), now)
        if not res.accepted:
            self.get_logger().warning(f'{action.__name__} goal rejected: {res.reason}')
            self.publish_status(now, rejected_text=res.reason)
            handle.abort()
            return result_of(action, res.error, res.reason)
        self.goals += 1
        self.goal_stamp = self.get_clock().now().to_msg()
        self.get_logger().info(f'{action.__name__}: {self.planner.text}')
        run = RunningGoal(action, handle, res.goal_id, now, RclpyFuture())
        self.runs[res.goal_id] = run
        self.publish_status(now)
        error, text = await run.done
        if error is GoalError.CANCELED:
            handle.canceled()
        elif error is GoalError.NONE:
            handle.succeed()
        else:
            handle.abort()
        return result_of(action, error, text, run)

    def on_cancel(self, handle) -> CancelResponse:
        """Cancel: brake along the current direction and hold; CANCELED once below the
        reached speed (see check_runs)."""
        for gid, run in self.runs.items():
            if run.handle is handle:
                if gid == self.planner.goal_id and not run.cancel_requested:
                    run.cancel_requested = True
                    self.planner.stop(self.now())
                    self.get_logger().info('goal canceled: braking and holding')
                elif gid != self.planner.goal_id:
                    self._finish(gid, GoalError.CANCELED, 'canceled')
                return CancelResponse.ACCEPT
        return CancelResponse.REJECT

    def _finish(self, gid: int, error: GoalError, text: str) -> None:
        run = self.runs.pop(gid, None)
        if run is not None and not run.done.done():
            run.done.set_result((error, text))

    def check_runs(self, now: float) -> None:
        """End the action goals whose planner goal ended (reached, stopped, preempted)."""
        pl = self.planner
        for gid, run in list(self.runs.items()):
            if gid != pl.goal_id:
                self._finish(gid, GoalError.PREEMPTED, 'preempted by a new goal')
                continue
            finished = pl.phase == Phase.REACHED or pl.stopped
            run.snapshot(pl, now, finished)
            if pl.phase == Phase.REACHED:
                missed = run.missed if run.action is not ACTIONS[0][0] else []
                if missed:
                    self._finish(
                        gid, GoalError.NONE, f'reached the end; missed waypoints {missed}'
                    )
                else:
                    self._finish(gid, GoalError.NONE, 'goal reached')
            elif pl.stopped:
                if run.cancel_requested:
                    self._finish(gid, GoalError.CANCELED, 'canceled: stopped and holding')
                else:
                    self._finish(gid, GoalError.STOPPED, f'stopped: {pl.text}')

    def publish_feedback(self, now: float) -> None:
        run = self.runs.get(self.planner.goal_id)
        if run is not None:
            stamp = self.get_clock().now().to_msg()
            run.handle.publish_feedback(
                feedback_of(run, self.planner, now, stamp, self.planner.cfg.frame_id)
            )

    def publish_arena(self) -> None:
        msg = PolygonStamped()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = self.planner.cfg.frame_id
        msg.polygon.points = [
            Point32(x=float(x), y=float(y), z=0.0) for x, y in self.planner.arena.vertices
        ]
        self.pub_arena.publish(msg)

    def on_tick(self) -> None:
        now_msg = self.get_clock().now()
        now = now_msg.nanoseconds * 1e-9
        self.check_output(now)
        prev_phase = self.planner.phase
        direction = self.planner.step(now)
        cmd = MotorCommand()
        cmd.header.stamp = now_msg.to_msg()
        cmd.seq = self.seq
        cmd.direction = [int(d) for d in direction]
        self.pub_cmd.publish(cmd)
        self.seq += 1
        if self.runs:
            self.check_runs(now)
        if self.planner.phase != prev_phase:
            if self.planner.phase == Phase.HOLDING:
                self.get_logger().warning(self.planner.text)
            else:
                self.get_logger().info(f'phase {self.planner.phase.name}: {self.planner.text}')
            self.publish_status(now)
            self.publish_feedback(now)
        elif self.seq % self.status_every == 0:
            self.publish_status(now)
            self.publish_feedback(now)

    # ------------------------------------------------------------------ stop sequence
    def on_stop_sequence_timer(self) -> None:
        """Hand the planner's state to the worker process (if it is still busy: renew the last
        sequence, so that the bridge's stop_timeout does not clear the robot's copy)."""
        if self._stop_future is not None and not self._stop_future.done():
            self.stop_stats['skipped_busy'] += 1
            if self._stop_last is not None:
                self.pub_stop.publish(self._stop_last)
            return
        st = self.planner.stop_state()
        if st is None:  # nothing to stop (no estimate yet, at rest without a goal)
            self._publish_stop(None, 0.0)
            return
        # the sequence is on the robot `wall` after the snapshot and renewed every period, or
        # every few periods when the computation outlasts one (the timer skips while busy):
        # the loss is expected half a renewal after it
        cruise = cruise_for(self.planner.cfg.stop_sequence, self._stop_wall)
        t0 = time.perf_counter()
        try:
            fut = self._stop_pool.submit(self.planner.stop_sequencer.compute, st, cruise)
        except RuntimeError:  # shutting down
            return
        fut.add_done_callback(lambda f, t0=t0: self._on_stop_done(f, t0))
        self._stop_future = fut

    def _on_stop_done(self, fut: Future, t0: float) -> None:
        if fut.cancelled() or self._stop_quit:
            return
        try:
            plan = fut.result()
        except Exception as exc:  # never publish from a failed computation
            self.stop_stats['refused'] += 1
            self.get_logger().error(f'stop sequence not computed: {exc!r}')
            return
        wall = time.perf_counter() - t0
        if plan is None:
            self.stop_stats['refused'] += 1
            self.get_logger().warning(
                'stop sequence refused: the estimate is not finite (NaN) or no candidate fits '
                'the limits; the robot is told to hold instead',
                throttle_duration_sec=5.0,
            )
        else:
            self._stop_wall = 0.7 * self._stop_wall + 0.3 * wall
        self._publish_stop(plan, wall)

    def _publish_stop(self, plan, wall: float) -> None:
        """Publish a stop sequence, or an empty one (clear: the robot holds on a loss)."""
        msg = StopSequence()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = self.planner.cfg.frame_id
        msg.direction = list(plan.direction) if plan is not None else []
        if self._stop_quit:
            return
        self.pub_stop.publish(msg)
        self._stop_last = msg
        self.stop_stats['published' if plan is not None else 'cleared'] += 1
        self.stop_stats['steps'] = plan.n_steps if plan is not None else 0
        self.stop_stats['compute_ms'] = round(wall * 1e3, 1)

    def destroy_node(self) -> None:
        self._stop_quit = True
        # wait for the worker (at most one computation): with wait=False the pool's manager
        # thread closes its wake-up pipe while the interpreter's exit hook writes to it
        # ("OSError: Bad file descriptor" at exit)
        self._stop_pool.shutdown(wait=True, cancel_futures=True)
        super().destroy_node()

    def publish_status(self, now: float, rejected_text: str | None = None) -> None:
        """The planner's status; ``rejected_text``: a goal just refused, reported once. While
        another goal runs the status keeps that goal's phase (only the text tells)."""
        pl = self.planner
        s = pl.status(now)
        msg = PlannerStatus()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = pl.cfg.frame_id
        msg.phase = int(s.phase)
        msg.goal.x, msg.goal.y = s.goal
        msg.goal.z = pl.robot.R if math.isfinite(s.goal[0]) else math.nan
        msg.distance_remaining = s.distance_remaining
        msg.speed = s.speed
        msg.cross_track = s.cross_track
        msg.strategy = s.strategy
        msg.text = s.text
        if rejected_text is not None:
            if pl.running:
                msg.text = f'goal rejected: {rejected_text} (the running goal continues)'
            else:
                msg.phase = int(Phase.REJECTED)
                msg.text = f'goal rejected: {rejected_text}'
        if pl.goal is not None:
            msg.goal_stamp = self.goal_stamp
        self.pub_status.publish(msg)

    def publish_prior(self) -> None:
        """The planner's orientation estimate: resolves the stripes' symmetry in the tracker."""
        if not self.planner.est.initialised:
            return
        w, x, y, z = matrix_to_quat_wxyz(self.planner.est.R)
        msg = QuaternionStamped()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = self.planner.cfg.frame_id
        msg.quaternion.x, msg.quaternion.y, msg.quaternion.z, msg.quaternion.w = x, y, z, w
        self.pub_prior.publish(msg)

    def on_diagnostics(self) -> None:
        self.publish_prior()
        pl = self.planner
        level = DiagLevel.WARN if pl.phase in (Phase.HOLDING, Phase.REJECTED) else DiagLevel.OK
        if pl.output_lost:
            level = DiagLevel.ERROR
        est = pl.est
        values = {
            'strategy': pl.cfg.strategy,
            'commands_sent': self.seq,
            'goals_accepted': self.goals,
            'goals_rejected': pl.n_rejected_goals,
            'poses_used': est.accepted,
            'poses_rejected': est.rejected,
            'poses_low_confidence': pl.poses_low_confidence,
            'poses_unpaired': pl.pairing.unpaired_poses,
            'orientation_fixes_used': est.orientation_used,
            'orientation_fixes_gated': est.orientation_rejected,
            'weights_steps': pl.steps.tolist(),
            'weights_messages_used': pl.weights_used,
            'weights_messages_ignored': pl.weights_ignored,
            'com_bias_estimate_m': np.round(est.bias, 5).tolist(),
            'friction_estimate': f'{est.friction:.3f}',
            'floor_disturbance_estimate': np.round(est.disturbance, 4).tolist(),
            'cruise_speed': f'{pl.closed.cruise_speed:.3f}',
            **{f'stop_sequence_{k}': v for k, v in self.stop_stats.items()},
        }
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        arr.status = [
            diag_status(NODE_NAME, 'glory', level, f'{pl.phase.name}: {pl.text}', values)
        ]
        self.pub_diag.publish(arr)


def main(args=None) -> int:
    """Entry point: the planner node until SIGINT; exit 2 on a bad parameter."""
    return run_node(
        PlannerNode, DESCRIPTION, PARAMS, args, errors=(PlannerConfigError, RobotParamError)
    )


if __name__ == '__main__':
    raise SystemExit(main())
