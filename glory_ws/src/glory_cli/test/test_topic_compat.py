"""Byte-level compatibility of `ros2 topic pub` / `ros2 topic echo` on 20 message types.

For each case a YAML VALUES string (as a user types it) and the same message built in Python
with the generated constructors. `ros2 topic pub --once` runs as a real process; the test's
own node receives the serialized CDR bytes and compares them with serialize_message() of the
Python-built message. `ros2 topic echo --once --full-length` prints what the test publishes;
its YAML, parsed and filled into a fresh message, equals the published one.
"""

from __future__ import annotations

import threading
import time

from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import (
    Point,
    Pose,
    PoseStamped,
    Quaternion,
    Twist,
    TwistStamped,
    Vector3,
)
from glory_cli.fill import fill_message
from glory_cli.interfaces import get_message
from glory_msgs.action import NavigateToPose
from glory_msgs.action._navigate_to_pose import NavigateToPose_FeedbackMessage
from glory_msgs.msg import MotorCommand, PlannerStatus
from glory_testing import wait_for
from nav_msgs.msg import Odometry, Path
import numpy as np
import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from sensor_msgs.msg import CameraInfo, Imu, JointState
from std_msgs.msg import (
    ColorRGBA,
    Header,
    Int8MultiArray,
    MultiArrayDimension,
    MultiArrayLayout,
    String,
)
import test_msgs.msg as tm
from visualization_msgs.msg import Marker
import yaml

H = Header(stamp=Time(sec=17, nanosec=250), frame_id='map')


def _basic() -> tm.BasicTypes:
    return tm.BasicTypes(
        bool_value=True,
        byte_value=b'\x07',
        char_value=65,
        float32_value=1.5,
        float64_value=-2.25e-7,
        int8_value=-128,
        uint8_value=255,
        int16_value=-32768,
        uint16_value=65535,
        int32_value=-2147483648,
        uint32_value=4294967295,
        int64_value=-9223372036854775808,
        uint64_value=18446744073709551615,
    )


BASIC_YAML = (
    '{bool_value: true, byte_value: 7, char_value: 65, float32_value: 1.5, '
    'float64_value: -2.25e-7, int8_value: -128, uint8_value: 255, int16_value: -32768, '
    'uint16_value: 65535, int32_value: -2147483648, uint32_value: 4294967295, '
    'int64_value: -9223372036854775808, uint64_value: 18446744073709551615}'
)

