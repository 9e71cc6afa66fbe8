"""``scripts/mission.py``: goal, record, play, info, report (rclpy + rosbags).

The ROS side is here; bag reading/writing and the image codec are in :mod:`glory_bringup.bag`
and the figure in :mod:`glory_bringup.report` (both without rclpy).
Exit codes: 0 ok, 1 failure (no subscriber, ...), 2 bad bag or bad arguments.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
import importlib
import math
from pathlib import Path
import signal
import sys
import threading
import time
from typing import Any

import yaml

from .bag import (
    COMPRESSED,
    IMAGE,
    BagError,
    BagReader,
    BagRecorder,
    RecordOptions,
    format_summary,
    make_typestore,
    png_to_image,
    register_type,
    summarize,
    verify_bag,
)
from .dds import apply_dds_profile
from .resources import config_file

CONFIG = config_file('mission.yaml')
EXIT_FAIL = 1
EXIT_BAD = 2


def load_config(path: Path = CONFIG) -> dict:
    """The tool's defaults (config/mission.yaml)."""
    try:
        return yaml.safe_load(path.read_text()) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise BagError(f'{path}: cannot read mission config: {exc}') from None


# --------------------------------------------------------------------------- ROS helpers


class _Stop:
    """SIGINT/SIGTERM -> a flag (rclpy's own signal handling is off)."""

    def __init__(self) -> None:
        self.event = threading.Event()
        self.signum: int | None = None
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._on)

    def _on(self, signum: int, _frame: Any) -> None:
        self.signum = signum
        self.event.set()


def _init_ros(argv: Sequence[str] | None) -> Any:
    apply_dds_profile()  # before the first participant: large frames via shared memory
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(args=list(argv or []), signal_handler_options=SignalHandlerOptions.NO)
    return rclpy


def msg_class(msgtype: str) -> type:
    """'pkg/msg/Name' -> the generated Python class (ImportError when not installed)."""
    pkg, kind, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{pkg}.{kind}'), name)


