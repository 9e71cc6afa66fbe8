#!/usr/bin/env python3
"""Render the overhead camera's frames of a simulated trajectory as PNG files.

Usage:
    render_frames.py --trajectory traj.csv --out DIR [--camera CAM.yaml] [--fps 30]
                     [--noise STD] [--blur K] [--gain G] [--brightness B] [--light X Y Z]
                     [--shadow S] [--seed N] [--marker X Y ...] [--max-frames N]

Reads the scenario runner's CSV (simulate.py: columns t, x, y, qw, qx, qy, qz, ...; the ball
centre is at z = R unless the CSV has a z column), samples it at the camera rate (positions
interpolated linearly, orientations by slerp) and writes DIR/frame_000000.png, ... plus
DIR/frames.csv with the ground truth of every frame: time, pose, the pixel of the ball centre
and the centre of its silhouette ellipse (undistorted pinhole). Exit code 2 with a clear
message for a bad CSV, camera or ball file.
"""

from __future__ import annotations

import argparse
import csv
import math
from pathlib import Path
import sys

import cv2
from glory_common.rotations import quat_wxyz_to_matrix
from glory_sim.render import OverheadRenderer, RenderOptions
from glory_vision.ball import BallConfigError, load_ball
from glory_vision.camera import CameraConfigError, load_camera
import numpy as np

REQUIRED = ('t', 'x', 'y', 'qw', 'qx', 'qy', 'qz')


class TrajectoryError(ValueError):
    """The trajectory CSV cannot be used; the message names file, line and column."""