# (type, VALUES as typed on the command line, the same message built in Python)
CASES = [
    ('std_msgs/msg/String', "{data: 'hello world'}", lambda: String(data='hello world')),
    ('geometry_msgs/msg/PoseStamped',
     '{header: {frame_id: map}, pose: {position: {x: 1.6, y: 2.4}}}',
     lambda: PoseStamped(header=Header(frame_id='map'),
                         pose=Pose(position=Point(x=1.6, y=2.4)))),
    ('geometry_msgs/msg/TwistStamped',
     '{header: {stamp: {sec: 17, nanosec: 250}, frame_id: map}, '
     'twist: {linear: {x: -0.5}, angular: {z: 1.0e-3}}}',
     lambda: TwistStamped(header=H, twist=Twist(linear=Vector3(x=-0.5),
                                                angular=Vector3(z=1.0e-3)))),
    ('test_msgs/msg/BasicTypes', BASIC_YAML, _basic),
    ('test_msgs/msg/Nested', '{basic_types_value: ' + BASIC_YAML + '}',
     lambda: tm.Nested(basic_types_value=_basic())),
    ('test_msgs/msg/Defaults', '{int8_value: 5}', lambda: tm.Defaults(int8_value=5)),
    ('test_msgs/msg/Empty', '{}', lambda: tm.Empty()),
    ('test_msgs/msg/Builtins',
     '{duration_value: {sec: -3, nanosec: 5}, time_value: {sec: 1700000000, nanosec: 999999999}}',
     lambda: tm.Builtins(duration_value=Duration(sec=-3, nanosec=5),
                         time_value=Time(sec=1700000000, nanosec=999999999))),
    ('test_msgs/msg/Strings',
     "{string_value: 'ünïcode ok', bounded_string_value: 'twenty-two chars max.'}",
     lambda: tm.Strings(string_value='ünïcode ok', bounded_string_value='twenty-two chars max.')),
    ('test_msgs/msg/WStrings',
     "{wstring_value: 'ハロー', array_of_wstrings: [a, 'ö', ''], "
     'unbounded_sequence_of_wstrings: [x, y]}',
     lambda: tm.WStrings(wstring_value='ハロー', array_of_wstrings=['a', 'ö', ''],
                         unbounded_sequence_of_wstrings=['x', 'y'])),
    ('test_msgs/msg/Arrays',
     '{bool_values: [true, false, true], byte_values: [0, 1, 255], char_values: [1, 2, 3], '
     'float32_values: [0.5, -1.5, 3.0e+10], int8_values: [-1, 0, 1], '
     'uint64_values: [0, 1, 18446744073709551615], string_values: [a, bb, ""], '
     'basic_types_values: [{int8_value: 1}, {}, {float64_value: 2.5}]}',
     lambda: tm.Arrays(
         bool_values=[True, False, True], byte_values=[b'\x00', b'\x01', b'\xff'],
         char_values=[1, 2, 3], float32_values=[0.5, -1.5, 3.0e10], int8_values=[-1, 0, 1],
         uint64_values=[0, 1, 18446744073709551615], string_values=['a', 'bb', ''],
         basic_types_values=[tm.BasicTypes(int8_value=1), tm.BasicTypes(),
                             tm.BasicTypes(float64_value=2.5)])),
    ('test_msgs/msg/BoundedSequences',
     '{int32_values: [1, -2], string_values: [x], byte_values: [9], '
     'basic_types_values: [{bool_value: true}]}',
     lambda: tm.BoundedSequences(int32_values=[1, -2], string_values=['x'], byte_values=[b'\t'],
                                 basic_types_values=[tm.BasicTypes(bool_value=True)])),
    ('test_msgs/msg/UnboundedSequences',
     '{float64_values: [1.0, 2.0, 3.0, 4.0, 5.0], uint16_values: [65535], bool_values: [], '
     'defaults_values: [{}, {uint8_value: 1}]}',
     lambda: tm.UnboundedSequences(float64_values=[1.0, 2.0, 3.0, 4.0, 5.0],
                                   uint16_values=[65535], bool_values=[],
                                   defaults_values=[tm.Defaults(), tm.Defaults(uint8_value=1)])),
    ('test_msgs/msg/MultiNested',
     '{array_of_arrays: [{int8_values: [1, 2, 3]}, {}, {}], '
     'unbounded_sequence_of_unbounded_sequences: [{string_values: [deep]}]}',
     lambda: tm.MultiNested(
         array_of_arrays=[tm.Arrays(int8_values=[1, 2, 3]), tm.Arrays(), tm.Arrays()],
         unbounded_sequence_of_unbounded_sequences=[
             tm.UnboundedSequences(string_values=['deep'])])),
    ('sensor_msgs/msg/JointState',
     '{header: {frame_id: base_link}, name: [spoke_1, spoke_2], position: [0.01, -0.02], '
     'velocity: [], effort: [1.0, 2.0]}',
     lambda: JointState(header=Header(frame_id='base_link'), name=['spoke_1', 'spoke_2'],
                        position=[0.01, -0.02], velocity=[], effort=[1.0, 2.0])),
    ('sensor_msgs/msg/Imu',
     '{orientation: {w: 1.0}, orientation_covariance: [1, 0, 0, 0, 1, 0, 0, 0, 1], '
     'linear_acceleration: {z: 9.81}}',
     lambda: Imu(orientation=Quaternion(w=1.0),
                 orientation_covariance=[1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0],
                 linear_acceleration=Vector3(z=9.81))),
    ('sensor_msgs/msg/CameraInfo',
     '{header: {frame_id: camera}, height: 480, width: 640, distortion_model: plumb_bob, '
     'd: [0.1, -0.2, 0.0, 0.0, 0.0], k: [500, 0, 320, 0, 500, 240, 0, 0, 1], '
     'roi: {x_offset: 2, do_rectify: true}}',
     lambda: _camera_info()),
    ('nav_msgs/msg/Path',
     '{header: {frame_id: map}, poses: [{pose: {position: {x: 1.0}}}, '
     '{header: {frame_id: map}, pose: {orientation: {z: 0.7071, w: 0.7071}}}]}',
     lambda: Path(header=Header(frame_id='map'), poses=[
         PoseStamped(pose=Pose(position=Point(x=1.0))),
         PoseStamped(header=Header(frame_id='map'),
                     pose=Pose(orientation=Quaternion(z=0.7071, w=0.7071)))])),
    ('nav_msgs/msg/Odometry',
     '{header: {frame_id: map}, child_frame_id: base_link, pose: {pose: {position: {x: 0.3}}, '
     'covariance: [' + ', '.join(str(float(i)) for i in range(36)) + ']}}',
     lambda: _odometry()),
    ('visualization_msgs/msg/Marker',
     '{header: {frame_id: map}, ns: goal, id: 3, type: 2, action: 0, '
     'scale: {x: 0.29, y: 0.29, z: 0.29}, color: {r: 1.0, a: 0.5}, '
     'lifetime: {sec: 2}, points: [{x: 1.0}, {y: 2.0}], text: "goal #3"}',
     lambda: Marker(header=Header(frame_id='map'), ns='goal', id=3, type=2, action=0,
                    scale=Vector3(x=0.29, y=0.29, z=0.29), color=ColorRGBA(r=1.0, a=0.5),
                    lifetime=Duration(sec=2), points=[Point(x=1.0), Point(y=2.0)],
                    text='goal #3')),
    ('diagnostic_msgs/msg/DiagnosticArray',
     '{status: [{level: "\\x01", name: planner, message: ok, '
     'values: [{key: phase, value: CRUISING}]}]}',
     lambda: DiagnosticArray(status=[DiagnosticStatus(
         level=b'\x01', name='planner', message='ok',
         values=[KeyValue(key='phase', value='CRUISING')])])),
    ('std_msgs/msg/Int8MultiArray',
     '{layout: {dim: [{label: spokes, size: 4, stride: 4}]}, data: [-1, 0, 1, 127]}',
     lambda: Int8MultiArray(layout=MultiArrayLayout(dim=[
         MultiArrayDimension(label='spokes', size=4, stride=4)]), data=[-1, 0, 1, 127])),
    ('glory_msgs/msg/MotorCommand', '{seq: 42, direction: [1, 0, -1, 0]}',
     lambda: MotorCommand(seq=42, direction=np.array([1, 0, -1, 0], dtype=np.int8))),
    ('glory_msgs/msg/PlannerStatus',
     '{header: {frame_id: map}, phase: 2, goal: {x: 0.6, y: -0.4}, distance_remaining: 0.5, '
     'strategy: closed_loop, text: cruising, goal_stamp: {sec: 5}}',
     lambda: PlannerStatus(header=Header(frame_id='map'), phase=2, goal=Point(x=0.6, y=-0.4),
                           distance_remaining=0.5, strategy='closed_loop', text='cruising',
                           goal_stamp=Time(sec=5))),
    # a type rosidl derives from an action: what an action's feedback topic carries
    ('glory_msgs/action/NavigateToPose_FeedbackMessage',
     '{feedback: {distance_remaining: 0.25, speed: 0.2, phase: 2}}',
     lambda: NavigateToPose_FeedbackMessage(feedback=NavigateToPose.Feedback(
         distance_remaining=0.25, speed=0.2, phase=2))),
]  # fmt: skip