def qos_to_rosbags(profile: Any) -> Any:
    """rclpy QoSProfile -> rosbags Qos (same numeric enum values as rmw)."""
    from rosbags.interfaces import (
        Qos,
        QosDurability,
        QosHistory,
        QosLiveliness,
        QosReliability,
        QosTime,
    )

    def t(d: Any) -> Any:
        ns = d.nanoseconds
        return QosTime(ns // 1_000_000_000, ns % 1_000_000_000)

    def enum(cls: Any, value: Any) -> Any:
        try:
            return cls(int(value))
        except ValueError:
            return cls.UNKNOWN

    return Qos(
        enum(QosHistory, profile.history),
        int(profile.depth),
        enum(QosReliability, profile.reliability),
        enum(QosDurability, profile.durability),
        t(profile.deadline),
        t(profile.lifespan),
        enum(QosLiveliness, profile.liveliness),
        t(profile.liveliness_lease_duration),
        bool(profile.avoid_ros_namespace_conventions),
    )


def qos_from_rosbags(qos: Any) -> Any:
    """rosbags Qos (first offered profile of a topic) -> rclpy QoSProfile for a publisher."""
    from rclpy.duration import Duration
    from rclpy.qos import (
        DurabilityPolicy,
        HistoryPolicy,
        LivelinessPolicy,
        QoSProfile,
        ReliabilityPolicy,
    )

    def policy(cls: Any, value: int, default: Any) -> Any:
        try:
            p = cls(int(value))
        except ValueError:
            return default
        return default if p.name in ('UNKNOWN', 'SYSTEM_DEFAULT', 'BEST_AVAILABLE') else p

    def dur(t: Any) -> Any:
        ns = t.sec * 1_000_000_000 + t.nsec
        # rmw's "infinite" is 0x7FFFFFFF s 0x7FFFFFFF ns (or 0): publish without the limit.
        return None if ns <= 0 or t.sec >= 0x7FFFFFFF else Duration(nanoseconds=ns)

    kwargs: dict[str, Any] = dict(
        history=policy(HistoryPolicy, qos.history.value, HistoryPolicy.KEEP_LAST),
        depth=max(1, int(qos.depth) or 10),
        reliability=policy(ReliabilityPolicy, qos.reliability.value, ReliabilityPolicy.RELIABLE),
        durability=policy(DurabilityPolicy, qos.durability.value, DurabilityPolicy.VOLATILE),
        liveliness=policy(LivelinessPolicy, qos.liveliness.value, LivelinessPolicy.AUTOMATIC),
    )
    for name, value in (('deadline', qos.deadline), ('lifespan', qos.lifespan)):
        d = dur(value)
        if d is not None:
            kwargs[name] = d
    return QoSProfile(**kwargs)


def _named_qos(name: str, depth: int = 100) -> Any:
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    rel = ReliabilityPolicy.BEST_EFFORT if name == 'sensor' else ReliabilityPolicy.RELIABLE
    return QoSProfile(depth=depth, reliability=rel, durability=DurabilityPolicy.VOLATILE)


def _ns_topic(ns: str, topic: str) -> str:
    ns = '/' + ns.strip('/') if ns.strip('/') else ''
    return ns + topic if topic.startswith('/') else topic


# --------------------------------------------------------------------------- goal


def yaw_to_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation by ``yaw`` rad about z."""
    return (0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0))


def send_goal(
    node: Any,
    x: float,
    y: float,
    yaw: float = 0.0,
    frame: str = 'map',
    topic: str = '/goal_pose',
    subscribers: int = 1,
    timeout: float = 10.0,
    z: float = 0.0,
    stop: threading.Event | None = None,
) -> tuple[bool, str]:
    """Publish one PoseStamped the way ``ros2 topic pub --once`` does, and make sure it arrived.

    RELIABLE + VOLATILE, depth 10; waits (up to ``timeout`` s) for ``subscribers`` matching
    subscriptions, publishes once, then waits for every matched subscriber to acknowledge
    it. Returns (ok, human-readable text). Needs no spinning.
    """
    from geometry_msgs.msg import PoseStamped
    from rclpy.duration import Duration
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    qos = QoSProfile(
        depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE
    )
    pub = node.create_publisher(PoseStamped, topic, qos)
    try:
        deadline = time.monotonic() + timeout
        while pub.get_subscription_count() < subscribers:
            if stop is not None and stop.is_set():
                return False, 'interrupted; goal NOT sent'
            if time.monotonic() > deadline:
                return False, (
                    f'{pub.get_subscription_count()} of {subscribers} matching subscriber(s) on '
                    f'{topic} within {timeout:g} s; is the planner running (and on the same '
                    'ROS_DOMAIN_ID)? Goal NOT sent.'
                )
            time.sleep(0.02)
        msg = PoseStamped()
        msg.header.frame_id = frame
        msg.header.stamp = node.get_clock().now().to_msg()
        msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = float(x), float(y), z
        qx, qy, qz, qw = yaw_to_quaternion(yaw)
        msg.pose.orientation.x, msg.pose.orientation.y = qx, qy
        msg.pose.orientation.z, msg.pose.orientation.w = qz, qw
        pub.publish(msg)
        left = max(0.5, deadline - time.monotonic())
        acked = pub.wait_for_all_acked(Duration(seconds=left))
        n = pub.get_subscription_count()
        if not acked:
            return (
                False,
                f'sent, but not acknowledged by all {n} subscriber(s) within {left:.1f} s',
            )
        return True, (
            f'({x:g}, {y:g}) m yaw {yaw:g} rad in {frame!r} on {topic}, acknowledged by '
            f'{n} subscriber(s)'
        )
    finally:
        node.destroy_publisher(pub)


def cmd_goal(args: argparse.Namespace, ros_argv: list[str]) -> int:
    rclpy = _init_ros(ros_argv)
    stop = _Stop()
    node = rclpy.create_node('glory_mission_goal')
    try:
        ok, text = send_goal(
            node, args.x, args.y, args.yaw, args.frame, _ns_topic(args.ns, args.topic),
            args.subscribers, args.timeout, args.z, stop.event,
        )  # fmt: skip
        print(f'mission goal: {text}', file=sys.stdout if ok else sys.stderr, flush=True)
        return 0 if ok else EXIT_FAIL
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


# --------------------------------------------------------------------------- record


class Recorder:
    """Raw subscriptions to the mission topics feeding a BagRecorder."""

    def __init__(
        self,
        node: Any,
        recorder: BagRecorder,
        topics: dict[str, tuple[str, str]],
        record_all: bool,
    ) -> None:
        self.node = node
        self.recorder = recorder
        self.wanted = topics  # topic -> (type or '', qos name or '')
        self.record_all = record_all
        self.subs: dict[str, tuple[Any, str, Any]] = {}  # topic -> (sub, type, qos)
        self.qos_known: set[str] = set()
        self.skipped: set[str] = set()
        for topic, (msgtype, qos_name) in topics.items():
            if msgtype:
                self._subscribe(topic, msgtype, _named_qos(qos_name or 'reliable'))
        self.discover()
        node.create_timer(0.5, self.discover)

    def _subscribe(self, topic: str, msgtype: str, qos: Any) -> None:
        try:
            cls = msg_class(msgtype)
        except (ImportError, AttributeError, ValueError):
            if topic not in self.skipped:
                self.node.get_logger().warning(f'{topic}: type {msgtype} not installed; skipped')
                self.skipped.add(topic)
            return
        if not register_type(self.recorder.store, msgtype):
            if topic not in self.skipped:
                self.node.get_logger().warning(f'{topic}: type {msgtype} unknown to rosbags')
                self.skipped.add(topic)
            return
        old = self.subs.pop(topic, None)
        if old is not None:
            self.node.destroy_subscription(old[0])

        def callback(data: bytes, topic: str = topic, msgtype: str = msgtype) -> None:
            self._on_message(topic, msgtype, data)

        sub = self.node.create_subscription(cls, topic, callback, qos, raw=True)
        self.subs[topic] = (sub, msgtype, qos)
        self.node.get_logger().info(
            f'{"re" if old is not None else ""}subscribed to {topic} [{msgtype}, '
            f'{qos.reliability.name.lower()}, {qos.durability.name.lower()}]'
        )

    def _on_message(self, topic: str, msgtype: str, data: bytes) -> None:
        stamp = time.time_ns()
        if topic not in self.recorder.topics:
            offered = [
                qos_to_rosbags(info.qos_profile)
                for info in self.node.get_publishers_info_by_topic(topic)
            ]
            self.recorder.add_topic(topic, msgtype, offered)
        self.recorder.write(topic, stamp, data)

    def discover(self) -> None:
        """Subscribe to topics that appeared; adapt QoS to what the publishers offer."""
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

        for topic, types in self.node.get_topic_names_and_types():
            if topic not in self.wanted and not self.record_all:
                continue
            if topic in self.skipped:
                continue
            infos = self.node.get_publishers_info_by_topic(topic)
            if not infos:
                continue
            msgtype = self.wanted.get(topic, ('', ''))[0] or types[0]
            if msgtype not in types:
                msgtype = types[0]
            reliable = all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos)
            latched = all(
                i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos
            )
            current = self.subs.get(topic)
            if current is not None and current[1] == msgtype:
                cur_rel = current[2].reliability == ReliabilityPolicy.RELIABLE
                cur_latched = current[2].durability == DurabilityPolicy.TRANSIENT_LOCAL
                compatible = (reliable or not cur_rel) and (latched or not cur_latched)
                upgrade = latched and not cur_latched and topic not in self.recorder.topics
                if compatible and not upgrade:
                    continue
            rel = ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT
            dur = DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE
            qos = QoSProfile(depth=100, reliability=rel, durability=dur)
            self._subscribe(topic, msgtype, qos)


def cmd_record(args: argparse.Namespace, ros_argv: list[str]) -> int:
    cfg = load_config().get('record', {})
    out = Path(args.out)
    if out.exists() or out.is_symlink():
        print(
            f'mission record: {out} exists already; not touching it (choose a new path)',
            file=sys.stderr,
        )
        return EXIT_BAD
    options = RecordOptions(
        storage=args.storage or cfg.get('storage', 'mcap'),
        images=args.images or cfg.get('images', 'raw'),
        image_every=args.image_every or int(cfg.get('image_every', 1)),
        png_level=int(cfg.get('png_level', 1)),
        compression=args.compression or cfg.get('compression', 'zstd'),
        max_pending_images=int(cfg.get('max_pending_images', 32)),
    )
    configured = {t: (v[0], v[1]) for t, v in (cfg.get('topics') or {}).items()}
    if args.topics:
        topics = {_ns_topic(args.ns, t): configured.get(t, ('', '')) for t in args.topics}
    else:
        topics = {_ns_topic(args.ns, t): v for t, v in configured.items()}
    store = make_typestore()
    stop = _Stop()
    bag = BagRecorder(out, options, store)
    rclpy = _init_ros(ros_argv)
    from rclpy.executors import SingleThreadedExecutor

    node = rclpy.create_node('glory_mission_recorder')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        rec = Recorder(node, bag, topics, args.all)
        print(f'mission record: recording {len(topics) if not args.all else "all"} topics to '
              f'{out} ({options.storage}, compression {options.compression}, images '
              f'{options.images} every {options.image_every})', flush=True)  # fmt: skip
        print('mission record: ready', flush=True)
        start = time.monotonic()
        last_report = start
        while not stop.event.is_set():
            executor.spin_once(timeout_sec=0.1)
            now = time.monotonic()
            if args.duration and now - start >= args.duration:
                break
            if now - last_report >= 5.0:
                last_report = now
                n = sum(t.received for t in bag.topics.values())
                print(
                    f'mission record: {n} messages on {len(bag.topics)} topics, '
                    f'{bag.pending()} queued',
                    flush=True,
                )
        del rec
    finally:
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        rclpy.try_shutdown()
        bag.close()
    if bag.error:
        print(f'mission record: write error (recording went on): {bag.error}', file=sys.stderr)
    for topic, info in sorted(bag.topics.items()):
        dropped = f', {info.dropped} dropped (writer behind)' if info.dropped else ''
        print(f'  {topic}: {info.received} received, {info.written} written{dropped}')
    print(f'mission record: closed {out}', flush=True)
    return 0


# --------------------------------------------------------------------------- play


def cmd_play(args: argparse.Namespace, ros_argv: list[str]) -> int:
    store = make_typestore()
    if not args.no_verify:
        verify_bag(args.bag, store)  # a corrupt bag is refused before anything is published
    reader = BagReader(args.bag, store)
    png = reader.png_images()  # stored -> original
    wanted = set(args.topics) if args.topics else None
    plan: dict[str, tuple[str, str, Any, bool]] = {}  # stored topic -> (out, type, qos, decode)
    for conn in reader.connections:
        decode = conn.topic in png and conn.msgtype == COMPRESSED and not args.keep_compressed
        out_topic = png[conn.topic] if decode else conn.topic
        if wanted is not None and out_topic not in wanted and conn.topic not in wanted:
            continue
        qos = list(getattr(conn.ext, 'offered_qos_profiles', []) or [])
        plan[conn.topic] = (out_topic, IMAGE if decode else conn.msgtype, qos, decode)
    if not plan:
        print(
            f'mission play: nothing to play from {args.bag} (topics: '
            f'{", ".join(sorted({c.topic for c in reader.connections}))})',
            file=sys.stderr,
        )
        return EXIT_FAIL
    stop = _Stop()
    rclpy = _init_ros(ros_argv)
    from rclpy.qos import QoSProfile
    from rosgraph_msgs.msg import Clock

    node = rclpy.create_node('glory_mission_player')
    pubs: dict[str, Any] = {}
    try:
        for stored, (out_topic, msgtype, qos, _) in plan.items():
            try:
                cls = msg_class(msgtype)
            except (ImportError, AttributeError, ValueError):
                print(
                    f'mission play: {out_topic}: type {msgtype} not installed; skipped',
                    file=sys.stderr,
                )
                continue
            profile = qos_from_rosbags(qos[0]) if qos else QoSProfile(depth=10)
            pubs[stored] = node.create_publisher(cls, _ns_topic(args.ns, out_topic), profile)
        clock_pub = node.create_publisher(Clock, '/clock', 10) if args.clock else None
        if args.wait_subscribers > 0:
            deadline = time.monotonic() + args.wait_subscribers
            while time.monotonic() < deadline and not stop.event.is_set():
                if all(p.get_subscription_count() > 0 for p in pubs.values()):
                    break
                time.sleep(0.05)
        count = 0
        t_start = time.monotonic()
        while True:
            count += _play_once(reader, store, plan, pubs, clock_pub, args, stop)
            if not args.loop or stop.event.is_set():
                break
        wall = time.monotonic() - t_start
        for p in pubs.values():  # let reliable subscribers get the tail
            p.wait_for_all_acked(_duration(2.0))
        print(f'mission play: {count} messages from {args.bag} in {wall:.2f} s', flush=True)
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        reader.close()


def _duration(seconds: float) -> Any:
    from rclpy.duration import Duration

    return Duration(nanoseconds=int(seconds * 1e9))


def _play_once(
    reader: BagReader,
    store: Any,
    plan: dict,
    pubs: dict,
    clock_pub: Any,
    args: argparse.Namespace,
    stop: _Stop,
) -> int:
    from builtin_interfaces.msg import Time
    from rosgraph_msgs.msg import Clock

    rate = args.rate
    t0_bag: int | None = None
    t0_wall = 0.0
    clock_period = 1.0 / args.clock_hz if clock_pub is not None else None
    next_clock = 0.0
    n = 0

    def publish_clock(bag_ns: int) -> None:
        msg = Clock(clock=Time(sec=bag_ns // 1_000_000_000, nanosec=bag_ns % 1_000_000_000))
        clock_pub.publish(msg)

    for conn, stamp, data in reader.messages(list(pubs)):
        if stop.event.is_set():
            break
        if t0_bag is None:
            t0_bag, t0_wall = stamp, time.monotonic()
        due = t0_wall + (stamp - t0_bag) * 1e-9 / rate
        while True:
            now = time.monotonic()
            if clock_period is not None and now >= next_clock:
                publish_clock(t0_bag + int((now - t0_wall) * rate * 1e9))
                next_clock = now + clock_period
            if now >= due or stop.event.is_set():
                break
            wake = due if clock_period is None else min(due, next_clock)
            time.sleep(max(0.0, min(wake - now, 0.05)))
        if plan[conn.topic][3]:
            data = png_to_image(data, store)
        pubs[conn.topic].publish(bytes(data))
        n += 1
    return n


# --------------------------------------------------------------------------- info / report


def cmd_info(args: argparse.Namespace, _ros: list[str]) -> int:
    summary = summarize(args.bag, verify=not args.fast)  # verify: mcap check + decode all
    print(format_summary(summary))
    return 0


def cmd_report(args: argparse.Namespace, _ros: list[str]) -> int:
    from .report import load_mission, plot_mission
    from .video import VideoError, write_mission_video

    data = load_mission(args.bag)
    start = tuple(args.start) if args.start else None
    metrics = plot_mission(data, args.out, title=args.title, start=start,
                           tolerance=args.tolerance)  # fmt: skip
    print(f'mission report: wrote {args.out}')
    for key, value in metrics.items():
        print(f'  {key}: {value}')
    if args.video:
        try:
            v = write_mission_video(args.bag, args.video)
        except VideoError as exc:
            print(f'mission report: --video: {exc}', file=sys.stderr)
            return 1
        print(f'mission report: wrote {args.video} ({v["codec"]}, {v["frames"]} frames, '
              f'{v["duration_s"]} s, {v["fps"]} fps)')  # fmt: skip
    return 0


# --------------------------------------------------------------------------- CLI


def make_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog='mission.py',
        description='Glory missions: send a goal, record/play/inspect bags, plot a report.',
    )
    sub = p.add_subparsers(dest='command', required=True)

    g = sub.add_parser('goal', help='publish one goal pose like `ros2 topic pub --once`')
    g.add_argument('x', type=float, help='goal x [m] in the frame')
    g.add_argument('y', type=float, help='goal y [m] in the frame')
    g.add_argument('--yaw', type=float, default=0.0, help='goal yaw [rad] (default 0)')
    g.add_argument('--z', type=float, default=0.0, help='goal z [m] (default 0)')
    g.add_argument('--frame', default='map', help='frame_id (default map)')
    g.add_argument('--topic', default='/goal_pose', help='topic (default /goal_pose)')
    g.add_argument(
        '--timeout',
        type=float,
        default=10.0,
        help='seconds to wait for subscribers and their acknowledgement',
    )
    g.add_argument(
        '--subscribers',
        type=int,
        default=1,
        help='wait for this many matching subscribers (default 1)',
    )
    g.add_argument('--ns', default='', help='robot namespace prefixed to the topic')
    g.set_defaults(func=cmd_goal)

    r = sub.add_parser('record', help='record the mission topics into a new rosbag2')
    r.add_argument('out', help='bag directory to create (must not exist)')
    r.add_argument('--topics', nargs='+', help='topics (default: config/mission.yaml)')
    r.add_argument('--all', action='store_true', help='also every other topic that appears')
    r.add_argument('--storage', choices=['mcap', 'sqlite3'], help='default mcap')
    r.add_argument(
        '--images',
        choices=['raw', 'png', 'skip'],
        help='how camera frames are stored (default raw; both lossless)',
    )
    r.add_argument(
        '--compression', choices=['zstd', 'none'],
        help='zstd (default): lossless MCAP chunk compression',
    )  # fmt: skip
    r.add_argument('--image-every', type=int, help='keep every Nth frame (default config)')
    r.add_argument('--duration', type=float, default=0.0, help='stop after S s (0 = never)')
    r.add_argument('--ns', default='', help='robot namespace prefixed to the topics')
    r.set_defaults(func=cmd_record)

    pl = sub.add_parser('play', help='publish a bag with its timing and QoS')
    pl.add_argument('bag')
    pl.add_argument('--rate', type=float, default=1.0, help='speed factor (default 1)')
    pl.add_argument('--topics', nargs='+', help='only these topics (original names)')
    pl.add_argument('--loop', action='store_true', help='play again and again')
    pl.add_argument('--clock', action='store_true', help='publish /clock with the bag time')
    pl.add_argument('--clock-hz', type=float, default=100.0, help='/clock rate (default 100)')
    pl.add_argument(
        '--keep-compressed',
        action='store_true',
        help='publish PNG frames as CompressedImage instead of decoding them',
    )
    pl.add_argument(
        '--wait-subscribers',
        type=float,
        default=0.0,
        help='wait up to S s until every topic has a subscriber before playing',
    )
    pl.add_argument('--ns', default='', help='robot namespace prefixed to the topics')
    pl.add_argument(
        '--no-verify',
        action='store_true',
        help='skip the CRC check of the whole bag before playing',
    )
    pl.set_defaults(func=cmd_play)

    i = sub.add_parser('info', help='topics, types, counts, duration (reads every message)')
    i.add_argument('bag')
    i.add_argument('--fast', action='store_true', help='metadata only, do not read messages')
    i.set_defaults(func=cmd_info)

    rp = sub.add_parser('report', help="plot the paper's Fig. 6/7 layout from a bag")
    rp.add_argument('bag')
    rp.add_argument('--out', required=True, help='PNG file to write')
    rp.add_argument('--title', default='', help='figure title')
    rp.add_argument(
        '--video',
        default='',
        metavar='OUT.mp4',
        help='also write the mission video: H.264 .mp4 (or VP9 .webm) with overlay',
    )
    rp.add_argument(
        '--start',
        type=float,
        nargs=2,
        metavar=('X', 'Y'),
        help='known start point [m] (default: position when the goal came)',
    )
    rp.add_argument('--tolerance', type=float, default=0.02, help='goal tolerance [m]')
    rp.set_defaults(func=cmd_report)
    return p


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    ros_argv: list[str] = []
    if '--ros-args' in argv:
        i = argv.index('--ros-args')
        argv, ros_argv = argv[:i], ['mission.py', *argv[i:]]
    args = make_parser().parse_args(argv)
    try:
        return args.func(args, ros_argv)
    except BagError as exc:
        print(f'mission {args.command}: {exc}', file=sys.stderr)
        return EXIT_BAD
