#!/usr/bin/env python3
"""Benchmark of the arena renderer (issue 26): cost per frame with 1, 3 and 4 balls, and how
far apart the robots' stripe hues are in rendered frames.

Cost: one thread (OpenCV and BLAS limited to one), 800x600, the balls rolling and turning
along crossing paths over the floor, median and p95 ms per frame over ``--frames`` frames,
wall and CPU time (the process's: on a loaded machine the wall time is mostly waiting).
Hue: ``--scenes`` frames of the four appearances of config/arena_balls.yaml at random spots
and orientations; per robot, the circular mean and spread of its disc's stripe pixels' hue,
the share of them nearest its own stripe hue (among the 4 and among robots 1..3), and the
smallest distance between two robots' mean hues.
Run under nice: nice .venv/bin/python bench/bench_render_arena.py [--frames N] [--scenes N]
"""

import os

os.environ.setdefault('OMP_NUM_THREADS', '1')
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

import argparse  # noqa: E402
import math  # noqa: E402
import time  # noqa: E402

import cv2  # noqa: E402
from glory_common.rotations import quat_wxyz_to_matrix  # noqa: E402
from glory_sim.render import OverheadRenderer, RenderOptions, SceneBall  # noqa: E402
from glory_testing.arena_look import disc_mask, stripe_hues, stripe_shares  # noqa: E402
from glory_vision.arena_balls import (  # noqa: E402
    chroma,
    hue_deg,
    hue_distance_deg,
    load_arena_balls,
)
from glory_vision.camera import load_camera  # noqa: E402
import numpy as np  # noqa: E402

R = 0.29
# (start, end) of each ball's path, m: crossing in the middle of the mission area
PATHS = [((0.0, 0.0), (1.6, 2.4)), ((1.6, 0.0), (0.0, 2.4)), ((0.8, -0.2), (0.8, 2.6))]
PATHS.append(((-0.2, 1.2), (1.8, 1.2)))
COST_LOOKS = {'default options': RenderOptions(), 'noise 3': RenderOptions(noise_std=3.0)}
LOOKS = {
    'default options': RenderOptions(),
    'noise 8 + blur 5 + gain 0.4': RenderOptions(noise_std=8.0, blur_ksize=5, gain=0.4, seed=3),
    'specular 1 + vignette 0.5 + noise 3': RenderOptions(
        specular=1.0, shininess=20, vignette=0.5, noise_std=3.0, seed=5
    ),
}


def frames(arena, n_balls, n):
    """n frames of n_balls balls along PATHS (each turning about its own axis)."""
    out = []
    for k in range(n):
        f = k / max(n - 1, 1)
        balls = []
        for i in range(n_balls):
            (x0, y0), (x1, y1) = PATHS[i]
            # offset in time so that the balls do not meet in the middle (no contact)
            g = (f + 0.25 * i) % 1.0
            a = 6.0 * g + i
            rot = quat_wxyz_to_matrix(
                [math.cos(a / 2), math.sin(a / 2) * 0.6, math.sin(a / 2) * 0.8, 0.0]
            )
            c = (x0 + g * (x1 - x0), y0 + g * (y1 - y0), R)
            balls.append(SceneBall(c, rot, arena.appearances[i]))
        out.append(balls)
    return out


def cost(cam, arena, opts, n_balls, n):
    r = OverheadRenderer(cam, arena.appearances[0], opts)
    fs = frames(arena, n_balls, n)
    for b in fs[:5]:
        r.render_balls(b)
    wall, cpu = [], []
    for b in fs:
        t0, c0 = time.perf_counter(), time.process_time()
        r.render_balls(b)
        cpu.append((time.process_time() - c0) * 1e3)
        wall.append((time.perf_counter() - t0) * 1e3)
    return tuple(float(f(x)) for x in (wall, cpu) for f in (np.median, _p95))


def _p95(x):
    return np.percentile(x, 95)


