"""The ``play`` verb: a bag published with its timing and its recorded QoS.

:func:`play` takes an ``argparse.Namespace`` with ros2bag's option names: ``bag_path``,
``rate`` (``-r``), ``clock`` (Hz, 0 = no /clock), ``loop`` (``-l``), ``topics``, and the
optional ``wait_subscribers`` [s], ``keep_compressed``, ``no_verify``, ``ns``. The whole bag is
checked first (:func:`glory_bag.info.verify_bag`), so a corrupt bag is refused before anything
is published; JPEG/PNG frames are published as the ``sensor_msgs/msg/Image`` they were
recorded from (:mod:`glory_bag.images`) unless ``keep_compressed``. A message is never
published ahead of its recorded offset (divided by ``rate``).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
import sys
import time
from typing import Any

from glory_common.session import (
    MessageTypeError,
    StopFlag,
    duration,
    init_ros,
    message_class,
    ns_topic,
)

from . import qos as qos_mod
from .cli import EXIT_FAIL, fail, positive, prefix
from .errors import BagError
from .images import IMAGE, ImageCodecError, decode_to_image
from .info import verify_bag
from .reader import BagReader
from .typestore import make_typestore

CLOCK_HZ = 40.0  # ros2bag's --clock without a value
ACK_WAIT_S = 2.0  # at the end: reliable subscribers get the tail


@dataclass(frozen=True)
class PlayedTopic:
    """How one stored topic is played: where, as which type, with which QoS, decoded or not."""

    out_topic: str
    msgtype: str
    qos: tuple
    decode: bool  # a compressed frame published as the Image it was recorded from


def add_play_options(p: argparse.ArgumentParser) -> None:
    """``-r/--rate``, ``--clock [HZ]``, ``-l/--loop``, ``--topics`` and Glory's extras."""
    p.add_argument('-r', '--rate', type=positive, default=1.0, help='speed factor (default 1)')
    p.add_argument('--topics', nargs='+', help='only these topics (original names)')
    p.add_argument('-l', '--loop', action='store_true', help='play again and again')
    p.add_argument(
        '--clock',
        type=positive,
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


def play(args: argparse.Namespace, ros_argv: list[str] | None = None) -> int:
    """Publish a bag with its timing and QoS; see the module doc."""
    try:
        return _play(args, ros_argv)
    except BagError as exc:
        return fail(args, 'play', str(exc))


def play_plan(reader: BagReader, args: argparse.Namespace) -> dict[str, PlayedTopic]:
    """Stored topic -> how it is played, for the topics ``args.topics`` selects (all: None).

    A topic is selected by its original name or by its stored one (``<topic>/compressed``).
    """
    codecs = reader.compressed_images()  # stored topic -> (original topic, codec)
    wanted = set(args.topics) if getattr(args, 'topics', None) else None
    keep = getattr(args, 'keep_compressed', False)
    plan: dict[str, PlayedTopic] = {}
    for conn in reader.connections:
        decode = conn.topic in codecs and not keep
        out_topic = codecs[conn.topic][0] if decode else conn.topic
        if wanted is not None and out_topic not in wanted and conn.topic not in wanted:
            continue
        qos = tuple(getattr(conn.ext, 'offered_qos_profiles', []) or [])
        plan[conn.topic] = PlayedTopic(out_topic, IMAGE if decode else conn.msgtype, qos, decode)
    return plan


def _play(args: argparse.Namespace, ros_argv: list[str] | None) -> int:
    store = make_typestore()
    path = args.bag_path
    if not getattr(args, 'no_verify', False):
        verify_bag(path, store)  # a corrupt bag is refused before anything is published
    reader = BagReader(path, store)
    plan = play_plan(reader, args)
    if not plan:
        reader.close()
        names = ', '.join(sorted({c.topic for c in reader.connections}))
        return fail(args, 'play', f'nothing to play from {path} (topics: {names})', EXIT_FAIL)
    stop = StopFlag()
    rclpy = init_ros(ros_argv or [])
    from rosgraph_msgs.msg import Clock

    node = rclpy.create_node('glory_bag_player')
    try:
        pubs = _publishers(node, plan, getattr(args, 'ns', ''), prefix(args, 'play'))
        clock_hz = float(getattr(args, 'clock', 0.0) or 0.0)
        clock_pub = node.create_publisher(Clock, '/clock', 10) if clock_hz > 0 else None
        _wait_subscribers(pubs, float(getattr(args, 'wait_subscribers', 0.0) or 0.0), stop)
        count = 0
        t_start = time.monotonic()
        delay = float(getattr(args, 'delay', 0.0) or 0.0)  # -d/--delay: before each loop
        while True:
            if delay > 0 and stop.event.wait(delay):
                break
            count += _play_once(reader, store, plan, pubs, clock_pub, clock_hz, args.rate, stop)
            if not getattr(args, 'loop', False) or stop.is_set():
                break
        wall = time.monotonic() - t_start
        for p in pubs.values():  # let reliable subscribers get the tail
            p.wait_for_all_acked(duration(ACK_WAIT_S))
        print(f'{prefix(args, "play")}: {count} messages from {path} in {wall:.2f} s', flush=True)
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        reader.close()


def _publishers(node: Any, plan: dict[str, PlayedTopic], ns: str, tag: str) -> dict[str, Any]:
    """Stored topic -> publisher with the recorded QoS (a type not installed: skipped, said)."""
    from rclpy.qos import QoSProfile

    pubs: dict[str, Any] = {}
    for stored, topic in plan.items():
        try:
            cls = message_class(topic.msgtype)
        except MessageTypeError:
            print(
                f'{tag}: {topic.out_topic}: type {topic.msgtype} not installed; skipped',
                file=sys.stderr,
            )
            continue
        profile = qos_mod.from_rosbags(topic.qos[0]) if topic.qos else QoSProfile(depth=10)
        pubs[stored] = node.create_publisher(cls, ns_topic(ns, topic.out_topic), profile)
    return pubs


def _wait_subscribers(pubs: dict[str, Any], wait: float, stop: StopFlag) -> None:
    """Up to ``wait`` s until every publisher has a subscriber (0: do not wait)."""
    deadline = time.monotonic() + wait
    while wait > 0 and time.monotonic() < deadline and not stop.is_set():
        if all(p.get_subscription_count() > 0 for p in pubs.values()):
            return
        time.sleep(0.05)


def _play_once(
    reader: BagReader,
    store: Any,
    plan: dict[str, PlayedTopic],
    pubs: dict[str, Any],
    clock_pub: Any,
    clock_hz: float,
    rate: float,
    stop: StopFlag,
) -> int:
    """Publish the bag once in log-time order at ``rate``, /clock at ``clock_hz``; the count."""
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
        if stop.is_set():
            break
        if t0_bag is None:
            t0_bag, t0_wall = stamp, time.monotonic()
        due = t0_wall + (stamp - t0_bag) * 1e-9 / rate
        while True:
            now = time.monotonic()
            if clock_period is not None and now >= next_clock:
                publish_clock(t0_bag + int((now - t0_wall) * rate * 1e9))
                next_clock = now + clock_period
            if now >= due or stop.is_set():
                break
            wake = due if clock_period is None else min(due, next_clock)
            time.sleep(max(0.0, min(wake - now, 0.05)))
        if plan[conn.topic].decode:
            try:
                data = decode_to_image(data, store)
            except ImageCodecError as exc:
                raise BagError(f'{reader.path}: {conn.topic} at {stamp} ns: {exc}') from None
        pubs[conn.topic].publish(bytes(data))
        n += 1
    return n