def read_trajectory(path: Path, radius: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Read t (N,), centres (N, 3) m, quaternions (N, 4) (w, x, y, z) from a CSV."""
    if not path.is_file():
        raise TrajectoryError(f'{path}: file not found')
    try:
        with open(path, newline='') as fh:
            reader = csv.reader(fh)
            header = next(reader, None)
            if header is None:
                raise TrajectoryError(
                    f'{path}: empty file (expected a header {",".join(REQUIRED)})'
                )
            header = [h.strip() for h in header]
            missing = [c for c in REQUIRED if c not in header]
            if missing:
                raise TrajectoryError(
                    f'{path}: missing column(s) {missing} in header {header}; '
                    f'expected at least {list(REQUIRED)}'
                )
            cols = [header.index(c) for c in REQUIRED]
            zcol = header.index('z') if 'z' in header else None
            rows = []
            for line, rec in enumerate(reader, start=2):
                if not rec or all(not f.strip() for f in rec):
                    continue
                try:
                    vals = [float(rec[i]) for i in cols]
                    z = float(rec[zcol]) if zcol is not None else radius
                except (ValueError, IndexError) as exc:
                    msg = f'{path} line {line}: bad or missing number: {exc}'
                    raise TrajectoryError(msg) from exc
                if not all(math.isfinite(v) for v in [*vals, z]):
                    raise TrajectoryError(f'{path} line {line}: non-finite value in {rec}')
                if vals[3] ** 2 + vals[4] ** 2 + vals[5] ** 2 + vals[6] ** 2 < 1e-12:
                    raise TrajectoryError(f'{path} line {line}: zero quaternion')
                rows.append([*vals, z])
    except UnicodeDecodeError as exc:
        raise TrajectoryError(f'{path}: not a text CSV file: {exc}') from exc
    if not rows:
        raise TrajectoryError(f'{path}: no data rows')
    a = np.array(rows)
    t = a[:, 0]
    if np.any(np.diff(t) <= 0):
        i = int(np.flatnonzero(np.diff(t) <= 0)[0])
        raise TrajectoryError(
            f'{path}: time must increase strictly, but t = {t[i]} is followed by {t[i + 1]} '
            f'(data row {i + 2})'
        )
    centres = np.stack([a[:, 1], a[:, 2], a[:, 7]], axis=1)
    q = a[:, 3:7] / np.linalg.norm(a[:, 3:7], axis=1, keepdims=True)
    return t, centres, q


def slerp(q0: np.ndarray, q1: np.ndarray, f: float) -> np.ndarray:
    """Spherical interpolation of unit quaternions (w, x, y, z), f in [0, 1]."""
    d = float(q0 @ q1)
    if d < 0:
        q1, d = -q1, -d
    if d > 0.9995:
        q = q0 + f * (q1 - q0)
        return q / np.linalg.norm(q)
    th = math.acos(d)
    return (math.sin((1 - f) * th) * q0 + math.sin(f * th) * q1) / math.sin(th)


def sample(
    t: np.ndarray, centres: np.ndarray, q: np.ndarray, fps: float
) -> list[tuple[float, np.ndarray, np.ndarray]]:
    """Poses at the camera times t0, t0 + 1/fps, ... <= t_end."""
    n = int(math.floor((t[-1] - t[0]) * fps + 1e-9)) + 1
    out = []
    for k in range(n):
        tk = t[0] + k / fps
        i = int(np.searchsorted(t, tk, side='right')) - 1
        i = min(max(i, 0), len(t) - 1)
        if i == len(t) - 1:
            out.append((tk, centres[i], q[i]))
            continue
        f = (tk - t[i]) / (t[i + 1] - t[i])
        out.append((tk, centres[i] + f * (centres[i + 1] - centres[i]), slerp(q[i], q[i + 1], f)))
    return out


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        description='Render overhead-camera PNG frames of a simulate.py trajectory CSV.'
    )
    ap.add_argument('--trajectory', required=True, type=Path, help='CSV from simulate.py')
    ap.add_argument('--out', required=True, type=Path, help='output directory (created)')
    ap.add_argument('--camera', type=Path, default=None, help='calibration YAML (default: ours)')
    ap.add_argument('--ball', type=Path, default=None, help='ball appearance YAML')
    ap.add_argument('--fps', type=float, default=30.0, help='camera rate [Hz] (default 30)')
    ap.add_argument('--noise', type=float, default=0.0, help='noise std [grey levels]')
    ap.add_argument('--blur', type=int, default=0, help='Gaussian blur kernel [px], odd')
    ap.add_argument('--gain', type=float, default=1.0, help='image gain')
    ap.add_argument('--brightness', type=float, default=0.0, help='added grey levels')
    ap.add_argument(
        '--light',
        type=float,
        nargs=3,
        default=(0.0, 0.0, 1.0),
        metavar=('X', 'Y', 'Z'),
        help='direction towards the light, map frame',
    )
    ap.add_argument('--shadow', type=float, default=0.5, help='shadow strength 0..1')
    ap.add_argument('--seed', type=int, default=0, help='noise seed')
    ap.add_argument(
        '--marker',
        type=float,
        nargs=2,
        action='append',
        default=[],
        metavar=('X', 'Y'),
        help='paint a quadrant target on the floor at map (X, Y) m (repeatable)',
    )
    ap.add_argument('--max-frames', type=int, default=0, help='stop after N frames (0 = all)')
    return ap


def main(argv: list[str] | None = None) -> int:
    a = _parser().parse_args(argv)
    prog = 'render_frames'
    if not (a.fps > 0 and math.isfinite(a.fps)):
        print(f'{prog}: error: --fps must be > 0, got {a.fps}', file=sys.stderr)
        return 2
    try:
        cam = load_camera(a.camera)
        ball = load_ball(a.ball)
        opts = RenderOptions(
            noise_std=a.noise,
            blur_ksize=a.blur,
            gain=a.gain,
            brightness=a.brightness,
            light_dir=tuple(a.light),
            shadow=a.shadow,
            seed=a.seed,
            floor_markers=tuple(tuple(m) for m in a.marker),
        )
        t, centres, q = read_trajectory(a.trajectory, ball.radius)
    except (CameraConfigError, BallConfigError, TrajectoryError, FileNotFoundError) as exc:
        print(f'{prog}: error: {exc}', file=sys.stderr)
        return 2
    except ValueError as exc:  # bad render options
        print(f'{prog}: error: {exc}', file=sys.stderr)
        return 2
    poses = sample(t, centres, q, a.fps)
    if a.max_frames > 0:
        poses = poses[: a.max_frames]
    try:
        a.out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        print(f'{prog}: error: cannot create {a.out}: {exc}', file=sys.stderr)
        return 2
    if not _write_frames(a.out, OverheadRenderer(cam, ball, opts), cam, ball.radius, poses):
        return 2
    print(f'{prog}: wrote {len(poses)} frames at {a.fps:g} Hz to {a.out}')
    return 0


def _write_frames(out: Path, renderer: OverheadRenderer, cam, r: float, poses: list) -> bool:
    """Each pose (t [s], centre [m], quaternion) rendered to ``out``/frame_NNNNNN.png, and
    frames.csv with the ground truth (centre, quaternion, its pixel, the ellipse centre);
    False (said on stderr) when a file cannot be written."""
    prog = 'render_frames'
    with open(out / 'frames.csv', 'w', newline='') as fh:
        w = csv.writer(fh)
        w.writerow(
            ['frame', 't', 'file', 'x', 'y', 'z', 'qw', 'qx', 'qy', 'qz', 'u', 'v', 'eu', 'ev']
        )
        for k, (tk, c, qk) in enumerate(poses):
            img = renderer.render(c, quat_wxyz_to_matrix(qk))
            name = f'frame_{k:06d}.png'
            if not cv2.imwrite(str(out / name), img):
                print(f'{prog}: error: cannot write {out / name}', file=sys.stderr)
                return False
            u, v = cam.project([c])[0]
            try:
                eu, ev = cam.sphere_ellipse(c, r).center
            except ValueError:
                eu = ev = float('nan')
            w.writerow(
                [k, f'{tk:.6f}', name]
                + [f'{x:.6f}' for x in (*c, *qk)]
                + [f'{x:.3f}' for x in (u, v, eu, ev)]
            )
    return True


if __name__ == '__main__':
    sys.exit(main())
