"""``ros2 bag info``'s text for a :class:`glory_bringup.bag.BagSummary` (no rclpy)."""

from __future__ import annotations

import time

from .bag import BagSummary


def _size(n: int) -> str:
    """ros2bag's file size: B, KiB, MiB, GiB, TiB with one decimal."""
    value = float(n)
    for unit in ('B', 'KiB', 'MiB', 'GiB'):
        if value < 1024 or unit == 'GiB':
            break
        value /= 1024
    return f'{int(value)} B' if unit == 'B' else f'{value:.1f} {unit}'


def _when(ns: int) -> str:
    """ros2bag's time: 'Dec 15 2026 09:34:23.123456789 (1765791263.123456789)', local time."""
    sec, frac = divmod(int(ns), 1_000_000_000)
    wall = time.strftime('%b %e %Y %H:%M:%S', time.localtime(sec))
    return f'{wall}.{frac:09d} ({sec}.{frac:09d})'


def format_info(summary: BagSummary) -> str:
    """``ros2 bag info``'s layout; then the compressed camera topics and what was checked."""
    label = 18  # ros2bag pads every label to 19 columns
    lines = [
        f'{"Files:":<{label}} ' + f'\n{"":<{label}} '.join(summary.files or ('',)),
        f'{"Bag size:":<{label}} {_size(summary.size_bytes)}',
        f'{"Storage id:":<{label}} {summary.storage}',
        f'{"ROS Distro:":<{label}} {summary.ros_distro}',
        f'{"Duration:":<{label}} {summary.duration:.9f}s',
        f'{"Start:":<{label}} {_when(summary.start_ns)}',
        f'{"End:":<{label}} {_when(summary.end_ns)}',
        f'{"Messages:":<{label}} {summary.message_count}',
    ]
    rows = [
        f'Topic: {t.topic} | Type: {t.msgtype} | Count: {t.count} | '
        f'Serialization Format: {t.serialization_format}'
        for t in summary.topics
    ]
    first = 'Topic information: '
    lines.append(first + f'\n{"":<{len(first)}}'.join(rows or ['']))
    lines.append(f'{"Services:":<{label}} 0')
    lines.append('Service information: ')
    for stored, (original, codec) in sorted(summary.compressed_images.items()):
        kind = 'lossless PNG' if codec == 'png' else 'JPEG'
        lines.append(
            f'{"Images:":<{label}} {stored} = {kind} frames of {original} '
            '(play publishes them as sensor_msgs/msg/Image)'
        )
    if summary.verified:
        lines.append(f'{"Checked:":<{label}} every message read and decoded')
    return '\n'.join(lines)
