#!/usr/bin/env python3
"""Calibrate the overhead camera: intrinsics from checkerboard images, pose from floor points.

Writes the calibration YAML that the tracker and the simulator's renderer share (ROS camera_info
fields + pose_in_map). Exit codes: 0 written, 2 bad input (the message says what and where).
"""

from __future__ import annotations

import argparse
import json
import math
import os
from pathlib import Path
import sys
import tempfile

import cv2
from glory_vision import calibration as cal
from glory_vision.camera import CameraConfigError, load_camera, save_camera
import numpy as np

EPILOG = """\
examples:
  # intrinsics from a 9x6 inner-corner board with 25 mm squares, pose from marked floor points
  calibrate.py --board 9x6 --square 0.025 --images 'calib/*.png' \\
      --floor-points floor.yaml --out config/camera.yaml --size 800x600

  # the camera was moved: keep the lens calibration, redo only the pose
  calibrate.py --intrinsics-from config/camera.yaml --floor-points floor.csv --out camera.yaml

  # floor points on the command line: [NAME=]X,Y[,Z]:U,V (map m : raw-image px)
  calibrate.py --intrinsics-from camera.yaml --out camera.yaml \\
      --floor-point a=0,0:123.5,80 --floor-point b=1.6,0:130,705.2 \\
      --floor-point c=1.6,2.4:560,700 --floor-point d=0,2.4:555.5,84

floor points file (YAML):
  points:
    - {name: origin, map: [0.0, 0.0], pixel: [399.5, 299.5]}   # z = 0 (floor) if omitted
    - {name: goal,   map: [1.6, 2.4], pixel: [712.0, 101.5]}
floor points file (CSV, header names the columns):
  name,x,y,u,v
  origin,0.0,0.0,399.5,299.5

Pixels are read in a RAW (distorted) image of the mounted camera at its calibration size,
u to the right and v down, (0, 0) the centre of the top-left pixel. At least 4 points, not on
one line; 6-9 spread over the whole view give a pose good to a few mm.
"""


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog='calibrate.py',
        description=__doc__.splitlines()[0],
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    src = p.add_argument_group('intrinsics (one of)')
    src.add_argument(
        '--images',
        action='append',
        metavar='GLOB',
        help='checkerboard images: a quoted glob, a file or a folder (repeatable)',
    )
    src.add_argument(
        '--intrinsics-from',
        metavar='YAML',
        help='take K and D from an existing calibration file instead of images',
    )
    p.add_argument(
        '--board',
        metavar='COLSxROWS',
        help='INNER corners of the checkerboard, for example 9x6 (10x7 squares)',
    )
    p.add_argument('--square', type=float, metavar='M', help='side of one square, m')
    p.add_argument(
        '--size',
        metavar='WxH',
        help='image size in px (default: that of the images); others are rejected',
    )
    p.add_argument('--floor-points', metavar='FILE', help='marked floor points, YAML or CSV')
    p.add_argument(
        '--floor-point',
        action='append',
        default=[],
        metavar='[NAME=]X,Y[,Z]:U,V',
        help='one marked floor point (repeatable; adds to --floor-points)',
    )
    p.add_argument('--out', required=True, metavar='YAML', help='calibration file to write')
    p.add_argument('--camera-name', default='overhead', help='camera_name in the YAML')
    _add_model_options(p)
    p.add_argument(
        '--corners-dir',
        metavar='DIR',
        help='write each used image with its detected corners drawn, for checking',
    )
    p.add_argument('--json', action='store_true', help='print the summary as one JSON object')
    return p