def _camera_info() -> CameraInfo:
    msg = CameraInfo(
        header=Header(frame_id='camera'),
        height=480,
        width=640,
        distortion_model='plumb_bob',
        d=[0.1, -0.2, 0.0, 0.0, 0.0],
        k=[500.0, 0, 320.0, 0, 500.0, 240.0, 0, 0, 1.0],
    )
    msg.roi.x_offset = 2
    msg.roi.do_rectify = True
    return msg


def _odometry() -> Odometry:
    msg = Odometry(header=Header(frame_id='map'), child_frame_id='base_link')
    msg.pose.pose.position.x = 0.3
    msg.pose.covariance = [float(i) for i in range(36)]
    return msg


# --------------------------------------------------------------------------- CDR layout
# Fast CDR leaves alignment padding and the tail of its buffer uninitialised, so two
# serializations of one message may differ there. The walker below follows the CDR layout of a
# message (XCDR1, little endian, after the 4-byte encapsulation header) and zeroes exactly the
# padding bytes and cuts the tail; every byte that carries a value is compared.
CDR_SIZES = {
    'boolean': 1,
    'octet': 1,
    'byte': 1,
    'char': 1,
    'int8': 1,
    'uint8': 1,
    'int16': 2,
    'uint16': 2,
    'int32': 4,
    'uint32': 4,
    'int64': 8,
    'uint64': 8,
    'float': 4,
    'double': 8,
}


