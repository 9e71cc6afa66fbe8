"""The ``record`` verb: topics of the graph into a new bag until SIGINT/SIGTERM or a duration.

:func:`record` takes an ``argparse.Namespace`` with ros2bag's option names: ``output`` (``-o``;
a new directory, default ``rosbag2_<time>``), ``topics`` (list), ``all_topics`` (``-a``),
``storage`` (``-s mcap|sqlite3``), ``images`` (``raw|jpeg|png|skip``), and the optional
``jpeg_quality``, ``image_every``, ``compression``, ``duration`` [s], ``ns``,
``config_topics`` (no topics given: the mission topics of config/record.yaml). Options left
unset take config/record.yaml's ``record`` section. The subscriptions are
:class:`glory_bag.topic_recorder.TopicRecorder`, the writing :class:`glory_bag.writer.BagRecorder`.
"""

from __future__ import annotations

import argparse
from pathlib import Path
import sys
import time
from typing import Any

from glory_common.arena_names import MAX_ROBOTS, arena_topics, robots_in
from glory_common.session import StopFlag, init_ros, ns_topic

from .cli import fail, load_config, prefix
from .errors import BagError
from .typestore import make_typestore
from .writer import BagRecorder, RecordOptions

DRAIN_QUIET_S = 0.2  # after the stop: record on until nothing arrived for this long
DRAIN_MAX_S = 2.0
REPORT_PERIOD_S = 5.0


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
        'raw (byte for byte), png (lossless CompressedImage), skip; default config/record.yaml',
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
    p.add_argument(
        '--robots',
        type=int,
        default=0,
        metavar='N',
        help='an arena of N robots (1..4): the topics of every robot /robotK, the shared ones '
        '(camera, clock, diagnostics, arena) once',
    )


def add_record_arguments(p: argparse.ArgumentParser) -> None:
    """``ros2 bag record [-o DIR] [TOPIC ...] [-a] [-s mcap|sqlite3] [--images ...]``."""
    p.add_argument('topics', nargs='*', help='topics to record')
    p.add_argument('-o', '--output', help='bag directory to create (default rosbag2_<time>)')
    add_record_options(p)


def record_options(args: argparse.Namespace, cfg: dict) -> RecordOptions:
    """RecordOptions from the arguments, config/record.yaml's ``record`` section for the rest."""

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


def wanted_topics(args: argparse.Namespace, cfg: dict) -> dict[str, tuple[str, str]] | None:
    """Topic -> (type or '', QoS name or '') to subscribe to at once; None: none given.

    Named topics take their type and QoS from the configuration when it lists them; ``-a``
    and ``config_topics`` start from the configured mission topics.
    """
    ns = getattr(args, 'ns', '')
    configured = {t: (v[0], v[1]) for t, v in (cfg.get('topics') or {}).items()}
    named = list(getattr(args, 'topics', None) or [])
    if named:
        base = {t: configured.get(t, ('', '')) for t in named}
    elif getattr(args, 'all_topics', False) or getattr(args, 'config_topics', False):
        base = configured
    else:
        return None
    robots = int(getattr(args, 'robots', 0) or 0)
    if robots:
        return {ns_topic(ns, t): base[_one_robot(t)] for t in arena_topics(base, robots)}
    return {ns_topic(ns, t): v for t, v in base.items()}


def _one_robot(topic: str) -> str:
    """``/robot2/glory/pose`` -> ``/glory/pose`` (a shared topic as it is)."""
    robot = robots_in([topic])
    return topic[len(robot[0]) + 1 :] if robot else topic


def record(args: argparse.Namespace, ros_argv: list[str] | None = None) -> int:
    """Record topics into a new bag until SIGINT/SIGTERM or ``duration``; see the module doc."""
    verb = 'record'
    try:
        cfg = load_config().get('record', {})
        options = record_options(args, cfg)
    except BagError as exc:
        return fail(args, verb, str(exc))
    out = Path(getattr(args, 'output', None) or time.strftime('rosbag2_%Y_%m_%d-%H_%M_%S'))
    if out.exists() or out.is_symlink():
        return fail(args, verb, f'{out} exists already; not touching it (choose a new path)')
    robots = int(getattr(args, 'robots', 0) or 0)
    if not 0 <= robots <= MAX_ROBOTS:
        return fail(args, verb, f'--robots {robots}: an arena has 1..{MAX_ROBOTS} robots')
    topics = wanted_topics(args, cfg)
    if topics is None:
        return fail(args, verb, 'no topics given: name topics or use -a/--all')
    stop = StopFlag()
    try:
        bag = BagRecorder(out, options, make_typestore())
    except BagError as exc:
        return fail(args, verb, str(exc))
    try:
        _record_until_stopped(args, ros_argv, bag, topics, stop)
    finally:
        bag.close()
    tag = prefix(args, verb)
    if bag.error:
        print(f'{tag}: write error (recording went on): {bag.error}', file=sys.stderr)
    for topic, info in sorted(bag.topics.items()):
        dropped = f', {info.dropped} dropped (writer behind)' if info.dropped else ''
        print(f'  {topic}: {info.received} received, {info.written} written{dropped}')
    print(f'{tag}: closed {out}', flush=True)
    return 0


def _record_until_stopped(
    args: argparse.Namespace,
    ros_argv: list[str] | None,
    bag: BagRecorder,
    topics: dict[str, tuple[str, str]],
    stop: StopFlag,
) -> None:
    """The node, the subscriptions and the spin loop; the bag stays open for the caller."""
    from .topic_recorder import TopicRecorder

    rclpy = init_ros(ros_argv or [])
    from rclpy.executors import SingleThreadedExecutor

    node = rclpy.create_node('glory_bag_recorder')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    tag = prefix(args, 'record')
    record_all = bool(getattr(args, 'all_topics', False))
    try:
        rec = TopicRecorder(node, bag, topics, record_all)
        options = bag.options
        images = options.images + (
            f' quality {options.jpeg_quality}' if options.images == 'jpeg' else ''
        )
        print(
            f'{tag}: recording {len(topics) if not record_all else "all"} topics to '
            f'{bag.path} ({options.storage}, compression {options.compression}, images '
            f'{images} every {options.image_every})',
            flush=True,
        )
        print(f'{tag}: ready', flush=True)
        _spin(executor, bag, stop, float(getattr(args, 'duration', 0.0) or 0.0), tag)
        # Drain: what DDS already delivered (acknowledged to its publishers) is recorded.
        quiet_since = time.monotonic()
        drain_end = quiet_since + DRAIN_MAX_S
        seen = rec.received
        while time.monotonic() - quiet_since < DRAIN_QUIET_S and time.monotonic() < drain_end:
            executor.spin_once(timeout_sec=0.02)
            if rec.received != seen:
                seen, quiet_since = rec.received, time.monotonic()
        del rec
    finally:
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        rclpy.try_shutdown()


def _spin(executor: Any, bag: BagRecorder, stop: StopFlag, limit: float, tag: str) -> None:
    """Spin until ``stop`` or ``limit`` s (0 = never), a progress line every 5 s."""
    start = time.monotonic()
    last_report = start
    while not stop.is_set():
        executor.spin_once(timeout_sec=0.1)
        now = time.monotonic()
        if limit and now - start >= limit:
            return
        if now - last_report >= REPORT_PERIOD_S:
            last_report = now
            n = sum(t.received for t in bag.topics.values())
            print(
                f'{tag}: {n} messages on {len(bag.topics)} topics, {bag.pending()} queued',
                flush=True,
            )
