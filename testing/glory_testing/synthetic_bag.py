"""A synthetic Sec. 6.2 mission bag written with rosbags (for report and bad-bag tests)."""

import math
from pathlib import Path

from glory_bag import BagRecorder, RecordOptions, make_typestore
import numpy as np

GOAL = np.array([1.6, 2.4])


def write_mission_bag(
    path: Path, duration: float = 6.0, images: int = 0, images_mode: str = 'raw'
) -> Path:
    """Odometry, tracked poses, goal, weights, motor commands, planner status, frames."""
    return write_arena_bag(path, {'': ((0.0, 0.0), tuple(GOAL))}, duration, images, images_mode)


def write_arena_bag(
    path: Path,
    robots: dict[str, tuple[tuple[float, float], tuple[float, float]]],
    duration: float = 6.0,
    images: int = 0,
    images_mode: str = 'raw',
) -> Path:
    """The Sec. 6.2 series of each robot ``{name: (start, goal)}`` under ``/name`` (an arena
    bag, issue 26: ``/robot2/glory/pose``; name '' = the one-robot topics), each rolling from
    its start to its goal on a cosine profile, and the shared camera's frames."""
    st = make_typestore()
    T = st.types
    rec = BagRecorder(path, RecordOptions(image_every=1, images=images_mode), st)
    per_robot = {
        'goal_pose': 'geometry_msgs/msg/PoseStamped',
        'glory/pose': 'geometry_msgs/msg/PoseStamped',
        'glory/sim/odom': 'nav_msgs/msg/Odometry',
        'glory/weights': 'glory_msgs/msg/WeightState',
        'glory/motor_cmd': 'glory_msgs/msg/MotorCommand',
        'glory/planner/status': 'glory_msgs/msg/PlannerStatus',
    }
    kinds = {'/camera/image_raw': 'sensor_msgs/msg/Image'}
    for robot in robots:
        for name, kind in per_robot.items():
            kinds[f'/{robot}/{name}' if robot else f'/{name}'] = kind
    for topic, kind in sorted(kinds.items(), key=lambda tk: tk[0] == '/camera/image_raw'):
        rec.add_topic(topic, kind)
    rng = np.random.default_rng(1)
    t0 = 1_700_000_000 * 10**9

    def header(t: float, frame: str = 'map'):
        ns = int(t * 1e9)
        return T['std_msgs/msg/Header'](
            stamp=T['builtin_interfaces/msg/Time'](sec=ns // 10**9, nanosec=ns % 10**9),
            frame_id=frame,
        )

    def point(x, y, z=0.29):
        return T['geometry_msgs/msg/Point'](x=float(x), y=float(y), z=float(z))

    def pose(x, y):
        return T['geometry_msgs/msg/Pose'](
            position=point(x, y), orientation=T['geometry_msgs/msg/Quaternion'](x=0, y=0, z=0, w=1)
        )

    def put(topic, t, msg):
        rec.write(topic, t0 + int(t * 1e9), bytes(st.serialize_cdr(msg, kinds[topic])))

    legs = {}
    for robot, (start, goal) in robots.items():
        start, goal = np.asarray(start, float), np.asarray(goal, float)
        length = float(np.linalg.norm(goal - start))
        legs[robot] = (f'/{robot}' if robot else '', start, goal, length, (goal - start) / length)
    for prefix, _start, goal, _length, _unit in legs.values():
        put(
            f'{prefix}/goal_pose',
            0.0,
            T['geometry_msgs/msg/PoseStamped'](header=header(0.0), pose=pose(*goal)),
        )
    cov = np.zeros(36)
    twist0 = T['geometry_msgs/msg/Vector3'](x=0.0, y=0.0, z=0.0)
    for k in range(int(duration * 100)):
        t = k * 0.01
        for prefix, start, goal, length, unit in legs.values():
            s = length * 0.5 * (1 - np.cos(np.pi * min(t / (duration - 1.0), 1.0)))
            v = (
                length
                * 0.5
                * np.pi
                / (duration - 1.0)
                * np.sin(np.pi * min(t / (duration - 1), 1))
            )
            xy, vxy = start + unit * s, unit * v
            odom = T['nav_msgs/msg/Odometry'](
                header=header(t),
                child_frame_id='base_link',
                pose=T['geometry_msgs/msg/PoseWithCovariance'](pose=pose(*xy), covariance=cov),
                twist=T['geometry_msgs/msg/TwistWithCovariance'](
                    twist=T['geometry_msgs/msg/Twist'](
                        linear=T['geometry_msgs/msg/Vector3'](x=vxy[0], y=vxy[1], z=0.0),
                        angular=twist0,
                    ),
                    covariance=cov,
                ),
            )
            put(f'{prefix}/glory/sim/odom', t, odom)
            put(
                f'{prefix}/glory/weights',
                t,
                T['glory_msgs/msg/WeightState'](
                    header=header(t, 'base_link'),
                    position=np.full(4, 0.13) + 0.02 * np.sin(t + np.arange(4)),
                    steps=np.zeros(4, dtype=np.int32),
                ),
            )
            d = np.array([int(rng.integers(-1, 2)) for _ in range(4)], dtype=np.int8)
            put(
                f'{prefix}/glory/motor_cmd',
                t,
                T['glory_msgs/msg/MotorCommand'](header=header(t), seq=k, direction=d),
            )
            if k % 3 == 0:
                noisy = xy + rng.normal(0, 0.002, 2)
                put(
                    f'{prefix}/glory/pose',
                    t,
                    T['geometry_msgs/msg/PoseStamped'](header=header(t), pose=pose(*noisy)),
                )
            if k % 10 == 0:
                remaining = float(np.linalg.norm(goal - xy))
                phase = 1 if t < 1.5 else 2 if t < 3.0 else 3 if remaining > 0.01 else 4
                put(
                    f'{prefix}/glory/planner/status',
                    t,
                    T['glory_msgs/msg/PlannerStatus'](
                        header=header(t),
                        phase=phase,
                        goal=point(*goal, 0.0),
                        distance_remaining=remaining,
                        speed=float(v),
                        cross_track=0.0,
                        strategy='closed_loop',
                        text='',
                        goal_stamp=header(0.0).stamp,
                        request_stamp=header(0.0).stamp,
                    ),
                )
        if images and k % max(1, int(duration * 100) // images) == 0:
            img = np.full((60, 80, 3), (90, 120, 60), np.uint8)
            img[20:40, 30:50] = (200, 40, 30)
            put(
                '/camera/image_raw',
                t,
                T['sensor_msgs/msg/Image'](
                    header=header(t, 'camera_optical_frame'),
                    height=60,
                    width=80,
                    encoding='bgr8',
                    is_bigendian=0,
                    step=240,
                    data=img.reshape(-1),
                ),
            )
    rec.close()
    return path


# (arrival time [s], goal x, y [m], accepted); the ball rolls to each accepted goal in 3 s
GOALS = [(0.0, 0.5, 0.5, True), (4.0, 5.0, 5.0, False), (4.5, 1.0, 0.2, True)]


def write_multi_goal_bag(path: Path, goals=GOALS, duration: float = 9.0) -> Path:
    """Three goals: reached, rejected (outside the arena) while holding, reached."""
    st = make_typestore()
    T = st.types
    rec = BagRecorder(path, RecordOptions(), st)
    kinds = {
        '/goal_pose': 'geometry_msgs/msg/PoseStamped',
        '/glory/sim/odom': 'nav_msgs/msg/Odometry',
        '/glory/planner/status': 'glory_msgs/msg/PlannerStatus',
    }
    for topic, kind in kinds.items():
        rec.add_topic(topic, kind)
    t0 = 1_700_000_000 * 10**9

    def header(t):
        ns = int(round(t * 1e9))
        stamp = T['builtin_interfaces/msg/Time'](sec=ns // 10**9, nanosec=ns % 10**9)
        return T['std_msgs/msg/Header'](stamp=stamp, frame_id='map')

    def pose(x, y):
        return T['geometry_msgs/msg/Pose'](
            position=T['geometry_msgs/msg/Point'](x=float(x), y=float(y), z=0.29),
            orientation=T['geometry_msgs/msg/Quaternion'](x=0, y=0, z=0, w=1),
        )

    def put(topic, t, msg):
        rec.write(topic, t0 + int(round(t * 1e9)), bytes(st.serialize_cdr(msg, kinds[topic])))

    cov = np.zeros(36)
    zero = T['geometry_msgs/msg/Vector3'](x=0.0, y=0.0, z=0.0)
    pos = np.zeros(2)
    leg = None  # (t_start, from, to, goal stamp)
    current = None
    pending = sorted(goals)
    for k in range(int(duration * 100)):
        t = k * 0.01
        rejected = None
        while pending and pending[0][0] <= t + 1e-9:
            at, gx, gy, ok = pending.pop(0)
            put(
                '/goal_pose',
                t,
                T['geometry_msgs/msg/PoseStamped'](header=header(t), pose=pose(gx, gy)),
            )
            if ok:
                leg, current = (t, pos.copy(), np.array([gx, gy])), (gx, gy, header(t).stamp)
            else:
                rejected = f'goal rejected: goal ({gx:.3f}, {gy:.3f}) m is outside the arena'
        if leg is not None:
            f = min(1.0, (t - leg[0]) / 3.0)
            pos = leg[1] + (leg[2] - leg[1]) * 0.5 * (1 - np.cos(np.pi * f))
        odom = T['nav_msgs/msg/Odometry'](
            header=header(t),
            child_frame_id='base_link',
            pose=T['geometry_msgs/msg/PoseWithCovariance'](pose=pose(*pos), covariance=cov),
            twist=T['geometry_msgs/msg/TwistWithCovariance'](
                twist=T['geometry_msgs/msg/Twist'](linear=zero, angular=zero), covariance=cov
            ),
        )
        put('/glory/sim/odom', t, odom)
        if k % 10 == 0 or rejected:
            gx, gy, gstamp = current if current else (math.nan, math.nan, header(0).stamp)
            left = float(np.hypot(gx - pos[0], gy - pos[1])) if current else math.nan
            phase = 6 if rejected else (4 if left < 0.005 else 2) if current else 0
            put(
                '/glory/planner/status',
                t,
                T['glory_msgs/msg/PlannerStatus'](
                    header=header(t),
                    phase=phase,
                    goal=T['geometry_msgs/msg/Point'](x=gx, y=gy, z=0.0),
                    distance_remaining=left,
                    speed=0.0,
                    cross_track=0.0,
                    strategy='closed_loop',
                    text=rejected or '',
                    goal_stamp=gstamp,
                    request_stamp=gstamp,
                ),
            )
    rec.close()
    return path