class _CdrWalker:
    def __init__(self, data: bytes) -> None:
        self.data = data
        self.pos = 4
        self.pads: list[int] = []

    def align(self, n: int) -> None:
        while (self.pos - 4) % n:
            self.pads.append(self.pos)
            self.pos += 1

    def prim(self, typename: str, count: int = 1) -> None:
        size = CDR_SIZES[typename]
        if count:
            self.align(size)
        self.pos += size * count

    def string(self, wide: bool) -> None:
        self.align(4)
        n = int.from_bytes(self.data[self.pos : self.pos + 4], 'little')
        self.pos += 4 + n * (4 if wide else 1)

    def value(self, slot, value) -> None:
        from rosidl_parser import definition as d

        if isinstance(slot, d.NamespacedType):
            self.message(value)
        elif isinstance(slot, d.AbstractWString):
            self.string(True)
        elif isinstance(slot, d.AbstractString):
            self.string(False)
        elif isinstance(slot, d.BasicType):
            self.prim(slot.typename)
        else:  # arrays (no length) and sequences (uint32 length first)
            if not isinstance(slot, d.Array):
                self.prim('uint32')
            items = list(value)
            if isinstance(slot.value_type, d.BasicType):
                self.prim(slot.value_type.typename, len(items))
            else:
                for item in items:
                    self.value(slot.value_type, item)

    def message(self, msg) -> None:
        fields = list(msg.get_fields_and_field_types())
        if not fields:
            self.prim('uint8')  # rosidl's structure_needs_at_least_one_member
        for name, slot in zip(fields, msg.SLOT_TYPES, strict=True):
            self.value(slot, getattr(msg, name))


def cdr_payload(msg, data: bytes) -> bytes:
    """The bytes of ``data`` (a CDR serialization of a message like ``msg``) that carry values:
    padding zeroed, uninitialised tail cut."""
    walker = _CdrWalker(bytes(data))
    walker.message(msg)
    assert walker.pos <= len(data), 'the serialization is shorter than its layout'
    out = bytearray(data[: walker.pos])
    for p in walker.pads:
        out[p] = 0
    return bytes(out)


def test_there_are_twenty_types():
    assert len({c[0] for c in CASES}) >= 20


def test_cdr_payload_keeps_every_value_byte():
    """The comparison can fail: one changed value changes the payload."""
    a = tm.BasicTypes(int16_value=5)
    b = tm.BasicTypes(int16_value=6)
    assert cdr_payload(a, serialize_message(a)) != cdr_payload(b, serialize_message(b))
    for _, _, build in CASES:  # deterministic where the raw serialization is not
        msg = build()
        assert cdr_payload(msg, serialize_message(msg)) == cdr_payload(
            build(), serialize_message(build())
        )


def _reliable() -> QoSProfile:
    return QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


