"""Mission bags for the fit, with rosbags (no rclpy): read a recorded one, write a synthetic one.

`read_mission(path) -> MissionRecord` reads the topics the fit needs (docs/topics.md):
``/glory/motor_cmd`` (as sent), ``/glory/mcu/applied`` (what the microcontroller executed,
radio profiles), ``/glory/pose`` (PoseStamped, header stamp = image capture), optionally
``/glory/weights`` (WeightState: step counts after each simulator step), ``/goal_pose``,
``/glory/planner/status``, ``/glory/planner/route`` and the navigation actions' status and
feedback topics (the goals, whatever their source, as the mission report sees them:
glory_common.mission_goals, one per goal: a FollowWaypoints goal by its end; the strategy).
A robot namespace is accepted: every topic is matched by its suffix. An arena bag (issue 26:
each robot's topics under ``/robotK``) is read for one robot, ``read_mission(path, 'robot2')``
(its topics only; the shared /diagnostics count only statuses that name it); without one it
is refused, naming the robots. Problems raise `FitInputError` (exit code 2 in the CLI).

`BagWriter` writes the same topics with the same types (the synthetic missions of the tests
and the benchmark; `mission.py info/report` read them like recorded ones).

glory_msgs types are registered from their .msg files (the installed share/ or the source
tree: glory_common.resources.interface_dir, as glory_bag does; glory_sim may not depend on
glory_bag).
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from pathlib import Path
import re

from glory_common.arena_names import bag_robot, in_namespace, robot_topic
from glory_common.mission_goals import GoalLog
from glory_common.resources import MissingResourceError, interface_dir
import numpy as np

POSE = '/glory/pose'
MOTOR = '/glory/motor_cmd'
APPLIED = '/glory/mcu/applied'
WEIGHTS = '/glory/weights'
GOAL = '/goal_pose'
STATUS = '/glory/planner/status'
DIAGNOSTICS = '/diagnostics'
#: the simulator's counters of the commands it did not execute (its /diagnostics status)
DROP_COUNTERS = ('commands_stale', 'commands_overflowed', 'commands_refused')
TYPES = {
    POSE: 'geometry_msgs/msg/PoseStamped',
    MOTOR: 'glory_msgs/msg/MotorCommand',
    APPLIED: 'glory_msgs/msg/MotorCommand',
    WEIGHTS: 'glory_msgs/msg/WeightState',
    GOAL: 'geometry_msgs/msg/PoseStamped',
    STATUS: 'glory_msgs/msg/PlannerStatus',
    DIAGNOSTICS: 'diagnostic_msgs/msg/DiagnosticArray',
}


class FitInputError(ValueError):
    """A bag the fit cannot use: the message says which bag, what is missing and what to do."""


def make_typestore():
    """Jazzy's standard types plus glory_msgs (from their .msg files)."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    try:
        msg_dir = interface_dir('glory_msgs', 'msg')
    except MissingResourceError as exc:
        raise FitInputError(str(exc)) from None
    types: dict = {}
    for path in sorted(msg_dir.glob('*.msg')):
        types.update(get_types_from_msg(path.read_text(), f'glory_msgs/msg/{path.stem}'))
    store.register(types)
    return store


