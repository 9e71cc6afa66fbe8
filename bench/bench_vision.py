#!/usr/bin/env python3
"""Benchmark of the glory_vision tracker: ms per 800x600 frame and accuracy figures.

Frames come from the simulator's renderer (glory_sim.render) with known ground truth. Prints:
full search (no track), tracked frame (ROI only), with and without the stripe orientation,
the position / orientation errors over the field of view, and the decoys of issue 13 §6
(a flat stripeless disc alone; a ball touching a blue box or disc). Timing is the median (and
10th percentile, the figure least disturbed by other load) of repeated runs on one core.
The arena case (issue 26): the arena tracker's CPU ms per frame with 1 and with 3 balls in
view (3 robots; two pass 2R + 5 cm apart), the target 3 balls <= 1.5x one ball
(``glory_testing.arena_runs.tracker_cost``; bench_arena_tracker.py has the identity figures).

With --e2e it also runs the simulator node (glory_sim, lockstep, reliable images) and the
tracker node as real processes (on ROS_DOMAIN_ID when set, else a leased domain) and compares
/glory/pose with the simulator's ground truth /glory/sim/odom at equal stamps.

Usage: bench/bench_vision.py [--frames N] [--repeat K] [--arena-seeds S] [--e2e]
"""

from __future__ import annotations

import argparse
from dataclasses import replace
import math
import os
import time

import cv2
import numpy as np

