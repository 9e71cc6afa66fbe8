"""The one implementation of record / play / info / reindex, for ``mission.py`` and ``ros2 bag``.

Each verb is a function taking an ``argparse.Namespace`` with ros2bag's option names and
returning an exit code (0 ok, 1 failure such as nothing to play, 2 bad bag or bad arguments;
a bad bag is one line on stderr, never a traceback):

- :func:`record`: ``output`` (``-o``; a new directory), ``topics`` (list), ``all_topics``
  (``-a``), ``storage`` (``-s mcap|sqlite3``), ``images`` (``raw|jpeg|png|skip``), and the
  optional ``jpeg_quality``, ``image_every``, ``compression``, ``duration``, ``ns``,
  ``config_topics`` (no topics given: the mission topics of config/mission.yaml);
- :func:`play`: ``bag_path``, ``rate`` (``-r``), ``clock`` (Hz, 0 = no /clock), ``loop``
  (``-l``), ``topics``, and the optional ``wait_subscribers``, ``keep_compressed``,
  ``no_verify``, ``ns``;
- :func:`info`: ``bag_path`` (optional ``fast``); the text is ros2bag's layout;
- :func:`reindex`: ``bag_path`` (see :mod:`glory_bringup.bag_reindex`).

``add_*_arguments(parser)`` declare exactly those options in ros2bag's syntax, so a ``ros2 bag``
front end is ``add_record_arguments(p)`` + ``record(p.parse_args(...))``. Every message the
tools print starts with ``args.tool`` (default ``mission``) and the verb.
"""

from __future__ import annotations

import argparse
from pathlib import Path
import sys
import time
from typing import Any

import yaml

from . import qos as qos_mod
from .bag import (
    BagError,
    BagReader,
    BagRecorder,
    RecordOptions,
    make_typestore,
    summarize,
    verify_bag,
)
from .bag_images import IMAGE, ImageCodecError, decode_to_image
from .bag_info import format_info
from .resources import config_file
from .ros_session import Stop, duration, init_ros, msg_class, ns_topic

CONFIG = config_file('mission.yaml')
EXIT_FAIL = 1
EXIT_BAD = 2
CLOCK_HZ = 40.0  # ros2bag's --clock without a value


def load_config(path: Path = CONFIG) -> dict:
    """The tools' defaults (config/mission.yaml)."""
    try:
        return yaml.safe_load(path.read_text()) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise BagError(f'{path}: cannot read mission config: {exc}') from None


def _prefix(args: argparse.Namespace, verb: str) -> str:
    return f'{getattr(args, "tool", "mission")} {verb}'


def _fail(args: argparse.Namespace, verb: str, text: str, code: int = EXIT_BAD) -> int:
    print(f'{_prefix(args, verb)}: {text}', file=sys.stderr, flush=True)
    return code


def _positive(text: str) -> float:
    value = float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f'{text}: must be > 0')
    return value


# --------------------------------------------------------------------------- arguments


def add_record_options(p: argparse.ArgumentParser) -> None:
    """The record options both front ends share (everything but the output and topic list)."""
    p.add_argument(
        '-a',
        '--all',
        dest='all_topics',
        action='store_true',
        help='record every topic that appears (with the mission topics at once)',
    )
    p.add_argument('-s', '--storage', choices=['mcap', 'sqlite3'], help='default mcap')
    p.add_argument(
        '--images',
        choices=['jpeg', 'raw', 'png', 'skip'],
        help='camera frames: jpeg (sensor_msgs/CompressedImage on <topic>/compressed, lossy), '
        'raw (byte for byte), png (lossless CompressedImage), skip; default config/mission.yaml',
    )
    p.add_argument(
        '--jpeg-quality',
        type=int,
        metavar='Q',
        help='JPEG quality 1..100 for --images jpeg (default config)',
    )
    p.add_argument(
        '--compression',
        choices=['zstd', 'none'],
        help='zstd (default): lossless MCAP chunk compression',
    )
    p.add_argument(
        '--image-every', type=int, metavar='N', help='keep every Nth frame (default config)'
    )
    p.add_argument('--duration', type=float, default=0.0, help='stop after S s (0 = never)')
    p.add_argument('--ns', default='', help='robot namespace prefixed to the topics')


