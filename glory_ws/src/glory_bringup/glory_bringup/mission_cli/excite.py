"""``mission.py excite``: the 60 s excitation mission a user runs on a new robot.

Publishes the commands of glory_sim.fit.excite (eight pushes in eight directions with
coasting in between, planned on the nominal model) on ``glory/motor_cmd``, one
MotorCommand per step period (100 Hz), stamped with the node's clock (``--ros-args -p
use_sim_time:=true`` in a simulated graph). Record the mission alongside
(``mission.py record``) and fit it (``mission.py fit``). The planner must not run (it
publishes on the same topic): use the ``sim-free`` profile, or on the real robot stop the
planner. ``--scenario FILE`` writes the same commands as a glory_sim scenario (no ROS).

Pacing: on the node's clock, which is the simulator's ``/clock`` when one is published
(``use_sim_time`` is then set by itself), so a simulator that runs slower than real time on a
loaded machine is never outrun. Each command is stamped with the time of its step and sent
``--lead`` s before it (default 0.2 s with a simulator, whose queue holds 1 s of commands;
0.05 s otherwise, inside the radio bridge's 8-step queue), so a sender that wakes late does
not leave the robot a step without its command.

What ran: the verb counts the motor steps the robot executed from ``/glory/weights`` (the step
counts; the simulator publishes them) and the commands the simulator dropped from its
``/diagnostics`` (stale, overflowed, refused), and prints both with the executed share of the
designed steps. Below ``--min-executed`` (0.95) the run is not the designed excitation: it
says so and exits 1 (record again; a fit of it would fit another mission). Without
``/glory/weights`` (the real robot) it says that what ran is not known.

Safety: the verb refuses to start while another node publishes motor commands; on SIGINT,
SIGTERM or the end it sends HOLD (all 0) commands, and the microcontroller holds when the
commands stop. Exit codes: 0 done, 1 interrupted, no subscriber or not usable, 2 bad
arguments.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
import sys
import time
from typing import Any

EXIT_FAIL = 1
EXIT_BAD = 2
#: --lead's defaults [s]: with a simulator (its queue holds command_queue = 100 steps) and
#: without (the radio bridge's queue_depth is 8 steps at 100 steps/s)
LEAD_SIM_S = 0.2
LEAD_OTHER_S = 0.05
SIM_DIAGNOSTICS = 'glory_sim: simulator'
DROP_COUNTERS = ('commands_stale', 'commands_overflowed', 'commands_refused')


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        'excite', help='publish the 60 s excitation mission (for `mission.py fit`)'
    )
    p.add_argument('--duration', type=float, default=60.0, help='s (default 60)')
    p.add_argument('--rate', type=float, default=100.0, help='steps/s (default 100)')
    p.add_argument('--robot', help="robot YAML the commands are planned on (default glory_sim's)")
    p.add_argument('--initial-orientation', default='paper_6_1', help='orientation preset')
    p.add_argument('--scenario', help='write the commands as a glory_sim scenario YAML and exit')
    p.add_argument('--topic', default='glory/motor_cmd', help='command topic (relative)')
    p.add_argument('--timeout', type=float, default=30.0, help='s to wait for a subscriber')
    p.add_argument('--ns', default='', help='robot namespace')
    p.add_argument(
        '--lead',
        type=float,
        default=None,
        help=f's each command is sent before its step (default {LEAD_SIM_S:g} with a '
        f'simulator, else {LEAD_OTHER_S:g})',
    )
    p.add_argument(
        '--min-executed',
        type=float,
        default=0.95,
        help='share of the designed motor steps the robot must execute for a usable run',
    )
    p.set_defaults(func=run, command='excite')
    return p


def plan_commands(args: argparse.Namespace):
    from glory_sim.fit.excite import ExcitationConfig, excitation_commands
    from glory_sim.model import load_params, preset_quaternion

    robot = load_params(args.robot)
    cfg = ExcitationConfig(dt=1.0 / args.rate)
    q = preset_quaternion(args.initial_orientation)
    return excitation_commands(robot, cfg, quat0=q, duration=args.duration)


def write_scenario(path: str, cmds, dt: float, orientation: str) -> None:
    """The commands as a glory_sim scenario (motors.schedule, one entry per change)."""
    import yaml

    schedule = []
    last = None
    for k, c in enumerate(cmds.tolist()):
        if c != last:
            schedule.append({'t': round(k * dt, 6), 'status': [int(v) for v in c]})
            last = c
    data = {
        'name': 'excite',
        'description': 'mission.py excite: the excitation mission (docs/fit.md)',
        'duration': round(len(cmds) * dt, 6),
        'dt': dt,
        'initial': {'orientation': orientation},
        'motors': {'schedule': schedule},
    }
    with open(path, 'w') as fh:
        yaml.safe_dump(data, fh, sort_keys=False, width=99)


def run(args: argparse.Namespace, ros_argv: list[str] | None = None) -> int:
    from glory_common.params import ParamError

    if not (args.duration > 0 and args.rate > 0):
        print('mission excite: --duration and --rate must be > 0', file=sys.stderr)
        return EXIT_BAD
    if args.lead is not None and not 0 <= args.lead <= 1.0:
        print(f'mission excite: --lead {args.lead:g}: give 0 to 1 s', file=sys.stderr)
        return EXIT_BAD
    if not 0 <= args.min_executed <= 1:
        print(
            f'mission excite: --min-executed {args.min_executed:g}: give 0 to 1', file=sys.stderr
        )
        return EXIT_BAD
    try:
        cmds, path = plan_commands(args)
    except (ParamError, KeyError) as exc:
        print(f'mission excite: {exc}', file=sys.stderr)
        return EXIT_BAD
    lo, hi = path.min(axis=0), path.max(axis=0)
    print(
        f'mission excite: {len(cmds)} commands over {args.duration:g} s; the nominal robot '
        f'stays within x [{lo[0]:+.2f}, {hi[0]:+.2f}] m, y [{lo[1]:+.2f}, {hi[1]:+.2f}] m '
        'of its start',
        flush=True,
    )
    if args.scenario:
        write_scenario(args.scenario, cmds, 1.0 / args.rate, args.initial_orientation)
        print(f'mission excite: wrote {args.scenario}')
        return 0
    return publish(args, cmds, ros_argv or [])


@dataclass(frozen=True)
class ExecutionReport:
    """What the robot executed of an excitation: the designed motor steps of the commands
    sent, the steps ``/glory/weights`` showed (None: not published), and the commands the
    simulator dropped by cause (None: no simulator diagnostics seen)."""

    sent: int
    designed_steps: int
    executed_steps: int | None
    dropped: dict[str, int] | None
    min_share: float

    @property
    def share(self) -> float | None:
        """Executed steps / designed steps (None: not known)."""
        if self.executed_steps is None:
            return None
        return self.executed_steps / self.designed_steps if self.designed_steps else 1.0

    @property
    def usable(self) -> bool:
        """The designed excitation ran (as far as is known)."""
        return self.share is None or self.share >= self.min_share

    def lines(self) -> list[str]:
        """What ``mission.py excite`` prints."""
        out = [f'sent {self.sent} commands ({self.designed_steps} motor steps)']
        if self.dropped is not None:
            n = sum(self.dropped.values())
            why = ', '.join(f'{v} {k.removeprefix("commands_")}' for k, v in self.dropped.items())
            out.append(f'the simulator dropped {n} of them ({why})')
        if self.share is None:
            out.append(
                'what the robot executed is not known (no /glory/weights); check the radio '
                "bridge's /diagnostics for dropped steps"
            )
            return out
        out.append(
            f'the robot executed {self.executed_steps} of the {self.designed_steps} steps '
            f'({100 * self.share:.1f} %, /glory/weights)'
        )
        if not self.usable:
            out.append(
                f'NOT USABLE: below {100 * self.min_share:.0f} % of the designed excitation ran; '
                'do not fit this recording: record again on a less loaded machine, or with the '
                'simulator in lockstep (bringup.py sim-free --param sim.lockstep:=true)'
            )
        return out


class ExecutionWatch:
    """The motor steps ``/glory/weights`` shows and the simulator's drop counters, from the
    node's subscriptions (taken while the caller spins the node)."""

    def __init__(self, node: Any) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from glory_common.qos import reliable
        from glory_msgs.msg import WeightState

        self.steps: list[int] | None = None
        self.executed = 0
        self.weights = 0  # messages
        self.last_weights = 0.0  # monotonic s
        self.counters: dict[str, int] | None = None
        self.first_counters: dict[str, int] | None = None
        self.diagnostics = 0
        node.create_subscription(WeightState, 'glory/weights', self._on_weights, reliable(100))
        node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, reliable(50))

    def _on_weights(self, msg: Any) -> None:
        steps = [int(v) for v in msg.steps]
        if self.steps is not None:
            self.executed += sum(abs(a - b) for a, b in zip(steps, self.steps, strict=True))
        self.steps = steps
        self.weights += 1
        self.last_weights = time.monotonic()

    def _on_diag(self, msg: Any) -> None:
        for st in msg.status:
            if st.name != SIM_DIAGNOSTICS:
                continue
            values = {kv.key: kv.value for kv in st.values}
            try:
                counters = {k: int(values[k]) for k in DROP_COUNTERS}
            except (KeyError, ValueError):
                continue
            self.counters = counters
            if self.first_counters is None:
                self.first_counters = counters
            self.diagnostics += 1

    def dropped(self) -> dict[str, int] | None:
        """The simulator's drops since the first diagnostics seen (None: none seen)."""
        if self.counters is None or self.first_counters is None:
            return None
        return {k: self.counters[k] - self.first_counters[k] for k in DROP_COUNTERS}