def _add_model_options(p: argparse.ArgumentParser) -> None:
    """The lens model's and the quality bounds' options, a group of their own."""
    q = p.add_argument_group('model and quality')
    q.add_argument(
        '--k-coefficients',
        type=int,
        choices=(2, 3, 6),
        default=2,
        help='radial terms: 2 = k1,k2 (default, as ROS); 3 = k1..k3; 6 = rational_polynomial',
    )
    q.add_argument(
        '--fisheye',
        action='store_true',
        help='equidistant (OpenCV fisheye) lens model, for lenses over ~120 deg',
    )
    q.add_argument('--zero-tangent', action='store_true', help='hold p1 = p2 = 0')
    q.add_argument(
        '--fix-principal-point', action='store_true', help='hold cx, cy at the image centre'
    )
    q.add_argument('--fix-aspect-ratio', action='store_true', help='one focal length, fx = fy')
    q.add_argument(
        '--min-images',
        type=int,
        default=cal.CalibrationOptions.min_images,
        help='usable board images needed (default %(default)s)',
    )
    q.add_argument(
        '--max-board-rms',
        type=float,
        default=cal.CalibrationOptions.max_reprojection_px,
        help='largest RMS corner reprojection error accepted, px (default %(default)s)',
    )
    q.add_argument(
        '--max-floor-rms',
        type=float,
        default=cal.CalibrationOptions.max_floor_rms_px,
        help='largest RMS floor-point reprojection error accepted, px (default %(default)s)',
    )


def _fail(msg: str) -> int:
    print(f'calibrate.py: error: {msg}', file=sys.stderr)
    return 2


def _write_atomically(model, out: Path) -> Path | None:
    """Write the YAML next to ``out`` and rename it into place; keep an old file as .bak."""
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=out.name + '.', suffix='.tmp', dir=out.parent)
    os.close(fd)
    backup = None
    try:
        save_camera(model, tmp)
        load_camera(tmp)  # what we wrote must load back
        if out.exists():
            backup = out.with_name(out.name + '.bak')
            os.replace(out, backup)
        os.replace(tmp, out)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return backup


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        opts = cal.CalibrationOptions(
            min_images=args.min_images,
            k_coefficients=args.k_coefficients,
            fisheye=args.fisheye,
            fix_tangential=args.zero_tangent,
            fix_principal_point=args.fix_principal_point,
            fix_aspect_ratio=args.fix_aspect_ratio,
            max_reprojection_px=args.max_board_rms,
            max_floor_rms_px=args.max_floor_rms,
            camera_name=args.camera_name,
        )
        size = cal.parse_size(args.size) if args.size else None
        if bool(args.images) == bool(args.intrinsics_from):
            return _fail('give either --images (checkerboard images) or --intrinsics-from YAML')
        # Floor points first: a typo there should not cost a calibration run.
        points: list[cal.FloorPoint] = []
        if args.floor_points:
            points.extend(cal.load_floor_points(args.floor_points))
        for text in args.floor_point:
            points.append(cal.parse_floor_point(text, len(points)))
        if not points:
            return _fail(
                'no floor points: give --floor-points FILE or --floor-point X,Y:U,V (at least '
                f'{opts.min_floor_points}) to place the camera in the map'
            )
        if args.images:
            if args.board is None or args.square is None:
                return _fail('--images needs --board COLSxROWS (inner corners) and --square M')
            board = cal.BoardSpec.parse(args.board, args.square)
            paths = cal.expand_image_paths(args.images)
            images, unreadable = cal.load_images(paths)
            intr = cal.calibrate_intrinsics(images, board, opts, size=size, rejected=unreadable)
            if args.corners_dir:
                _draw_corners(images, intr, board, Path(args.corners_dir))
        else:
            intr = cal.intrinsics_from_camera(load_camera(args.intrinsics_from))
            if size is not None and size != (intr.width, intr.height):
                return _fail(
                    f'{args.intrinsics_from} is calibrated for {intr.width}x{intr.height} px, '
                    f'not --size {size[0]}x{size[1]}'
                )
        pose = cal.estimate_floor_pose(intr, points, opts)
        model = cal.make_camera_model(intr, pose, camera_name=opts.camera_name)
        backup = _write_atomically(model, Path(args.out))
    except (cal.CalibrationError, CameraConfigError, FileNotFoundError) as exc:
        return _fail(str(exc))
    except OSError as exc:
        return _fail(f'cannot write {args.out}: {exc}')
    _report(args, intr, pose, model, backup)
    return 0


