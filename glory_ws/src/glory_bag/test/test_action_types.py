"""Types rosidl derives from actions and services, in bags (no processes).

Registered from the installed ``.action``/``.srv`` files: every derived type has the fields of
the class rclpy generated for it; bytes rclpy serializes decode in rosbags to the same values;
a bag with the action topics carries their schemas (as rosbag2 writes them) and ROS's own type
hashes, which a reader that knows none of the types checks and decodes with; ``message_class``
finds the generated classes.
"""

from action_msgs.msg import GoalStatus, GoalStatusArray
from glory_bag import (
    BagError,
    BagReader,
    BagRecorder,
    RecordOptions,
    make_typestore,
    register_type,
)
from glory_bag.derived_types import parse_derived
from glory_bag.typestore import message_definition
from glory_common.session import MessageTypeError, message_class
from glory_msgs.action import FollowPath, FollowWaypoints, NavigateToPose
import pytest
from rclpy.serialization import serialize_message

ACTIONS = {'NavigateToPose': NavigateToPose, 'FollowWaypoints': FollowWaypoints}
ACTIONS['FollowPath'] = FollowPath
SUFFIXES = {
    'Goal': lambda a: a.Goal,
    'Result': lambda a: a.Result,
    'Feedback': lambda a: a.Feedback,
    'FeedbackMessage': lambda a: a.Impl.FeedbackMessage,
    'SendGoal_Request': lambda a: a.Impl.SendGoalService.Request,
    'SendGoal_Response': lambda a: a.Impl.SendGoalService.Response,
    'SendGoal_Event': lambda a: a.Impl.SendGoalService.Event,
    'GetResult_Request': lambda a: a.Impl.GetResultService.Request,
    'GetResult_Response': lambda a: a.Impl.GetResultService.Response,
    'GetResult_Event': lambda a: a.Impl.GetResultService.Event,
}
# rclpy's names of the primitive types in get_fields_and_field_types() -> the .msg names
PRIMITIVE = {'boolean': 'bool', 'octet': 'byte'}


def _rclpy_fields(cls) -> dict[str, str]:
    """Field -> type as rclpy's class says, with message types as 'pkg/Name'."""
    return {
        k: PRIMITIVE.get(v, v).replace('sequence<', 'seq<')
        for k, v in cls.get_fields_and_field_types().items()
    }


def _rosbags_fields(store, msgtype: str) -> dict[str, str]:
    """The same from the rosbags typestore."""
    from rosbags.interfaces import Nodetype

    def name(desc) -> str:
        node, rest = desc
        if node == Nodetype.BASE:
            base, size = rest
            return base if not size else f'{base}<={size}'
        if node == Nodetype.NAME:
            pkg, _kind, short = rest.split('/')
            return f'{pkg}/{short}'
        inner, count = rest
        if node == Nodetype.ARRAY:
            return f'{name(inner)}[{count}]'
        return f'seq<{name(inner)}, {count}>' if count else f'seq<{name(inner)}>'

    return {f: name(d) for f, d in store.fielddefs[msgtype][1]}


@pytest.mark.parametrize('action', sorted(ACTIONS))
def test_every_derived_type_has_the_fields_rclpy_generated(action):
    store = make_typestore()
    for suffix, cls_of in SUFFIXES.items():
        msgtype = f'glory_msgs/action/{action}_{suffix}'
        assert register_type(store, msgtype), msgtype
        cls = cls_of(ACTIONS[action])
        want = _rclpy_fields(cls)
        got = _rosbags_fields(store, msgtype)
        assert list(got) == list(want), msgtype
        for field, kind in want.items():  # 'double' vs 'float64', ...: the message types agree
            if '/' in kind:
                assert got[field].replace('seq<', '').split(',')[0].rstrip('>') in kind, (
                    msgtype,
                    field,
                    got[field],
                    kind,
                )
        assert message_class(msgtype) is cls


def test_bytes_rclpy_serializes_decode_in_rosbags():
    store = make_typestore()
    msgtype = 'glory_msgs/action/FollowWaypoints_FeedbackMessage'
    assert register_type(store, msgtype)
    msg = FollowWaypoints.Impl.FeedbackMessage()
    msg.goal_id.uuid = list(range(16))
    msg.feedback.current_waypoint = 3
    msg.feedback.current_pose.pose.position.x = 1.25
    msg.feedback.cross_track = -0.0125
    msg.feedback.phase = 2
    got = store.deserialize_cdr(serialize_message(msg), msgtype)
    assert list(got.goal_id.uuid) == list(range(16))
    assert got.feedback.current_waypoint == 3
    assert got.feedback.current_pose.pose.position.x == 1.25
    assert got.feedback.cross_track == -0.0125 and got.feedback.phase == 2
    event = 'glory_msgs/action/NavigateToPose_SendGoal_Event'
    assert register_type(store, event)
    ev = NavigateToPose.Impl.SendGoalService.Event()
    req = NavigateToPose.Impl.SendGoalService.Request()
    req.goal.pose.pose.position.y = -0.4
    ev.request = [req]
    got = store.deserialize_cdr(serialize_message(ev), event)
    assert len(got.request) == 1 and got.request[0].goal.pose.pose.position.y == -0.4
    assert len(got.response) == 0


