#!/usr/bin/env python3
"""Benchmark of the arena tracker (issue 26): cost per frame with 1 and 3 balls, and identity
swaps, unidentified frames and position RMS over seeded crossing sequences.

Cost: one thread (OpenCV and BLAS limited to one), 800x600 frames from glory_sim.render with
noise 3 and a 3x3 blur (bench_vision's), the balls of ``crossing_paths`` (two pass 2R + 5 cm
apart; with 1 ball only the first); CPU time of ``ArenaTracker.process`` per frame, median and
p95, and the one-ball ``Tracker`` and an arena of robot1 alone on the 1-ball frames for
reference (``glory_testing.arena_runs.tracker_cost``, bench_vision's arena case: the four
trackers take each frame in turn, each frame's least CPU time over 3 repeats, so that the
ratios do not depend on the machine's spells), and 3 balls against each. Rendering is
not timed. ``--full-search-period 1``: the whole frame searched every frame (before issue 26
phase B); ``--appearance-period 1``: every ball's stripes looked at every frame (before the
continuity rule).
Identity: ``--k`` seeded sequences of ``--frames`` frames, 3 robots, two on crossing paths
whose closest approach is 2R + 5 cm, under noise 3 + blur 3 and under the renderer's noisiest
options (noise 8, blur 5, gain 0.4); swaps (frames where a robot's position or detection is
another ball's; must be 0), frames with an unidentified detection, TRACKING robot-frames and
the position RMS of the TRACKING robots against the truth.
Run under nice: nice .venv/bin/python bench/bench_arena_tracker.py [--k 10] [--frames 60]
"""

import os

os.environ.setdefault('OMP_NUM_THREADS', '1')
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

import argparse  # noqa: E402
from dataclasses import replace  # noqa: E402

import cv2  # noqa: E402
from glory_sim.render import OverheadRenderer, RenderOptions  # noqa: E402
from glory_testing.arena_runs import (  # noqa: E402
    cost_ratios,
    crossing_paths,
    render_run,
    score_run,
    tracker_cost,
)
from glory_vision.arena_balls import load_arena_balls  # noqa: E402
from glory_vision.arena_tracker import ArenaTracker, ArenaTrackerOptions  # noqa: E402
from glory_vision.camera import load_camera  # noqa: E402
import numpy as np  # noqa: E402

MILD = RenderOptions(noise_std=3.0, blur_ksize=3)
NOISY = RenderOptions(noise_std=8.0, blur_ksize=5, gain=0.4, seed=3)
FPS = 30.0


def cost(cam, arena, n_frames, seeds, options):
    rows = tracker_cost(cam, arena, n_frames, seeds, MILD, options)
    print('| tracker | frames | CPU ms median | p95 |')
    print('|---|---|---|---|')
    for name, ms in rows.items():
        print(f'| {name} | {ms.size} | {np.median(ms):.2f} | {np.percentile(ms, 95):.2f} |')
    for line in cost_ratios(rows):
        print(line)


def identity(cam, arena, k, n_frames, options):
    three = list(arena.appearances)
    print('| options | runs | swaps | unidentified frames | TRACKING robot-frames | RMS mm |')
    print('|---|---|---|---|---|---|')
    for name, opt in (('noise 3 + blur 3', MILD), ('noise 8 + blur 5 + gain 0.4', NOISY)):
        swaps = unid = tracking = total = 0
        errors = []
        for seed in range(100, 100 + k):
            c = crossing_paths(seed, n_frames=n_frames, n_balls=3)
            rend = OverheadRenderer(cam, three[0], replace(opt, seed=seed))
            s = score_run(
                ArenaTracker(cam, arena, options), render_run(rend, three, c, seed), c, FPS
            )
            swaps, unid = swaps + s.swaps, unid + s.unidentified_frames
            tracking, total = tracking + s.tracking, total + s.robot_frames
            errors.append(s.errors)
        if not errors:
            continue
        e = np.concatenate(errors)
        rms = 1e3 * float(np.sqrt(np.mean(e**2)))
        print(
            f'| {name} | {k} x {n_frames} frames | {swaps} | {unid} | {tracking}/{total} | '
            f'{rms:.2f} |'
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        '--k', type=int, default=10, help='seeded crossing sequences (0: no identity figures)'
    )
    ap.add_argument('--frames', type=int, default=60, help='frames per sequence')
    ap.add_argument(
        '--cost-seeds', type=int, default=3, help='sequences timed (0: no cost figures)'
    )
    ap.add_argument(
        '--full-search-period',
        type=int,
        default=ArenaTrackerOptions().full_search_period,
        help='frames between full searches while every robot is found (1: every frame)',
    )
    ap.add_argument(
        '--appearance-period',
        type=int,
        default=ArenaTrackerOptions().appearance_period,
        help="frames a robot's own ball is kept by continuity before its stripes are looked "
        'at again (1: every frame, as before)',
    )
    args = ap.parse_args()
    cv2.setNumThreads(1)
    cam = load_camera()
    arena = load_arena_balls().first(3)
    options = ArenaTrackerOptions(
        full_search_period=args.full_search_period, appearance_period=args.appearance_period
    )
    if args.cost_seeds > 0:
        cost(cam, arena, args.frames, range(args.cost_seeds), options)
    if args.k > 0:
        identity(cam, arena, args.k, args.frames, options)


if __name__ == '__main__':
    main()
