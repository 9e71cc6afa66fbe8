"""``mission.py report BAG --out PNG [--title T] [--start X Y] [--tolerance M] [--video MP4]
[--robot robotK]``.

The figure and the metrics are :mod:`glory_bringup.report` (no rclpy).
"""

from __future__ import annotations

import argparse
import sys


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser('report', help="plot the paper's Fig. 6/7 layout from a bag")
    p.add_argument('bag')
    p.add_argument('--out', required=True, help='PNG file to write')
    p.add_argument('--title', default='', help='figure title')
    p.add_argument(
        '--video',
        default='',
        metavar='OUT.mp4',
        help='also write the mission video: H.264 .mp4 (or VP9 .webm) with overlay',
    )
    p.add_argument(
        '--start',
        type=float,
        nargs=2,
        metavar=('X', 'Y'),
        help='known start point [m] (default: position when the goal came)',
    )
    p.add_argument('--tolerance', type=float, default=0.02, help='goal tolerance [m]')
    p.add_argument(
        '--robot',
        default='',
        metavar='robotK',
        help='an arena bag: report this robot (its topics under /robotK; default: a one-robot '
        'bag)',
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace, _ros_argv: list[str]) -> int:
    from ..report import load_mission, plot_mission
    from ..video import VideoError, write_mission_video

    data = load_mission(args.bag, args.robot)
    start = tuple(args.start) if args.start else None
    metrics = plot_mission(data, args.out, title=args.title, start=start, tolerance=args.tolerance)
    print(f'mission report: wrote {args.out}')
    for key, value in metrics.items():
        if key != 'goals':
            print(f'  {key}: {value}')
    for k, goal in enumerate(metrics.get('goals', []), 1):
        print(f'  goal {k}: ' + ', '.join(f'{key} {value}' for key, value in goal.items()))
    if args.video:
        try:
            v = write_mission_video(args.bag, args.video, robot=data.robot)
        except VideoError as exc:
            print(f'mission report: --video: {exc}', file=sys.stderr)
            return 1
        print(
            f'mission report: wrote {args.video} ({v["codec"]}, {v["frames"]} frames, '
            f'{v["duration_s"]} s, {v["fps"]} fps)'
        )
    return 0
