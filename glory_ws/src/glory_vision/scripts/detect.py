#!/usr/bin/env python3
"""Detect the Glory ball in image files: one JSON line per image on stdout.

Fields: file, found, x, y (ball centre in map, m), yaw (rad, null when not known),
yaw_confidence, u, v (pixel of the ball centre), radius_px, confidence. An unreadable image
gives a line with "error" and the exit code is 1 at the end (2 for a bad calibration).
"""

from __future__ import annotations

import argparse
import json
import sys


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('images', nargs='+', metavar='IMAGE', help='image files (png, jpg, ...)')
    ap.add_argument('--camera', default=None, help='camera calibration YAML (default: package)')
    ap.add_argument('--ball', default=None, help='ball appearance YAML (default: package)')
    ap.add_argument('--tracker', default=None, help='tracker options YAML (default: package)')
    args = ap.parse_args(argv)

    import cv2
    from glory_vision.ball import load_ball
    from glory_vision.camera import load_camera
    from glory_vision.detect import ImageFrameError
    from glory_vision.tracker import Tracker, load_tracker_options

    try:
        camera = load_camera(args.camera)
        ball = load_ball(args.ball)
        options = load_tracker_options(args.tracker)
    except (OSError, ValueError) as exc:
        print(f'detect.py: error: {exc}', file=sys.stderr)
        return 2
    failed = False
    for path in args.images:
        out: dict = {'file': path}
        img = cv2.imread(path, cv2.IMREAD_COLOR)
        if img is None:
            out.update(found=False, error=f'cannot read image {path!r}')
            failed = True
            print(json.dumps(out), flush=True)
            continue
        tracker = Tracker(camera, ball, options)  # each image on its own: no track
        try:
            res = tracker.process(img, 0.0)
        except ImageFrameError as exc:
            out.update(found=False, error=str(exc))
            failed = True
            print(json.dumps(out), flush=True)
            continue
        det = res.detection
        if det is None:
            out.update(found=False)
        else:
            out.update(found=True)
            out.update(det.as_dict())
            known = res.yaw is not None
            out['yaw'] = float(res.yaw) if known else None
            out['yaw_confidence'] = float(res.orientation_confidence) if known else 0.0
        print(json.dumps(out), flush=True)
    return 1 if failed else 0


if __name__ == '__main__':
    sys.exit(main())