def add_record_arguments(p: argparse.ArgumentParser) -> None:
    """``ros2 bag record [-o DIR] [TOPIC ...] [-a] [-s mcap|sqlite3] [--images ...]``."""
    p.add_argument('topics', nargs='*', help='topics to record')
    p.add_argument('-o', '--output', help='bag directory to create (default rosbag2_<time>)')
    add_record_options(p)


def add_play_options(p: argparse.ArgumentParser) -> None:
    """``-r/--rate``, ``--clock [HZ]``, ``-l/--loop``, ``--topics`` and Glory's extras."""
    p.add_argument('-r', '--rate', type=_positive, default=1.0, help='speed factor (default 1)')
    p.add_argument('--topics', nargs='+', help='only these topics (original names)')
    p.add_argument('-l', '--loop', action='store_true', help='play again and again')
    p.add_argument(
        '--clock',
        type=_positive,
        nargs='?',
        const=CLOCK_HZ,
        default=0.0,
        metavar='HZ',
        help=f'publish /clock with the bag time at HZ (default '
        f'{CLOCK_HZ:g} when given without a value)',
    )
    p.add_argument(
        '--keep-compressed',
        action='store_true',
        help='publish JPEG/PNG frames as CompressedImage instead of decoding them',
    )
    p.add_argument(
        '--wait-subscribers',
        type=float,
        default=0.0,
        metavar='S',
        help='wait up to S s until every topic has a subscriber before playing',
    )
    p.add_argument('--ns', default='', help='robot namespace prefixed to the topics')
    p.add_argument(
        '--no-verify', action='store_true', help='skip the check of the whole bag before playing'
    )


def add_play_arguments(p: argparse.ArgumentParser) -> None:
    """``ros2 bag play BAG [-r RATE] [--clock [HZ]] [-l] [--topics ...]``."""
    p.add_argument('bag_path', metavar='BAG', help='bag directory (or storage file)')
    add_play_options(p)


def add_info_arguments(p: argparse.ArgumentParser) -> None:
    """``ros2 bag info BAG [--fast]``."""
    p.add_argument('bag_path', metavar='BAG', help='bag directory (or storage file)')
    p.add_argument('--fast', action='store_true', help='metadata only, do not read messages')


def add_reindex_arguments(p: argparse.ArgumentParser) -> None:
    """``ros2 bag reindex BAG``."""
    p.add_argument('bag_path', metavar='BAG', help='bag directory of an unclosed recording')


# --------------------------------------------------------------------------- record


def record_options(args: argparse.Namespace, cfg: dict) -> RecordOptions:
    """RecordOptions from the arguments, config/mission.yaml's ``record`` section for the rest."""

    def pick(name: str, default: Any) -> Any:
        value = getattr(args, name, None)
        return value if value not in (None, '') else cfg.get(name, default)

    return RecordOptions(
        storage=pick('storage', 'mcap'),
        images=pick('images', 'jpeg'),
        image_every=int(pick('image_every', 1)),
        jpeg_quality=int(pick('jpeg_quality', 90)),
        png_level=int(cfg.get('png_level', 1)),
        compression=pick('compression', 'zstd'),
        max_pending_images=int(cfg.get('max_pending_images', 32)),
    )