#: How often the sender looks at the clock while it waits for the next command's time [s].
POLL_S = 0.002


def _settle(watch: ExecutionWatch, seen_diag: int) -> None:
    """Wait until the weights stopped moving (0.3 s without a new step count or without
    messages) and a simulator diagnostics newer than the end came (at most 3 s)."""
    deadline = time.monotonic() + 3.0
    steps, since = watch.steps, time.monotonic()
    while time.monotonic() < deadline:
        time.sleep(0.05)
        if watch.steps != steps:
            steps, since = watch.steps, time.monotonic()
        quiet = time.monotonic() - since > 0.3
        diag_done = watch.first_counters is None or watch.diagnostics > seen_diag
        if quiet and diag_done:
            return


def _use_sim_clock(node: Any) -> bool:
    """Pace on the simulator's /clock when one is published (unless use_sim_time was given)."""
    from rclpy.parameter import Parameter

    deadline = time.monotonic() + 1.0
    while time.monotonic() < deadline and not node.count_publishers('/clock'):
        time.sleep(0.05)
    if node.get_parameter('use_sim_time').value:
        return True
    given = 'use_sim_time' in (getattr(node, '_parameter_overrides', {}) or {})
    if node.count_publishers('/clock') and not given:
        node.set_parameters([Parameter('use_sim_time', value=True)])
        return True
    return False


