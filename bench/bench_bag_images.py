#!/usr/bin/env python3
"""What JPEG camera frames cost the tracker and save in a bag (issue 12, "Bags a user can keep").

Input: a bag recorded with every camera frame raw (``mission.py record OUT --images raw
--image-every 1`` during a mission). For each JPEG quality and each ``image_every`` it
- encodes the kept frames exactly as the recorder does (glory_bag.images.encode) and
  prints the mean frame size and the bag rate at the camera's rate (``--camera-hz``, 30):
  frames/s x mean size + the rate of every other topic of the bag;
- runs two fresh trackers (glory_vision.tracker.Tracker, the node's library, default config)
  over the same kept frames: one on the raw frames, one on the decoded JPEG frames (what
  ``mission.py play`` publishes), and prints the largest and median difference of the tracked
  ball centre, and the frames where only one of them had a position.

Run: .venv/bin/python bench/bench_bag_images.py BAG [--qualities 70 80 90 95] [--every 1 2]
"""

import os

os.environ.setdefault('OMP_NUM_THREADS', '1')

import argparse  # noqa: E402
import time  # noqa: E402

from glory_bag import BagReader, make_typestore  # noqa: E402
from glory_bag.images import IMAGE, decode_to_image, encode  # noqa: E402
from glory_vision.ball import load_ball  # noqa: E402
from glory_vision.camera import load_camera  # noqa: E402
from glory_vision.imageconv import fields_to_bgr  # noqa: E402
from glory_vision.tracker import Tracker, load_tracker_options  # noqa: E402
import numpy as np  # noqa: E402


def frame_of(data: bytes, store) -> tuple[np.ndarray, float]:
    img = store.deserialize_cdr(bytes(data), IMAGE)
    bgr = fields_to_bgr(img.encoding, img.height, img.width, img.step, img.data)
    return bgr, img.header.stamp.sec + 1e-9 * img.header.stamp.nanosec


def track(frames: list) -> list:
    tracker = Tracker(load_camera(None), load_ball(None), load_tracker_options(None))
    out = []
    for bgr, stamp in frames:
        res = tracker.process(bgr, stamp)
        out.append(None if res.position is None else np.asarray(res.position[:2], float))
    return out


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('bag')
    p.add_argument('--topic', default='/camera/image_raw')
    p.add_argument('--qualities', type=int, nargs='+', default=[70, 80, 90, 95])
    p.add_argument('--every', type=int, nargs='+', default=[1, 2])
    p.add_argument('--camera-hz', type=float, default=30.0)
    p.add_argument('--max-frames', type=int, default=0, help='0 = all')
    args = p.parse_args()
    store = make_typestore()
    raw: list[bytes] = []
    stamps: list[float] = []
    other_bytes = 0
    with BagReader(args.bag, store) as reader:
        t_first = t_last = None
        for conn, stamp, data in reader.messages():
            if conn.topic == args.topic:
                raw.append(bytes(data))
                stamps.append(frame_of(data, store)[1])
                t_first = stamp if t_first is None else t_first
                t_last = stamp
            elif conn.msgtype != IMAGE:
                other_bytes += len(data)
    if args.max_frames:
        raw = raw[: args.max_frames]
    # camera time covered by the bag, from the frames' header stamps (the log time is stretched
    # by lockstep; a recorder that fell behind dropped frames); the frames of the bag are
    # thinned further by --every, as the recorder's image_every does
    camera_s = stamps[-1] - stamps[0] + 1.0 / args.camera_hz
    other_rate = other_bytes / camera_s
    kept_hz = len(raw) / camera_s
    print(
        f'{args.bag}: {len(raw)} frames on {args.topic} ({camera_s:.1f} s of camera, '
        f'{kept_hz:.1f} frames/s kept; log time {(t_last - t_first) * 1e-9:.1f} s), other topics '
        f'{other_rate / 1e6:.3f} MB/s, raw frame {len(raw[0]) / 1e6:.2f} MB'
    )
    print('every  quality  frame_kB  bag_MB/s  max_diff_mm  median_diff_mm  only_one  encode_ms')
    for every in args.every:
        kept = raw[::every]
        frames = [frame_of(d, store) for d in kept]
        reference = track(frames)
        for q in args.qualities:
            t0 = time.perf_counter()
            coded = [encode(d, store, 'jpeg', jpeg_quality=q) for d in kept]
            enc_ms = (time.perf_counter() - t0) / len(kept) * 1e3
            size = float(np.mean([len(c) for c in coded]))
            rate = size * args.camera_hz / every + other_rate  # the camera's rate, not the bag's
            got = track([frame_of(decode_to_image(c, store), store) for c in coded])
            diffs = [
                float(np.linalg.norm(a - b))
                for a, b in zip(reference, got, strict=True)
                if a is not None and b is not None
            ]
            only = sum((a is None) != (b is None) for a, b in zip(reference, got, strict=True))
            print(
                f'{every:5d}  {q:7d}  {size / 1e3:8.1f}  {rate / 1e6:8.3f}  '
                f'{max(diffs) * 1e3:11.4f}  {np.median(diffs) * 1e3:14.4f}  {only:8d}  '
                f'{enc_ms:9.1f}',
                flush=True,
            )
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