def record(args: argparse.Namespace, ros_argv: list[str] | None = None) -> int:
    """Record topics into a new bag until SIGINT/SIGTERM or ``duration``; see the module doc."""
    verb = 'record'
    try:
        cfg = load_config().get('record', {})
        options = record_options(args, cfg)
    except BagError as exc:
        return _fail(args, verb, str(exc))
    output = getattr(args, 'output', None) or time.strftime('rosbag2_%Y_%m_%d-%H_%M_%S')
    out = Path(output)
    if out.exists() or out.is_symlink():
        return _fail(args, verb, f'{out} exists already; not touching it (choose a new path)')
    ns = getattr(args, 'ns', '')
    record_all = bool(getattr(args, 'all_topics', False))
    configured = {t: (v[0], v[1]) for t, v in (cfg.get('topics') or {}).items()}
    wanted = list(getattr(args, 'topics', None) or [])
    if wanted:
        topics = {ns_topic(ns, t): configured.get(t, ('', '')) for t in wanted}
    elif record_all or getattr(args, 'config_topics', False):
        topics = {ns_topic(ns, t): v for t, v in configured.items()}
    else:
        return _fail(args, verb, 'no topics given: name topics or use -a/--all')
    store = make_typestore()
    stop = Stop()
    try:
        bag = BagRecorder(out, options, store)
    except BagError as exc:
        return _fail(args, verb, str(exc))
    from .topic_recorder import Recorder

    rclpy = init_ros(ros_argv)
    from rclpy.executors import SingleThreadedExecutor

    node = rclpy.create_node('glory_bag_recorder')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    prefix = _prefix(args, verb)
    limit = float(getattr(args, 'duration', 0.0) or 0.0)
    try:
        rec = Recorder(node, bag, topics, record_all)
        images = options.images + (
            f' quality {options.jpeg_quality}' if options.images == 'jpeg' else ''
        )
        print(
            f'{prefix}: recording {len(topics) if not record_all else "all"} topics to '
            f'{out} ({options.storage}, compression {options.compression}, images '
            f'{images} every {options.image_every})',
            flush=True,
        )
        print(f'{prefix}: ready', flush=True)
        start = time.monotonic()
        last_report = start
        while not stop.event.is_set():
            executor.spin_once(timeout_sec=0.1)
            now = time.monotonic()
            if limit and now - start >= limit:
                break
            if now - last_report >= 5.0:
                last_report = now
                n = sum(t.received for t in bag.topics.values())
                print(
                    f'{prefix}: {n} messages on {len(bag.topics)} topics, {bag.pending()} queued',
                    flush=True,
                )
        # Drain: what DDS already delivered (acknowledged to its publishers) is recorded.
        quiet_since = time.monotonic()
        drain_end = quiet_since + 2.0
        seen = rec.received
        while time.monotonic() - quiet_since < 0.2 and time.monotonic() < drain_end:
            executor.spin_once(timeout_sec=0.02)
            if rec.received != seen:
                seen, quiet_since = rec.received, time.monotonic()
        del rec
    finally:
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        rclpy.try_shutdown()
        bag.close()
    if bag.error:
        print(f'{prefix}: write error (recording went on): {bag.error}', file=sys.stderr)
    for topic, info in sorted(bag.topics.items()):
        dropped = f', {info.dropped} dropped (writer behind)' if info.dropped else ''
        print(f'  {topic}: {info.received} received, {info.written} written{dropped}')
    print(f'{prefix}: closed {out}', flush=True)
    return 0


# --------------------------------------------------------------------------- play


def play(args: argparse.Namespace, ros_argv: list[str] | None = None) -> int:
    """Publish a bag with its timing and QoS; see the module doc."""
    verb = 'play'
    try:
        return _play(args, ros_argv)
    except BagError as exc:
        return _fail(args, verb, str(exc))