def publish(args: argparse.Namespace, cmds, ros_argv: list[str]) -> int:
    from glory_common.qos import COMMANDS
    from glory_common.session import StopFlag, init_ros
    from glory_msgs.msg import MotorCommand

    stop = StopFlag().event
    rclpy = init_ros(['mission.py', *ros_argv[1:]] if ros_argv else None)
    node = rclpy.create_node('glory_mission_excite', namespace=args.ns or '')
    pub = node.create_publisher(MotorCommand, args.topic, COMMANDS)
    watch = ExecutionWatch(node)
    spinner = _Spinner(node)  # the clock and the watch, in a thread of their own
    dt = 1.0 / args.rate
    try:
        deadline = time.monotonic() + args.timeout
        while pub.get_subscription_count() < 1:
            if stop.is_set() or time.monotonic() > deadline:
                print(
                    f'mission excite: no subscriber on {pub.topic_name} within '
                    f'{args.timeout:g} s; is the simulator or the radio bridge running? '
                    'Nothing sent.',
                    file=sys.stderr,
                )
                return EXIT_FAIL
            time.sleep(0.05)
        others = node.count_publishers(pub.topic_name) - 1
        if others > 0:
            print(
                f'mission excite: {others} other publisher(s) on {pub.topic_name} (the '
                'planner?): stop it first (bringup.py sim-free). Nothing sent.',
                file=sys.stderr,
            )
            return EXIT_FAIL
        sim = _use_sim_clock(node)
        lead = args.lead if args.lead is not None else (LEAD_SIM_S if sim else LEAD_OTHER_S)
        clock = node.get_clock()
        wait_until = time.monotonic() + 2.5  # the simulator's diagnostics come at 1 Hz
        while sim and not stop.is_set() and time.monotonic() < wait_until:
            if clock.now().nanoseconds and watch.first_counters is not None:
                break  # the first /clock, and the drop counters before the first command
            time.sleep(0.05)
        seq = 0

        def send(direction, t: float) -> None:
            nonlocal seq
            msg = MotorCommand()
            ns = int(round(t * 1e9))
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
            msg.seq = seq
            msg.direction = [int(v) for v in direction]
            pub.publish(msg)
            seq += 1

        where = "the simulator's /clock" if sim else 'the wall clock'
        print(f'mission excite: sending, paced on {where}, {lead:g} s ahead', flush=True)
        t_start = clock.now().nanoseconds * 1e-9 + dt
        k = 0
        while k < len(cmds) and not stop.is_set():
            now = clock.now().nanoseconds * 1e-9
            due = t_start + k * dt
            if now + lead + 1e-4 < due:
                time.sleep(POLL_S)  # the clock moves on in the spinner's thread
                continue
            send(cmds[k], due)
            k += 1
        for i in range(5):  # the motors hold
            send((0, 0, 0, 0), t_start + (k + i) * dt)
        pub.wait_for_all_acked(rclpy.duration.Duration(seconds=2.0))
        if stop.is_set():
            print(
                f'mission excite: interrupted after {k} of {len(cmds)} commands; motors hold',
                file=sys.stderr,
            )
            return EXIT_FAIL
        _settle(watch, watch.diagnostics)
        report = ExecutionReport(
            sent=k,
            designed_steps=int(abs(cmds[:k]).sum()),
            executed_steps=watch.executed if watch.weights > 1 else None,
            dropped=watch.dropped(),
            min_share=args.min_executed,
        )
        for line in report.lines():
            print(f'mission excite: {line}', file=sys.stdout if report.usable else sys.stderr)
        return 0 if report.usable else EXIT_FAIL
    finally:
        spinner.close()
        node.destroy_node()
        rclpy.try_shutdown()


class _Spinner:
    """Spins ``node`` in a daemon thread (its /clock, weights and diagnostics callbacks)."""

    def __init__(self, node: Any) -> None:
        import threading

        from rclpy.executors import SingleThreadedExecutor

        self.executor = SingleThreadedExecutor(context=node.context)
        self.executor.add_node(node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        from rclpy.executors import ExternalShutdownException

        while not self._stop.is_set():
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except ExternalShutdownException:
                return

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self.executor.shutdown(timeout_sec=1.0)
