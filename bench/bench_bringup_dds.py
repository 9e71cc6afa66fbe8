#!/usr/bin/env python3
"""Fast DDS transport for the Glory graph: stock settings vs glory_common/glory_common/fastdds.xml.

Prints, for two separate processes on localhost:
- camera frames (800x600 bgr8, 1.44 MB, sensor QoS, 30 Hz) delivered out of those published;
- discovery: the first sequence number a subscriber that was already running receives from a
  publisher that starts and publishes at once at 100 Hz (0 = nothing lost to discovery).
Usage: .venv/bin/python bench/bench_bringup_dds.py [--runs N]
"""

import argparse
import os
from pathlib import Path
import random
import subprocess
import sys
import time

from glory_common.dds import apply_dds_profile

PROFILE = (
    Path(__file__).resolve().parents[1] / 'glory_ws/src/glory_common/glory_common/fastdds.xml'
)

IMG_PUB = """
import rclpy, time, numpy as np
from sensor_msgs.msg import Image
from rclpy.qos import qos_profile_sensor_data
rclpy.init(); n = rclpy.create_node('p')
pub = n.create_publisher(Image, '/img', qos_profile_sensor_data)
while pub.get_subscription_count() == 0: time.sleep(0.05)
time.sleep(1.0)
img = Image(height=600, width=800, encoding='bgr8', step=2400)
img.data = np.random.randint(0, 255, 600 * 800 * 3, dtype=np.uint8).tobytes()
for i in range(N):
    img.header.stamp.sec = i; pub.publish(img); time.sleep(1 / 30)
time.sleep(1.0)
"""
IMG_SUB = """
import rclpy, time
from sensor_msgs.msg import Image
from rclpy.qos import qos_profile_sensor_data
rclpy.init(); n = rclpy.create_node('s'); got = []
n.create_subscription(Image, '/img', lambda m: got.append(1), qos_profile_sensor_data, raw=True)
t = time.time()
while time.time() - t < T: rclpy.spin_once(n, timeout_sec=0.1)
print(len(got))
"""
SEQ_PUB = """
import rclpy, time
from std_msgs.msg import UInt32
rclpy.init(); n = rclpy.create_node('fast_pub'); p = n.create_publisher(UInt32, '/seq', 10)
for i in range(300):
    p.publish(UInt32(data=i)); time.sleep(0.01)
"""
SEQ_SUB = """
import rclpy, time
from std_msgs.msg import UInt32
rclpy.init(); n = rclpy.create_node('late_sub'); got = []
n.create_subscription(UInt32, '/seq', lambda m: got.append(m.data), 100)
t = time.time()
while time.time() - t < 6: rclpy.spin_once(n, timeout_sec=0.05)
print(got[0] if got else -1)
"""


def env_for(use_profile: bool) -> dict:
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(random.randint(100, 200))
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env.pop('FASTRTPS_DEFAULT_PROFILES_FILE', None)
    if use_profile:
        apply_dds_profile(env)  # the profile and the discovery range it runs with
    return env


def pair(sub_code: str, pub_code: str, env: dict, delay: float) -> str:
    sub = subprocess.Popen(
        [sys.executable, '-c', sub_code], env=env, stdout=subprocess.PIPE, text=True
    )
    time.sleep(delay)
    subprocess.run([sys.executable, '-c', pub_code], env=env, check=True)
    out, _ = sub.communicate(timeout=60)
    return out.strip().splitlines()[-1]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--runs', type=int, default=2)
    p.add_argument('--frames', type=int, default=100)
    args = p.parse_args()
    img_pub = f'N = {args.frames}\n' + IMG_PUB
    img_sub = f'T = {args.frames / 30 + 6:.1f}\n' + IMG_SUB
    for name, use in (('stock Fast DDS', False), ('glory_common/fastdds.xml', True)):
        frames = [pair(img_sub, img_pub, env_for(use), 1.0) for _ in range(args.runs)]
        first = [pair(SEQ_SUB, SEQ_PUB, env_for(use), 1.5) for _ in range(args.runs)]
        print(
            f'{name:20s} frames delivered: {", ".join(f"{f}/{args.frames}" for f in frames)}'
            f'   first seq after discovery: {", ".join(first)} (10 ms each)'
        )


if __name__ == '__main__':
    main()