@dataclass
class MissionRecord:
    """A recorded mission in SI units; times in s on the track's clock (header stamps).

    pose_t, pose_xy: tracked centre (M, M x 2); pose_quat: (M x 4, w x y z) or None when the
    tracker gave no full orientation. cmd_t, cmd: commands in order (N, N x 4 int8);
    cmd_source: the topic they came from. weights_t, weights_steps: step counts after each
    simulator step (K, K x 4) or empty. goals: (t, x, y) of every goal the planner accepted, by
    topic or action (t: its acceptance stamp; a goal without planner statuses: its message's
    header stamp), rejected ones left out.
    strategies: planner strategy names seen on the status topic. dropped: the commands the
    simulator did not execute during the track (its /diagnostics counters: stale,
    overflowed, refused), or None when no simulator diagnostics were recorded.
    """

    path: str
    pose_t: np.ndarray
    pose_xy: np.ndarray
    pose_quat: np.ndarray | None
    cmd_t: np.ndarray
    cmd: np.ndarray
    cmd_source: str
    weights_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    weights_steps: np.ndarray = field(default_factory=lambda: np.zeros((0, 4), int))
    goals: list[tuple[float, float, float]] = field(default_factory=list)
    strategies: set[str] = field(default_factory=set)
    sent_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    sent: np.ndarray = field(default_factory=lambda: np.zeros((0, 4), int))
    dropped: dict[str, int] | None = None

    @property
    def dropped_total(self) -> int | None:
        """Commands the simulator did not execute (None: not known)."""
        return None if self.dropped is None else sum(self.dropped.values())

    @property
    def has_weights(self) -> bool:
        return len(self.weights_t) > 1

    @property
    def duration(self) -> float:
        """Length of the track, s."""
        return float(self.pose_t[-1] - self.pose_t[0]) if len(self.pose_t) > 1 else 0.0


def _stamp(msg) -> float:
    s = msg.header.stamp
    return s.sec + s.nanosec * 1e-9


def _match(topics: set[str], name: str) -> str | None:
    """The bag topic that is `name` or ends with it (a robot namespace)."""
    if name in topics:
        return name
    hits = sorted(t for t in topics if t.endswith(name))
    return hits[0] if hits else None


def _robot_match(topics: set[str], name: str, robot: str) -> str | None:
    """Robot ``robot``'s topic `name` of an arena bag (the shared /diagnostics as it is);
    robot '': `_match`, outside every arena robot's namespace."""
    if name == DIAGNOSTICS:
        return name if name in topics else None
    if robot:
        topic = robot_topic(robot, name)
        return topic if topic in topics else None
    return _match({t for t in topics if in_namespace(t, '')}, name)


def _register_from_bag(store, conn) -> None:
    """The type of a connection the fit reads, from the definition the bag carries when the
    store lacks it (an action's FeedbackMessage). Only the topics read are registered: rosbags'
    AnyReader parses every one and cannot read a service event's (glory_bag.typestore reads
    those; glory_sim may not depend on glory_bag)."""
    from rosbags.typesys import get_types_from_msg

    if conn.msgtype in store.fielddefs:
        return
    sections = (conn.msgdef.data or '').split('=' * 80 + '\n')
    types = dict(get_types_from_msg(sections[0], conn.msgtype))
    for section in sections[1:]:
        header, _, body = section.partition('\n')
        name = header.removeprefix('MSG: ').strip()
        types.update(
            get_types_from_msg(
                body, name.replace('/', '/msg/', 1) if name.count('/') == 1 else name
            )
        )
    store.register(types)