@pytest.mark.slow
def test_pub_from_yaml_sends_the_bytes_of_the_python_built_message(ros_node, spawn_ros2):
    collectors = []
    for i, (name, _, _) in enumerate(CASES):
        collectors.append(
            ros_node.collect(get_message(name), f'/compat_{i}', _reliable(), raw=True)
        )
    procs = [
        spawn_ros2('topic', 'pub', '--once', f'/compat_{i}', name, values)
        for i, (name, values, _) in enumerate(CASES)
    ]
    outputs = [p.communicate(timeout=180) for p in procs]
    for (name, _, _), p, (out, err) in zip(CASES, procs, outputs, strict=True):
        assert p.returncode == 0, (name, out, err)
    wrong = []
    for (name, _, build), col in zip(CASES, collectors, strict=True):
        got = col.wait(1, timeout=30)
        assert len(got) == 1, name
        expected = build()
        if cdr_payload(expected, got[0]) != cdr_payload(expected, serialize_message(expected)):
            wrong.append(name)
    assert wrong == []


@pytest.mark.slow
def test_echo_output_parses_back_to_the_published_values(ros_node, spawn_ros2):
    pubs, procs = [], []
    for i, (name, _, _) in enumerate(CASES):
        pubs.append(ros_node.node.create_publisher(get_message(name), f'/echo_{i}', _reliable()))
        procs.append(
            spawn_ros2(
                'topic',
                'echo',
                '--once',
                '--full-length',
                f'/echo_{i}',
                name,
                '--qos-reliability',
                'reliable',
            )
        )
    messages = [build() for _, _, build in CASES]
    deadline = time.monotonic() + 180
    while any(p.poll() is None for p in procs) and time.monotonic() < deadline:
        for pub, msg, p in zip(pubs, messages, procs, strict=True):
            if p.poll() is None and pub.get_subscription_count() > 0:
                pub.publish(msg)
        time.sleep(0.2)
    wrong = []
    for (name, _, _), msg, p in zip(CASES, messages, procs, strict=True):
        out, err = p.communicate(timeout=10)
        assert p.returncode == 0, (name, out, err)
        assert out.endswith('---\n'), (name, out)
        values = yaml.safe_load(out[: -len('---\n')])
        back = get_message(name)()
        fill_message(back, values)
        if back != msg:
            wrong.append((name, out))
    assert wrong == []


@pytest.mark.slow
def test_echo_options_csv_field_no_arr_flow_style(ros_node, ros2):
    pose = PoseStamped(header=Header(frame_id='map'), pose=Pose(position=Point(x=1.6, y=2.4)))
    joints = JointState(name=['a', 'b'], position=[0.5, 0.25])
    pub_pose = ros_node.node.create_publisher(PoseStamped, '/opt_pose', _reliable())
    pub_joints = ros_node.node.create_publisher(JointState, '/opt_joints', _reliable())

    pose_t = ['/opt_pose', 'geometry_msgs/msg/PoseStamped']
    joints_t = ['/opt_joints', 'sensor_msgs/msg/JointState']
    header = "header:\n  stamp:\n    sec: 0\n    nanosec: 0\n  frame_id: ''\n"
    cases = [
        (pub_pose, pose, [*pose_t, '--csv'], '0,0,map,1.6,2.4,0.0,0.0,0.0,0.0,1.0\n'),
        (pub_pose, pose, [*pose_t, '--field', 'pose.position'], 'x: 1.6\ny: 2.4\nz: 0.0\n---\n'),
        (pub_pose, pose, [*pose_t, '--field', 'pose.position.y'], '2.4\n---\n'),
        # ros2cli's --flow-style: sequences in flow style, mappings stay in block style
        (
            pub_joints,
            joints,
            [*joints_t, '--flow-style'],
            header + 'name: [a, b]\nposition: [0.5, 0.25]\nvelocity: []\neffort: []\n---\n',
        ),
        (
            pub_joints,
            joints,
            joints_t,
            header + 'name:\n- a\n- b\nposition:\n- 0.5\n- 0.25\nvelocity: []\neffort: []\n---\n',
        ),
        (
            pub_joints,
            joints,
            [*joints_t, '--no-arr'],
            header + "name: '<sequence type: string, length: 2>'\n"
            "position: '<sequence type: double, length: 2>'\n"
            "velocity: '<sequence type: double, length: 0>'\n"
            "effort: '<sequence type: double, length: 0>'\n---\n",
        ),
        (
            pub_joints,
            joints,
            [*joints_t, '--csv', '--no-arr'],
            '0,0,,<sequence type: string, length: 2>,<sequence type: double, length: 2>,'
            '<sequence type: double, length: 0>,<sequence type: double, length: 0>\n',
        ),
    ]
    for pub, msg, args, expected in cases:
        out = _echo(ros2, pub, msg, args)
        assert out == expected, (args, out)