def _play(args: argparse.Namespace, ros_argv: list[str] | None) -> int:
    store = make_typestore()
    path = args.bag_path
    if not getattr(args, 'no_verify', False):
        verify_bag(path, store)  # a corrupt bag is refused before anything is published
    reader = BagReader(path, store)
    codecs = reader.compressed_images()  # stored topic -> (original topic, codec)
    wanted = set(args.topics) if getattr(args, 'topics', None) else None
    keep = getattr(args, 'keep_compressed', False)
    plan: dict[str, tuple[str, str, Any, bool]] = {}  # stored topic -> (out, type, qos, decode)
    for conn in reader.connections:
        decode = conn.topic in codecs and not keep
        out_topic = codecs[conn.topic][0] if decode else conn.topic
        if wanted is not None and out_topic not in wanted and conn.topic not in wanted:
            continue
        qos = list(getattr(conn.ext, 'offered_qos_profiles', []) or [])
        plan[conn.topic] = (out_topic, IMAGE if decode else conn.msgtype, qos, decode)
    if not plan:
        reader.close()
        names = ', '.join(sorted({c.topic for c in reader.connections}))
        return _fail(args, 'play', f'nothing to play from {path} (topics: {names})', EXIT_FAIL)
    stop = Stop()
    ns = getattr(args, 'ns', '')
    rclpy = init_ros(ros_argv)
    from rclpy.qos import QoSProfile
    from rosgraph_msgs.msg import Clock

    node = rclpy.create_node('glory_bag_player')
    pubs: dict[str, Any] = {}
    try:
        for stored, (out_topic, msgtype, qos, _) in plan.items():
            try:
                cls = msg_class(msgtype)
            except (ImportError, AttributeError, ValueError):
                print(
                    f'{_prefix(args, "play")}: {out_topic}: type {msgtype} not installed; skipped',
                    file=sys.stderr,
                )
                continue
            profile = qos_mod.from_rosbags(qos[0]) if qos else QoSProfile(depth=10)
            pubs[stored] = node.create_publisher(cls, ns_topic(ns, out_topic), profile)
        clock_hz = float(getattr(args, 'clock', 0.0) or 0.0)
        clock_pub = node.create_publisher(Clock, '/clock', 10) if clock_hz > 0 else None
        wait = float(getattr(args, 'wait_subscribers', 0.0) or 0.0)
        if wait > 0:
            deadline = time.monotonic() + wait
            while time.monotonic() < deadline and not stop.event.is_set():
                if all(p.get_subscription_count() > 0 for p in pubs.values()):
                    break
                time.sleep(0.05)
        count = 0
        t_start = time.monotonic()
        while True:
            count += _play_once(reader, store, plan, pubs, clock_pub, clock_hz, args.rate, stop)
            if not getattr(args, 'loop', False) or stop.event.is_set():
                break
        wall = time.monotonic() - t_start
        for p in pubs.values():  # let reliable subscribers get the tail
            p.wait_for_all_acked(duration(2.0))
        print(f'{_prefix(args, "play")}: {count} messages from {path} in {wall:.2f} s', flush=True)
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        reader.close()


def _play_once(
    reader: BagReader,
    store: Any,
    plan: dict,
    pubs: dict,
    clock_pub: Any,
    clock_hz: float,
    rate: float,
    stop: Stop,
) -> int:
    from builtin_interfaces.msg import Time
    from rosgraph_msgs.msg import Clock

    t0_bag: int | None = None
    t0_wall = 0.0
    clock_period = 1.0 / clock_hz if clock_pub is not None else None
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
            try:
                data = decode_to_image(data, store)
            except ImageCodecError as exc:
                raise BagError(f'{reader.path}: {conn.topic} at {stamp} ns: {exc}') from None
        pubs[conn.topic].publish(bytes(data))
        n += 1
    return n


# --------------------------------------------------------------------------- info / reindex


def info(args: argparse.Namespace, _ros_argv: list[str] | None = None) -> int:
    """Print the bag's summary in ros2bag's layout (every message read unless ``fast``)."""
    try:
        summary = summarize(args.bag_path, verify=not getattr(args, 'fast', False))
    except BagError as exc:
        return _fail(args, 'info', str(exc))
    print(format_info(summary), flush=True)
    return 0


def reindex(args: argparse.Namespace, _ros_argv: list[str] | None = None) -> int:
    """Recover an unclosed MCAP recording; see :mod:`glory_bringup.bag_reindex`."""
    from .bag_reindex import reindex_bag

    try:
        result = reindex_bag(args.bag_path)
    except BagError as exc:
        return _fail(args, 'reindex', str(exc))
    for line in result.report_lines():
        print(f'{_prefix(args, "reindex")}: {line}', flush=True)
    return 0