def circ_mean_std(h):
    z = np.mean(np.exp(1j * np.radians(h)))
    return float(np.degrees(np.angle(z)) % 360.0), float(
        np.degrees(math.sqrt(-2.0 * math.log(max(abs(z), 1e-12))))
    )


def hue_table(cam, arena, opts, scenes, rng):
    four = list(arena.appearances)
    three = four[:3]
    spots = [(0.0, 0.0), (1.6, 2.4), (0.8, 1.2), (1.9, -0.2), (-0.2, 2.7), (0.3, 1.9)]
    rend = OverheadRenderer(cam, four[0], opts)
    hues = {k: [] for k in range(4)}
    own4 = {k: [] for k in range(4)}
    own3 = {k: [] for k in range(3)}
    means = {k: [] for k in range(4)}
    for _ in range(scenes):
        pick = rng.choice(len(spots), 4, replace=False)
        balls = []
        for k in range(4):
            q = rng.normal(size=4)
            rot = quat_wxyz_to_matrix(q / np.linalg.norm(q))
            balls.append(SceneBall((*spots[pick[k]], R), rot, four[k]))
        img = rend.render_balls(balls)
        for k, b in enumerate(balls):
            h = stripe_hues(img, disc_mask(cam, b.center_map, R), b.ball.shell_bgr)
            hues[k].append(h)
            own4[k].append(stripe_shares(h, four)[k])
            means[k].append(circ_mean_std(h)[0])
            if k < 3:
                own3[k].append(stripe_shares(h, three)[k])
    rows = []
    for k in range(4):
        m, s = circ_mean_std(np.concatenate(hues[k]))
        worst = max(float(hue_distance_deg(x, hue_deg(four[k].stripe_bgr))) for x in means[k])
        o3 = f'{min(own3[k]):.3f}' if k < 3 else '  -  '
        rows.append((k + 1, m, s, worst, min(own4[k]), o3))
    gaps = [
        float(hue_distance_deg(a, b))
        for i, ma in means.items()
        for j, mb in means.items()
        if j > i
        for a in ma
        for b in mb
    ]
    return rows, min(gaps)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--frames', type=int, default=200, help='frames per cost figure')
    ap.add_argument('--scenes', type=int, default=20, help='frames per hue table')
    a = ap.parse_args()
    cv2.setNumThreads(1)
    cam = load_camera()
    arena = load_arena_balls()
    print(f'arena renderer, {cam.width}x{cam.height}, {a.frames} frames each, one thread')
    for name, opts in [
        ('default options', RenderOptions()),
        ('noise 3', RenderOptions(noise_std=3.0)),
    ]:
        for n in (1, 3, 4):
            med, p95, cmed, cp95 = cost(cam, arena, opts, n, a.frames)
            print(
                f'  {name:<16s} {n} ball(s): wall median {med:6.2f} ms p95 {p95:6.2f} ms;'
                f'  CPU median {cmed:6.2f} ms p95 {cp95:6.2f} ms'
            )
    for k, ap_ in enumerate(arena.appearances):
        bgr = ap_.stripe_bgr
        print(
            f'robot{k + 1}: stripe BGR {list(bgr)}, hue {float(hue_deg(bgr)):5.1f} deg, '
            f'chroma {float(chroma(bgr)):5.1f}'
        )
    rng = np.random.default_rng(7)
    for name, opts in LOOKS.items():
        rows, gap = hue_table(cam, arena, opts, a.scenes, rng)
        print(f'{name} ({a.scenes} frames of 4 balls): stripe pixels of each disc')
        print('  robot  mean hue  spread  worst frame mean off  own share of 4  own share of 3')
        for k, m, s, worst, o4, o3 in rows:
            print(f'  {k:5d}  {m:8.1f}  {s:6.1f}  {worst:20.1f}  {o4:14.3f}  {o3:>14s}')
        print(f"  smallest distance between two robots' frame mean hues: {gap:.1f} deg")


if __name__ == '__main__':
    main()