def read_mission(path: str | Path, robot: str = '') -> MissionRecord:
    """Read a mission bag (rosbag2, MCAP or sqlite3); FitInputError when unusable.

    ``robot`` (``robot2``): that robot's topics of an arena bag; '' a one-robot bag's.
    """
    from rosbags.rosbag2 import Reader

    path = Path(path)
    if not path.exists():
        raise FitInputError(f'{path}: no such bag (give the bag directory or its .mcap file)')
    store = make_typestore()
    rows: dict[str, list] = {k: [] for k in TYPES}
    log_s: dict[str, list] = {k: [] for k in TYPES}  # the recorder's receive times, s
    goal_log = GoalLog()
    try:
        by_file = path.suffix == '.mcap' and (path.parent / 'metadata.yaml').is_file()
        bag = path.parent if by_file else path
        with Reader(bag) as reader:
            present = {c.topic for c in reader.connections}
            try:  # an arena bag without a robot, a robot it does not hold: one line
                robot = bag_robot(present, robot, (POSE,))
            except ValueError as exc:
                raise FitInputError(f'{path}: {exc}') from None
            names = {k: _robot_match(present, k, robot) for k in TYPES}
            back = {v: k for k, v in names.items() if v is not None}
            conns = [
                c
                for c in reader.connections
                if c.topic in back or (GoalLog.wanted(c.topic) and in_namespace(c.topic, robot))
            ]
            for conn in conns:
                _register_from_bag(store, conn)
            # (no connection given would mean every one to rosbags)
            for conn, log_ns, raw in reader.messages(connections=conns) if conns else ():
                msg = store.deserialize_cdr(raw, conn.msgtype)
                goal_log.add(conn.topic, log_ns, msg)
                if conn.topic in back:
                    rows[back[conn.topic]].append(msg)
                    log_s[back[conn.topic]].append(log_ns * 1e-9)
    except FitInputError:
        raise
    except Exception as exc:  # noqa: BLE001 - rosbags raises many kinds; name the bag
        raise FitInputError(f'{path}: cannot read the bag ({type(exc).__name__}: {exc})') from None
    poses = rows[POSE]
    if len(poses) == 0:
        pose = robot_topic(robot, POSE)
        raise FitInputError(
            f'{path}: no {pose} messages: the fit needs the tracked track '
            f'(topics in the bag: {", ".join(sorted(present)) or "none"}); record {pose}'
        )
    cmd_key = APPLIED if rows[APPLIED] else MOTOR
    cmds = rows[cmd_key]
    if not cmds:
        raise FitInputError(
            f'{path}: no /glory/motor_cmd or /glory/mcu/applied messages: the fit replays the '
            'commands, record /glory/motor_cmd'
        )
    pose_t = np.array([_stamp(m) for m in poses])
    pose_xy = np.array([[m.pose.position.x, m.pose.position.y] for m in poses])
    quats = [m.pose.orientation for m in poses]
    q = np.array([[o.w, o.x, o.y, o.z] for o in quats])
    order = np.argsort(pose_t, kind='stable')
    pose_t, pose_xy, q = pose_t[order], pose_xy[order], q[order]
    # a full orientation only when the stripes gave more than a yaw
    full = np.abs(q[:, 1]) + np.abs(q[:, 2]) > 1e-6
    pose_quat = q if full.mean() > 0.5 else None
    cmd_t = np.array([_stamp(m) for m in cmds])
    cmd = np.array([list(m.direction) for m in cmds], dtype=np.int8).reshape(-1, 4)
    sent = rows[MOTOR]
    rec = MissionRecord(
        path=str(path),
        pose_t=pose_t,
        pose_xy=pose_xy,
        pose_quat=pose_quat,
        cmd_t=cmd_t,
        cmd=cmd,
        cmd_source=cmd_key,
        sent_t=np.array([_stamp(m) for m in sent]),
        sent=np.array([list(m.direction) for m in sent], dtype=np.int8).reshape(-1, 4),
    )
    if rows[WEIGHTS]:
        rec.weights_t, rec.weights_steps = _weights(rows[WEIGHTS])
    rec.goals = [
        (g.stamp_s if math.isfinite(g.stamp_s) else g.sent_stamp_s, g.x, g.y)
        for g in goal_log.goals()
        if g.verdict != 'rejected' and g.has_position and not g.intermediate  # one per goal
    ]
    rec.strategies = {str(m.strategy) for m in rows[STATUS] if m.strategy}
    t_cmd = min(log_s[cmd_key], default=0.0)
    diagnostics = list(zip(log_s[DIAGNOSTICS], rows[DIAGNOSTICS], strict=True))
    rec.dropped = _dropped(diagnostics, t_cmd, robot)
    return rec


def _weights(msgs: list) -> tuple[np.ndarray, np.ndarray]:
    """The weight states in stamp order: (stamps s, step counts K x 4)."""
    wt = np.array([_stamp(m) for m in msgs])
    ws = np.array([list(m.steps) for m in msgs], dtype=int).reshape(-1, 4)
    o = np.argsort(wt, kind='stable')
    return wt[o], ws[o]