os.environ.setdefault('OMP_NUM_THREADS', '1')


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--frames', type=int, default=60, help='frames per condition')
    ap.add_argument('--repeat', type=int, default=5, help='timing repetitions per frame')
    ap.add_argument('--e2e', action='store_true', help='also run sim_node + tracker_node')
    ap.add_argument(
        '--arena-seeds', type=int, default=3, help='arena sequences timed (0: no arena case)'
    )
    args = ap.parse_args()
    cv2.setNumThreads(1)

    from glory_common.rotations import quat_wxyz_to_matrix, rolling_rotation, rotation_angle
    from glory_sim.render import OverheadRenderer, RenderOptions
    from glory_vision.ball import load_ball
    from glory_vision.camera import load_camera
    from glory_vision.tracker import Tracker, TrackerOptions, TrackState

    cam = load_camera()
    ball = load_ball()
    R = ball.radius
    rng = np.random.default_rng(0)
    rend = OverheadRenderer(cam, ball, RenderOptions(noise_std=3.0, blur_ksize=3, seed=1))
    dt = 1 / 30

    # A rolling sequence across the view (for tracked-frame timing and accuracy).
    Rt = np.eye(3)
    p = np.array([-0.3, -0.3])
    v = np.array([0.3, 0.45])
    frames, truth = [], []
    for _ in range(args.frames):
        p = p + v * dt
        Rt = rolling_rotation(v * dt, R) @ Rt
        c = np.array([p[0], p[1], R])
        frames.append(rend.render(c, Rt))
        truth.append((c, Rt.copy()))

    def timed(fn, reps):
        ts = []
        for _ in range(reps):
            t0 = time.perf_counter()
            fn()
            ts.append(time.perf_counter() - t0)
        return min(ts)

    no_stripes = TrackerOptions(stripes=replace(TrackerOptions().stripes, enabled=False))
    rows = []
    for label, opts in (('position only', no_stripes), ('with stripe orientation', None)):
        # Full search: a tracker without a track (reset before every frame).
        full = []
        trf = Tracker(cam, ball, opts)

        def search(img, trf=trf):
            trf.reset()
            trf.process(img, 0.0)

        for img in frames:
            full.append(timed(lambda img=img: search(img), args.repeat))
        # Tracked: the tracker state is copied back so each repetition is the same frame.
        tr = Tracker(cam, ball, opts)
        tr.process(frames[0], 0.0)
        tracked = []
        for k, img in enumerate(frames[1:], start=1):
            ts = []
            for _ in range(args.repeat):
                x, P, st, stamp, Rm = (
                    tr.kf.x.copy(),
                    tr.kf.P.copy(),
                    tr.state,
                    tr._stamp,
                    tr._orient.rotation,
                )
                t0 = time.perf_counter()
                res = tr.process(img, k * dt)
                ts.append(time.perf_counter() - t0)
                tr.kf.x, tr.kf.P, tr.state, tr._stamp, tr._orient.rotation = x, P, st, stamp, Rm
            tr.process(img, k * dt)
            assert res.state == TrackState.TRACKING
            tracked.append(min(ts))
        rows.append((label, np.array(full) * 1e3, np.array(tracked) * 1e3))

    print('glory_vision tracker, 800x600 frames (noise 3, blur 3), one core, ms per frame')
    print(f'{"":40s} {"median":>8s} {"p10":>8s} {"p90":>8s}')
    for label, full, tracked in rows:
        for name, t in ((f'full search, {label}', full), (f'tracked frame, {label}', tracked)):
            print(
                f'{name:40s} {np.median(t):8.3f} {np.percentile(t, 10):8.3f} '
                f'{np.percentile(t, 90):8.3f}'
            )
    print('goals: full search <= 2 ms, tracked frame <= 0.5 ms (median, position)')

    # Accuracy: the rolling sequence (orientation from a prior, continuity) ...
    tr = Tracker(cam, ball)
    tr.set_orientation_prior(truth[0][1])
    pos, rot = [], []
    for k, img in enumerate(frames):
        res = tr.process(img, k * dt)
        c, Rt = truth[k]
        pos.append(np.linalg.norm(res.position[:2] - c[:2]))
        if res.orientation is not None and res.orientation_confidence >= 0.4:
            rot.append(math.degrees(rotation_angle(res.orientation, Rt)))
    pos = np.array(pos) * 1e3
    print(
        f'rolling sequence ({len(frames)} frames): position RMS {np.sqrt(np.mean(pos**2)):.2f} '
        f'mm, max {pos.max():.2f} mm; orientation (confident frames {len(rot)}) RMS '
        f'{np.sqrt(np.mean(np.square(rot))):.2f} deg, max {max(rot):.2f} deg'
    )
    # ... and single frames over the whole field of view with assorted conditions.
    conds = [
        RenderOptions(),
        RenderOptions(noise_std=6.0, seed=3),
        RenderOptions(blur_ksize=5, blur_sigma=1.2),
        RenderOptions(gain=0.6, light_dir=(0.5, 0.3, 0.8)),
        RenderOptions(gain=1.3, brightness=10, noise_std=4, blur_ksize=3),
    ]
    errs = []
    for o in conds:
        r = OverheadRenderer(cam, ball, o)
        for _ in range(args.frames // 2):
            c = np.array([rng.uniform(-0.4, 2.0), rng.uniform(-0.4, 2.8), R])
            q = rng.normal(size=4)
            res = Tracker(cam, ball).process(r.render(c, quat_wxyz_to_matrix(q)), 0.0)
            errs.append(
                np.linalg.norm(res.position[:2] - c[:2]) if res.position is not None else np.inf
            )
    errs = np.array(errs) * 1e3
    print(
        f'single frames over the field of view ({len(errs)}, 5 conditions): position RMS '
        f'{np.sqrt(np.mean(errs**2)):.2f} mm, max {errs.max():.2f} mm'
    )

    decoys(cam, ball, args.frames // 6)
    if args.arena_seeds > 0:
        arena(cam, args.frames, args.arena_seeds)
    if args.e2e:
        end_to_end()


def decoys(cam, ball, n: int) -> None:
    """Issue 13 §6: a flat stripeless disc alone, and a ball touching another blue object."""
    from glory_common.rotations import rotvec_to_matrix
    from glory_sim.render import Occluder, OverheadRenderer, RenderOptions
    from glory_vision.tracker import Tracker

    R = ball.radius
    opts = RenderOptions(noise_std=3.0, blur_ksize=3, seed=1)
    rng = np.random.default_rng(7)
    confs = []
    for _ in range(n):
        c = np.array([rng.uniform(0.0, 1.6), rng.uniform(0.0, 2.4), R])
        e = cam.sphere_ellipse(c, R)
        disc = Occluder(
            'ellipse',
            tuple(e.center),
            (2 * e.semi_axes[0], 2 * e.semi_axes[1]),
            math.degrees(e.angle),
            ball.shell_bgr,
        )
        frame = OverheadRenderer(cam, ball, replace(opts, occluder=disc)).render(
            np.array([20.0, 20.0, R]), np.eye(3)
        )
        confs.append(Tracker(cam, ball).process(frame, 0.0).confidence)
    errs, found = [], 0
    for k in range(3 * n):
        c = np.array([rng.uniform(0.2, 1.4), rng.uniform(0.3, 2.1), R])
        e = cam.sphere_ellipse(c, R)
        r_px = math.sqrt(e.semi_axes[0] * e.semi_axes[1])
        a = rng.uniform(0.0, 2.0 * math.pi)
        d = np.array([math.cos(a), math.sin(a)])
        if k % 2:
            occ = Occluder(
                'rect',
                tuple(e.center + d * (r_px + 28)),
                (60.0, 160.0),
                math.degrees(a),
                ball.shell_bgr,
            )
        else:
            occ = Occluder(
                'ellipse',
                tuple(e.center + d * (2 * r_px - 2)),
                (2 * r_px, 2 * r_px),
                0.0,
                ball.shell_bgr,
            )
        frame = OverheadRenderer(cam, ball, replace(opts, occluder=occ)).render(
            c, rotvec_to_matrix(rng.normal(size=3))
        )
        res = Tracker(cam, ball).process(frame, 0.0)
        if res.position is not None and res.confidence > 0.5:
            found += 1
            errs.append(1e3 * float(np.linalg.norm(res.position[:2] - c[:2])))
    print(
        f'decoys: a flat stripeless disc alone ({n}): confidence max {max(confs):.2f}; '
        f'a ball touching a blue box or disc: found {found} of {3 * n}, position error max '
        f'{max(errs) if errs else float("nan"):.2f} mm'
    )


def arena(cam, n_frames: int, seeds: int) -> None:
    """Issue 26: the arena tracker's CPU time per frame, 3 balls against 1."""
    from glory_sim.render import RenderOptions
    from glory_testing.arena_runs import cost_ratios, tracker_cost
    from glory_vision.arena_balls import load_arena_balls

    rows = tracker_cost(
        cam,
        load_arena_balls().first(3),
        n_frames,
        range(seeds),
        RenderOptions(noise_std=3.0, blur_ksize=3),
    )
    print(f'arena tracker (3 robots), CPU ms per frame over {seeds} x {n_frames} frames')
    print(f'{"":40s} {"median":>8s} {"p10":>8s} {"p90":>8s}')
    for name, ms in rows.items():
        q = np.percentile(ms, [50, 10, 90])
        print(f'{name:40s} {q[0]:8.3f} {q[1]:8.3f} {q[2]:8.3f}')
    for line in cost_ratios(rows):
        print(line)


def end_to_end(duration: float = 4.0) -> None:
    """sim_node (lockstep) -> /camera/image_raw -> tracker_node -> /glory/pose vs odom."""
    from pathlib import Path
    import subprocess
    import sys

    root = Path(__file__).resolve().parents[1]
    from glory_testing import domain_for_bench

    domain, lease = domain_for_bench()
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), PYTHONUNBUFFERED='1')
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.update(ROS_DOMAIN_ID=env['ROS_DOMAIN_ID'])
    src = root / 'glory_ws' / 'src'
    sim_args = [
        'lockstep:=true',
        'expect_tracker:=true',
        'image_reliability:=reliable',
        'initial_position:=[0.8,1.2]',
        'initial_weights:=[0.20,0.10,0.06,0.10]',
        f'duration:={duration}',
        'image_noise:=3.0',
    ]
    trk_args = [
        'image_reliability:=reliable',
        'use_sim_time:=true',
        # the simulator's paper_6_1 start orientation, as the planner's model would give it
        'initial_orientation_wxyz:=[0.7071067811865476,0.0,0.0,0.7071067811865476]',
    ]

    def start(script, params):
        cmd = [sys.executable, str(script), '--ros-args']
        for p in params:
            cmd += ['-p', p]
        return subprocess.Popen(
            cmd,
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
        )

    from geometry_msgs.msg import PoseStamped
    from glory_msgs.msg import TrackerStatus
    from nav_msgs.msg import Odometry
    import rclpy

    rclpy.init()
    node = rclpy.create_node('bench_vision_e2e')
    poses, odom, status = {}, {}, []

    def key(m):
        return (m.header.stamp.sec, m.header.stamp.nanosec)

    node.create_subscription(
        PoseStamped, '/glory/pose', lambda m: poses.__setitem__(key(m), m), 50
    )
    node.create_subscription(
        Odometry, '/glory/sim/odom', lambda m: odom.__setitem__(key(m), m), 500
    )
    node.create_subscription(TrackerStatus, '/glory/tracker/status', status.append, 50)
    trk = start(src / 'glory_vision' / 'scripts' / 'tracker_node.py', trk_args)
    sim = start(src / 'glory_sim' / 'scripts' / 'sim_node.py', sim_args)
    t0 = time.monotonic()
    try:
        while time.monotonic() - t0 < 120 and sim.poll() is None:
            rclpy.spin_once(node, timeout_sec=0.05)
        for _ in range(20):
            rclpy.spin_once(node, timeout_sec=0.05)
    finally:
        for p in (trk, sim):
            p.terminate()
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                p.kill()
        node.destroy_node()
        rclpy.try_shutdown()
        if lease is not None:
            lease.release()
    common = sorted(set(poses) & set(odom))
    if not common:
        print('end to end: no pose matched a ground-truth stamp (is glory_sim installed?)')
        return
    pos, ang = [], []
    for k in common:
        p, o = poses[k].pose, odom[k].pose.pose
        pos.append(math.hypot(p.position.x - o.position.x, p.position.y - o.position.y))
        q1 = np.array([p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w])
        q2 = np.array([o.orientation.x, o.orientation.y, o.orientation.z, o.orientation.w])
        ang.append(math.degrees(2 * math.acos(min(1.0, abs(float(q1 @ q2))))))
    pos = np.array(pos) * 1e3
    first, last = odom[common[0]].pose.pose.position, odom[common[-1]].pose.pose.position
    tracking = sum(1 for s in status if s.state == TrackerStatus.TRACKING)
    rolled = math.hypot(last.x - first.x, last.y - first.y)
    print(
        f'end to end (sim_node lockstep -> tracker_node, {duration:g} s sim): {len(status)} '
        f'frames, {tracking} TRACKING, ball rolled {rolled:.2f} m; '
        f'position RMS {np.sqrt(np.mean(pos**2)):.2f} mm, max {pos.max():.2f} mm; '
        f'orientation RMS {np.sqrt(np.mean(np.square(ang))):.2f} deg, max {max(ang):.2f} deg'
    )


if __name__ == '__main__':
    main()