def _echo(ros2, pub, msg, args) -> str:
    """Run `ros2 topic echo --once ARGS` while publishing ``msg`` until it prints."""
    done = threading.Event()

    def publish() -> None:
        while not done.is_set():
            if pub.get_subscription_count() > 0:
                pub.publish(msg)
            time.sleep(0.2)

    thread = threading.Thread(target=publish, daemon=True)
    thread.start()
    try:
        res = ros2('topic', 'echo', '--once', *args, timeout=120)
    finally:
        done.set()
        thread.join(2)
    assert res.returncode == 0, (args, res.stdout, res.stderr)
    return res.stdout


@pytest.mark.slow
def test_pub_waits_for_the_subscription_and_publishes_reliable_volatile(ros_node, spawn_ros2):
    proc = spawn_ros2('topic', 'pub', '--once', '/late', 'std_msgs/msg/String', '{data: late}')
    # no subscriber yet: pub must wait (ros2cli's -w 1 default with --once)
    wait_for(lambda: ros_node.node.count_publishers('/late') > 0, 60)
    infos = ros_node.node.get_publishers_info_by_topic('/late')
    assert infos[0].qos_profile.reliability == ReliabilityPolicy.RELIABLE
    assert infos[0].qos_profile.durability.name == 'VOLATILE'
    assert proc.poll() is None
    col = ros_node.collect(String, '/late', _reliable())
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert 'Waiting for at least 1 matching subscription(s)...' in out
    assert [m.data for m in col.wait(1)] == ['late']


@pytest.mark.slow
def test_header_stamp_is_zero_unless_auto_or_now(ros_node, spawn_ros2):
    cases = {
        '/stamp_plain': '{header: {frame_id: map}}',
        '/stamp_auto': '{header: auto}',
        '/stamp_now': '{header: {stamp: now, frame_id: map}}',
    }
    cols = {t: ros_node.collect(PoseStamped, t, _reliable()) for t in cases}
    before = time.time()
    procs = [
        spawn_ros2('topic', 'pub', '--once', t, 'geometry_msgs/msg/PoseStamped', v)
        for t, v in cases.items()
    ]
    for p in procs:
        out, err = p.communicate(timeout=120)
        assert p.returncode == 0, err
    after = time.time()
    plain, auto, now = (cols[t].wait(1)[0].header for t in cases)
    assert (plain.stamp.sec, plain.stamp.nanosec, plain.frame_id) == (0, 0, 'map')
    assert auto.frame_id == ''
    for header in (auto, now):
        assert before - 1 <= header.stamp.sec + header.stamp.nanosec * 1e-9 <= after + 1
    assert now.frame_id == 'map'


@pytest.mark.slow
def test_times_and_rate_publish_that_many(ros_node, ros2):
    col = ros_node.collect(String, '/times', _reliable())
    res = ros2(
        'topic', 'pub', '-t', '3', '-r', '20', '/times', 'std_msgs/msg/String', '{data: again}'
    )
    assert res.returncode == 0, res.stderr
    assert res.stdout.count('publishing #') == 3
    assert [m.data for m in col.wait(3)] == ['again'] * 3
