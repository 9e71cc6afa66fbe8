#!/usr/bin/env python3
"""Benchmark of the arena tracker (issue 26): cost per frame with 1 and 3 balls, and identity
swaps, unidentified frames and position RMS over seeded crossing sequences.

Cost: one thread (OpenCV and BLAS limited to one), 800x600 frames from glory_sim.render with
noise 3 and a 3x3 blur (bench_vision's), the balls of ``crossing_paths`` (two pass 2R + 5 cm
apart; with 1 ball only the first); CPU time of ``ArenaTracker.process`` per frame, median and
p95, and the one-ball ``Tracker`` on the 1-ball frames for reference. Rendering is not timed.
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
import time  # noqa: E402

import cv2  # noqa: E402
from glory_sim.render import OverheadRenderer, RenderOptions  # noqa: E402
from glory_testing.arena_runs import crossing_paths, render_run, score_run  # noqa: E402
from glory_vision.arena_balls import load_arena_balls  # noqa: E402
from glory_vision.arena_tracker import ArenaTracker  # noqa: E402
from glory_vision.camera import load_camera  # noqa: E402
from glory_vision.tracker import Tracker  # noqa: E402
import numpy as np  # noqa: E402

MILD = RenderOptions(noise_std=3.0, blur_ksize=3)
NOISY = RenderOptions(noise_std=8.0, blur_ksize=5, gain=0.4, seed=3)
FPS = 30.0


def cpu_ms(fn, frames):
    """CPU ms of fn(frame, stamp) per frame, in order (a tracker keeps its state)."""
    out = []
    for f, img in enumerate(frames):
        t0 = time.thread_time()
        fn(img, f / FPS)
        out.append(1e3 * (time.thread_time() - t0))
    return np.array(out)


def cost(cam, arena, n_frames, seeds):
    three = list(arena.appearances)
    rows = {'arena tracker, 1 ball': [], 'arena tracker, 3 balls': [], 'one-ball Tracker': []}
    for seed in seeds:
        c = crossing_paths(seed, n_frames=n_frames, n_balls=3)
        one = render_run(OverheadRenderer(cam, three[0], MILD), three[:1], c[:, :1], seed)
        many = render_run(OverheadRenderer(cam, three[0], MILD), three, c, seed)
        rows['arena tracker, 1 ball'].append(cpu_ms(ArenaTracker(cam, arena).process, one))
        rows['arena tracker, 3 balls'].append(cpu_ms(ArenaTracker(cam, arena).process, many))
        rows['one-ball Tracker'].append(cpu_ms(Tracker(cam, three[0]).process, one))
    print('| tracker | frames | CPU ms median | p95 |')
    print('|---|---|---|---|')
    med = {}
    for name, runs in rows.items():
        ms = np.concatenate(runs)
        med[name] = float(np.median(ms))
        print(f'| {name} | {ms.size} | {med[name]:.2f} | {np.percentile(ms, 95):.2f} |')
    ratio = med['arena tracker, 3 balls'] / med['arena tracker, 1 ball']
    print(f'3 balls / 1 ball (medians): {ratio:.2f} (target <= 1.5)')


def identity(cam, arena, k, n_frames):
    three = list(arena.appearances)
    print('| options | runs | swaps | unidentified frames | TRACKING robot-frames | RMS mm |')
    print('|---|---|---|---|---|---|')
    for name, opt in (('noise 3 + blur 3', MILD), ('noise 8 + blur 5 + gain 0.4', NOISY)):
        swaps = unid = tracking = total = 0
        errors = []
        for seed in range(100, 100 + k):
            c = crossing_paths(seed, n_frames=n_frames, n_balls=3)
            rend = OverheadRenderer(cam, three[0], replace(opt, seed=seed))
            s = score_run(ArenaTracker(cam, arena), render_run(rend, three, c, seed), c, FPS)
            swaps, unid = swaps + s.swaps, unid + s.unidentified_frames
            tracking, total = tracking + s.tracking, total + s.robot_frames
            errors.append(s.errors)
        e = np.concatenate(errors)
        rms = 1e3 * float(np.sqrt(np.mean(e**2)))
        print(
            f'| {name} | {k} x {n_frames} frames | {swaps} | {unid} | {tracking}/{total} | '
            f'{rms:.2f} |'
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--k', type=int, default=10, help='seeded crossing sequences')
    ap.add_argument('--frames', type=int, default=60, help='frames per sequence')
    ap.add_argument('--cost-seeds', type=int, default=3, help='sequences timed')
    args = ap.parse_args()
    cv2.setNumThreads(1)
    cam = load_camera()
    arena = load_arena_balls().first(3)
    cost(cam, arena, args.frames, range(args.cost_seeds))
    identity(cam, arena, args.k, args.frames)


if __name__ == '__main__':
    main()
