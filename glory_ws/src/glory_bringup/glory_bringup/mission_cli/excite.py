"""``mission.py excite``: the 60 s excitation mission a user runs on a new robot.

Publishes the commands of glory_sim.fit.excite (eight pushes in eight directions with
coasting in between, planned on the nominal model) on ``glory/motor_cmd``, one
MotorCommand per step period (100 Hz), stamped with the node's clock (``--ros-args -p
use_sim_time:=true`` in a simulated graph). Record the mission alongside
(``mission.py record``) and fit it (``mission.py fit``). The planner must not run (it
publishes on the same topic): use the ``sim-free`` profile, or on the real robot stop the
planner. ``--scenario FILE`` writes the same commands as a glory_sim scenario (no ROS).

Safety: the verb refuses to start while another node publishes motor commands; on SIGINT,
SIGTERM or the end it sends HOLD (all 0) commands, and the microcontroller holds when the
commands stop. Exit codes: 0 done, 1 interrupted or no subscriber, 2 bad arguments.
Stand-alone until the verb registry is merged: ``python -m glory_bringup.mission_cli.excite``.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import time

EXIT_FAIL = 1
EXIT_BAD = 2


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


def publish(args: argparse.Namespace, cmds, ros_argv: list[str]) -> int:
    from glory_common.dds import apply_dds_profile

    apply_dds_profile()
    from glory_common.qos import COMMANDS
    from glory_msgs.msg import MotorCommand
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    rclpy.init(
        args=['mission.py', *ros_argv[1:]] if ros_argv else None,
        signal_handler_options=SignalHandlerOptions.NO,
    )
    node = rclpy.create_node('glory_mission_excite', namespace=args.ns or '')
    pub = node.create_publisher(MotorCommand, args.topic, COMMANDS)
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
        clock = node.get_clock()
        seq = 0

        def send(direction) -> None:
            nonlocal seq
            msg = MotorCommand()
            msg.header.stamp = clock.now().to_msg()
            msg.seq = seq
            msg.direction = [int(v) for v in direction]
            pub.publish(msg)
            seq += 1

        print('mission excite: sending', flush=True)
        t_start = clock.now().nanoseconds * 1e-9
        k = 0
        while k < len(cmds) and not stop.is_set():
            now = clock.now().nanoseconds * 1e-9
            due = t_start + k * dt
            if now + 1e-4 < due:
                rclpy.spin_once(node, timeout_sec=min(due - now, 0.02))
                continue
            send(cmds[k])
            k += 1
        for _ in range(5):  # the motors hold
            send((0, 0, 0, 0))
        pub.wait_for_all_acked(rclpy.duration.Duration(seconds=2.0))
        if stop.is_set():
            print(
                f'mission excite: interrupted after {k} of {len(cmds)} commands; motors hold',
                file=sys.stderr,
            )
            return EXIT_FAIL
        print(f'mission excite: sent {k} commands', flush=True)
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