def _dropped(diagnostics: list, t_first_cmd: float, robot: str = '') -> dict[str, int] | None:
    """The simulator's drop counters at its last status minus those at its last status
    received before the first command (`diagnostics`: (receive time s, message); none
    before: its counts since it started); None without any. ``robot``: only the statuses
    whose name holds that robot's name count (an arena simulator's, per robot)."""
    samples = []
    for t, msg in diagnostics:
        for st in msg.status:
            if robot and not re.search(rf'\b{robot}\b', st.name):
                continue
            values = {kv.key: kv.value for kv in st.values}
            try:
                samples.append((t, {k: int(values[k]) for k in DROP_COUNTERS}))
            except (KeyError, ValueError):
                continue
    if not samples:
        return None
    samples.sort(key=lambda s: s[0])
    before = [c for t, c in samples if t < t_first_cmd]
    base = before[-1] if before else dict.fromkeys(DROP_COUNTERS, 0)
    last = samples[-1][1]
    return {k.removeprefix('commands_'): max(last[k] - base[k], 0) for k in DROP_COUNTERS}


class BagWriter:
    """Write mission topics (serialized with rosbags) into a new rosbag2 directory (MCAP)."""

    def __init__(self, path: str | Path) -> None:
        from rosbags.rosbag2 import StoragePlugin, Writer

        self.store = make_typestore()
        self.T = self.store.types
        self.writer = Writer(Path(path), version=9, storage_plugin=StoragePlugin.MCAP)
        self.writer.open()
        self.conns: dict[str, object] = {}

    def _header(self, t: float, frame: str):
        ns = int(round(t * 1e9))
        return self.T['std_msgs/msg/Header'](
            stamp=self.T['builtin_interfaces/msg/Time'](sec=ns // 10**9, nanosec=ns % 10**9),
            frame_id=frame,
        )

    def _put(self, topic: str, msgtype: str, log_t: float, msg) -> None:
        if topic not in self.conns:
            self.conns[topic] = self.writer.add_connection(topic, msgtype, typestore=self.store)
        data = self.store.serialize_cdr(msg, msgtype)
        self.writer.write(self.conns[topic], int(round(log_t * 1e9)), bytes(data))

    def pose(self, topic: str, t: float, x: float, y: float, z: float, quat_wxyz, log_t=None):
        T = self.T
        w, qx, qy, qz = quat_wxyz
        msg = T['geometry_msgs/msg/PoseStamped'](
            header=self._header(t, 'map'),
            pose=T['geometry_msgs/msg/Pose'](
                position=T['geometry_msgs/msg/Point'](x=float(x), y=float(y), z=float(z)),
                orientation=T['geometry_msgs/msg/Quaternion'](
                    x=float(qx), y=float(qy), z=float(qz), w=float(w)
                ),
            ),
        )
        self._put(topic, TYPES[POSE], t if log_t is None else log_t, msg)

    def motor(self, topic: str, t: float, seq: int, direction) -> None:
        msg = self.T['glory_msgs/msg/MotorCommand'](
            header=self._header(t, ''),
            seq=int(seq),
            direction=np.asarray(direction, dtype=np.int8),
        )
        self._put(topic, TYPES[MOTOR], t, msg)

    def weights(self, t: float, positions, steps, topic: str = WEIGHTS) -> None:
        msg = self.T['glory_msgs/msg/WeightState'](
            header=self._header(t, 'base_link'),
            position=np.asarray(positions, dtype=np.float64),
            steps=np.asarray(steps, dtype=np.int32),
        )
        self._put(topic, TYPES[WEIGHTS], t, msg)

    def status(self, t: float, phase: int, goal, strategy: str, text: str = '') -> None:
        T = self.T
        msg = T['glory_msgs/msg/PlannerStatus'](
            header=self._header(t, 'map'),
            phase=int(phase),
            goal=T['geometry_msgs/msg/Point'](x=float(goal[0]), y=float(goal[1]), z=0.0),
            distance_remaining=math.nan,
            speed=0.0,
            cross_track=0.0,
            strategy=strategy,
            text=text,
            goal_stamp=T['builtin_interfaces/msg/Time'](sec=0, nanosec=0),
            request_stamp=T['builtin_interfaces/msg/Time'](sec=0, nanosec=0),
        )
        self._put(STATUS, TYPES[STATUS], t, msg)

    def close(self) -> None:
        self.writer.close()