def _draw_corners(images, intr: cal.Intrinsics, board: cal.BoardSpec, folder: Path) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    used = set(intr.used)
    for name, img in images:
        if name not in used:
            continue
        corners = cal.find_board(img, board)
        vis = (
            img
            if img.ndim == 3 and img.shape[2] == 3
            else cv2.cvtColor(cal.to_gray(img), cv2.COLOR_GRAY2BGR)
        )
        vis = vis.copy()
        cv2.drawChessboardCorners(vis, board.pattern_size, corners.reshape(-1, 1, 2), True)
        cv2.imwrite(str(folder / (Path(name).stem + '_corners.png')), vis)


def _report(args, intr: cal.Intrinsics, pose: cal.FloorPose, model, backup) -> None:
    R = model.rotation
    tilt = math.degrees(math.acos(max(-1.0, min(1.0, -float(R[2, 2])))))
    u_heading = math.degrees(math.atan2(R[1, 0], R[0, 0]))
    worst = int(np.argmax(pose.residuals_px))
    summary = {
        'out': str(args.out),
        'backup': str(backup) if backup else None,
        'image_size': [intr.width, intr.height],
        'images_used': list(intr.used),
        'images_rejected': [{'image': n, 'reason': r} for n, r in intr.rejected],
        'board_rms_px': None if math.isnan(intr.rms_px) else intr.rms_px,
        'focal_rel_std': None if math.isnan(intr.focal_rel_std) else intr.focal_rel_std,
        'fx': model.fx,
        'fy': model.fy,
        'cx': model.cx,
        'cy': model.cy,
        'distortion_model': model.distortion_model,
        'distortion_coefficients': model.D.tolist(),
        'floor_points': len(pose.names),
        'floor_rms_px': pose.rms_px,
        'floor_residuals_px': dict(zip(pose.names, pose.residuals_px.tolist(), strict=True)),
        'position': model.position.tolist(),
        'position_std': pose.position_std.tolist(),
        'orientation_xyzw': model.quat_xyzw.tolist(),
        'tilt_deg': tilt,
        'image_u_heading_deg': u_heading,
    }
    for n, r in intr.rejected:
        print(f'calibrate.py: warning: skipped {n}: {r}', file=sys.stderr)
    if np.any(pose.position_std > 0.01):
        print(
            'calibrate.py: warning: the camera position is uncertain by more than 1 cm '
            f'(std {np.round(pose.position_std * 1000, 1).tolist()} mm): mark more floor '
            'points spread over the whole view',
            file=sys.stderr,
        )
    if args.json:
        print(json.dumps(summary))
        return
    if intr.used:
        print(
            f'intrinsics: {len(intr.used)} of {len(intr.used) + len(intr.rejected)} images '
            f'used, corner RMS {intr.rms_px:.3f} px, focal std '
            + (f'{100 * intr.focal_rel_std:.3f} %' if math.isfinite(intr.focal_rel_std) else 'n/a')
        )
    else:
        print(f'intrinsics: from {args.intrinsics_from}')
    print(
        f'  fx {model.fx:.2f} fy {model.fy:.2f} cx {model.cx:.2f} cy {model.cy:.2f} px, '
        f'{model.distortion_model} {np.round(model.D, 5).tolist()}'
    )
    print(
        f'pose: {len(pose.names)} floor points, RMS {pose.rms_px:.3f} px '
        f'(worst {pose.names[worst]}: {pose.residuals_px[worst]:.3f} px)'
    )
    p, s = model.position, pose.position_std * 1000
    print(
        f'  camera at x {p[0]:.4f} y {p[1]:.4f} z {p[2]:.4f} m '
        f'(std {s[0]:.1f}, {s[1]:.1f}, {s[2]:.1f} mm), tilt {tilt:.2f} deg from straight '
        f'down, image u axis towards {u_heading:.1f} deg in map'
    )
    print(f'wrote {args.out}' + (f' (previous file kept as {backup})' if backup else ''))


if __name__ == '__main__':
    sys.exit(main())