def test_service_derived_types_and_relative_names():
    store = make_typestore()
    for msgtype in ('std_srvs/srv/Trigger_Event', 'action_msgs/srv/CancelGoal_Response'):
        assert register_type(store, msgtype), msgtype
        assert message_class(msgtype).__name__ == msgtype.split('/')[-1]
    # 'GoalInfo[] goals_canceling' in CancelGoal.srv is action_msgs/msg/GoalInfo
    fields = dict(store.fielddefs['action_msgs/srv/CancelGoal_Response'][1])
    assert fields['goals_canceling'][1][0][1] == 'action_msgs/msg/GoalInfo'
    assert parse_derived('glory_msgs/msg/MotorCommand') is None
    assert parse_derived('glory_msgs/action/NavigateToPose').__class__ is type(None)
    assert not register_type(store, 'glory_msgs/action/NoSuchAction_Goal')
    with pytest.raises(MessageTypeError, match='no NoSuchAction_Goal'):
        message_class('glory_msgs/action/NoSuchAction_Goal')


def test_a_bag_of_action_topics_reads_back_with_its_schemas_and_type_hashes(tmp_path):
    from mcap.reader import make_reader
    from rosbags.highlevel import AnyReader

    store = make_typestore()
    feedback = 'glory_msgs/action/FollowPath_FeedbackMessage'
    status = 'action_msgs/msg/GoalStatusArray'
    assert register_type(store, feedback)
    rec = BagRecorder(tmp_path / 'bag', RecordOptions(), store)
    rec.add_topic('/follow_path/_action/feedback', feedback)
    rec.add_topic('/follow_path/_action/status', status)
    for i in range(20):
        fb = FollowPath.Impl.FeedbackMessage()
        fb.goal_id.uuid = [i] * 16
        fb.feedback.distance_along_path = 0.01 * i
        fb.feedback.cross_track = 0.001 * i
        rec.write('/follow_path/_action/feedback', 10**9 + i * 10**7, serialize_message(fb))
    st = GoalStatusArray(status_list=[GoalStatus(status=GoalStatus.STATUS_SUCCEEDED)])
    rec.write('/follow_path/_action/status', 2 * 10**9, serialize_message(st))
    rec.close()
    assert rec.error is None
    with BagReader(tmp_path / 'bag') as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        got = [m for _, _, m in reader.decoded(['/follow_path/_action/feedback'])]
    assert types['/follow_path/_action/feedback'] == feedback
    assert [m.feedback.distance_along_path for m in got] == [0.01 * i for i in range(20)]
    # a reader that knows none of these types: the bag's own schemas, checked against the
    # recorded type hashes (ROS's own: the graph reports the same for these topics)
    with AnyReader([tmp_path / 'bag']) as plain:
        digests = {c.topic: c.digest for c in plain.connections}
        first = next(plain.messages([c for c in plain.connections if c.msgtype == feedback]))
        assert list(plain.deserialize(first[2], feedback).goal_id.uuid) == [0] * 16
    assert digests['/follow_path/_action/feedback'] == store.hash_rihs01(feedback)
    with open(tmp_path / 'bag' / 'bag.mcap', 'rb') as f:
        reader = make_reader(f, validate_crcs=True)
        schemas = {s.name: s for s in reader.get_summary().schemas.values()}
        assert sum(1 for _ in reader.iter_messages()) == 21
    text = schemas[feedback].data.decode()
    assert schemas[feedback].encoding == 'ros2msg'
    assert text == message_definition(store, feedback)
    assert text.startswith('unique_identifier_msgs/UUID goal_id\n')
    assert 'MSG: glory_msgs/action/FollowPath_Feedback\n' in text
    assert 'MSG: unique_identifier_msgs/UUID\nuint8[16] uuid\n' in text


def test_a_type_not_installed_is_read_from_the_definition_the_bag_carries(tmp_path):
    """A foreign bag: its types come from its own schemas, ros2msg or ros2idl."""
    from glory_bag.typestore import register_definition
    from rosbags.typesys import Stores, get_typestore

    text = 'int32 count\nforeign_msgs/Inner inner\n' + '=' * 80 + '\nMSG: foreign_msgs/Inner\n'
    text += 'float64 value\n'
    store = get_typestore(Stores.ROS2_JAZZY)
    register_definition(store, 'foreign_msgs/msg/Outer', 'ros2msg', text)
    assert [f for f, _ in store.fielddefs['foreign_msgs/msg/Inner'][1]] == ['value']
    idl = (
        '=' * 80 + '\nIDL: foreign_msgs/msg/Point2\n'
        'module foreign_msgs { module msg { struct Point2 { double x; double y; }; }; };\n'
    )
    register_definition(store, 'foreign_msgs/msg/Point2', 'ros2idl', idl)
    assert [f for f, _ in store.fielddefs['foreign_msgs/msg/Point2'][1]] == ['x', 'y']
    with pytest.raises(BagError, match='no definition in the bag'):
        register_definition(store, 'foreign_msgs/msg/Nothing', 'ros2msg', '')
