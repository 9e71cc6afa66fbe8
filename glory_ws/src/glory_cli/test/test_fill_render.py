"""ROS-free cores of glory_cli: VALUES -> message (fill), message -> YAML/CSV (render), type
lookup by name. No DDS, no processes."""

import os

from glory_cli.fill import FieldError, fill_message, parse_values
from glory_cli.interfaces import InterfaceError, all_interfaces, get_message, split_name
from glory_cli.render import to_csv, to_yaml
import pytest
import yaml


def test_types_come_from_the_ament_index_not_a_list():
    msgs = all_interfaces('msg')
    assert 'msg/PlannerStatus' in msgs['glory_msgs']
    assert 'msg/PoseStamped' in msgs['geometry_msgs']
    assert 'srv/Trigger' in all_interfaces('srv')['std_srvs']
    assert get_message('geometry_msgs/PoseStamped') is get_message('geometry_msgs/msg/PoseStamped')
    with pytest.raises(InterfaceError, match="Unknown package 'nope'"):
        get_message('nope/msg/X')
    with pytest.raises(InterfaceError, match='Invalid name'):
        split_name('a/b/c/d', 'msg')


def test_omitted_fields_keep_their_defaults_and_stamps_are_setters():
    pose = get_message('geometry_msgs/msg/PoseStamped')()
    assert fill_message(pose, parse_values('{pose: {position: {x: 1}}}'), expand_stamps=True) == []
    assert pose.pose.position.x == 1.0 and pose.pose.orientation.w == 1.0
    setters = fill_message(pose, {'header': 'auto'}, expand_stamps=True)
    assert len(setters) == 1
    stamp = get_message('builtin_interfaces/msg/Time')(sec=7, nanosec=8)
    setters[0](stamp)
    assert (pose.header.stamp.sec, pose.header.stamp.nanosec) == (7, 8)
    with pytest.raises(FieldError, match="field 'header'"):
        fill_message(pose, {'header': 'auto'})  # without expansion 'auto' is just a bad value


@pytest.mark.parametrize(
    ('type_name', 'values', 'match'),
    [
        ('std_msgs/msg/Int8', {'data': 300}, r"field 'data': 300 is out of range for int8"),
        ('std_msgs/msg/UInt64', {'data': 2**64}, 'out of range for uint64'),
        ('std_msgs/msg/Float32', {'data': 1e39}, 'out of range for float32'),
        ('std_msgs/msg/Int32', {'data': 1.5}, 'expected an integer'),
        ('std_msgs/msg/Int32', {'data': True}, 'expected an integer'),
        ('std_msgs/msg/String', {'data': [1]}, 'expected a string'),
        ('std_msgs/msg/Float64MultiArray', {'data': 3}, 'expected a list'),
        ('geometry_msgs/msg/Pose', {'position': {'w': 1}}, r"no field 'w' \(in 'position.w'\)"),
        ('nav_msgs/msg/Path', {'poses': [{}, {'pose': {'x': 1}}]}, r"'poses\[1\].pose.x'"),
    ],
)
def test_bad_values_name_the_field(type_name, values, match):
    with pytest.raises(FieldError, match=match):
        fill_message(get_message(type_name)(), values)


def test_yaml_errors_say_where():
    with pytest.raises(FieldError, match='line 1, column'):
        parse_values('{a: [1, 2}')
    assert parse_values('') == {}


def test_render_is_ros2cli_yaml_and_csv():
    cls = get_message('sensor_msgs/msg/JointState')
    msg = cls(name=['a' * 5], position=[float(i) for i in range(4)])
    assert to_yaml(msg, truncate_length=2) == (
        "header:\n  stamp:\n    sec: 0\n    nanosec: 0\n  frame_id: ''\nname:\n- aa...\n"
        "position:\n- 0.0\n- 1.0\n- '...'\nvelocity: []\neffort: []\n"
    )
    assert to_yaml(msg, no_str=True).count('<string length: <') == 2
    assert to_csv(msg, truncate_length=2) == '0,0,,aa...,0.0,1.0,...,,'
    byte_msg = get_message('std_msgs/msg/ByteMultiArray')(data=[b'\x00', b'\xff'])
    assert yaml.safe_load(to_yaml(byte_msg))['data'] == ['\x00', 'ÿ']


@pytest.mark.parametrize(
    ('text', 'shown', 'nested'),
    [  # ros2cli's (rosidl_adapter's) reading of .msg lines, quirks included
        ('# a comment', None, None),
        ('##', '##', None),  # nothing left of the comment: printed
        ('#     [fx  0 cx]', '#     [fx  0 cx]', None),  # a lone [unit] is no comment
        ('    # indented', '    # indented', None),
        ('std_msgs/Header header # the header', 'std_msgs/Header header #', 'std_msgs/msg/Header'),
        ('Point goal #position', 'Point goal', 'geometry_msgs/msg/Point'),
        ('uint8 IDLE=0 # nothing', 'uint8 IDLE=0 #', None),
        ('string<=22 name', 'string<=22 name', None),
        ('Header header', 'Header header', 'std_msgs/msg/Header'),
        ('geometry_msgs/Pose[] poses', 'geometry_msgs/Pose[] poses', 'geometry_msgs/msg/Pose'),
        ('---', '---', None),
    ],
)
def test_interface_lines_read_as_ros2cli_reads_them(text, shown, nested):
    from glory_cli.verbs.interface import Line

    line = Line('geometry_msgs', text)
    assert (None if line.comment_only else line.plain) == shown
    assert line.nested_type == nested


def test_the_cli_dds_profile_is_applied_only_when_nobody_chose_one(monkeypatch):
    import xml.etree.ElementTree as ET

    from glory_common import session
    from glory_common.dds import DDS_PROFILE, ENV

    ns = '{http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles}'
    root = ET.parse(DDS_PROFILE).getroot()
    period = root.find(f'{ns}data_writer/{ns}times/{ns}heartbeatPeriod')
    assert (period.findtext(f'{ns}sec'), period.findtext(f'{ns}nanosec')) == ('0', '100000000')
    monkeypatch.delenv(ENV, raising=False)
    monkeypatch.setenv('GLORY_DDS_PROFILE', '0')
    session.apply_dds_profile()
    assert ENV not in os.environ
    monkeypatch.delenv('GLORY_DDS_PROFILE')
    session.apply_dds_profile()
    assert os.environ[ENV] == str(DDS_PROFILE)
    monkeypatch.setenv(ENV, '/users/own.xml')
    session.apply_dds_profile()
    assert os.environ[ENV] == '/users/own.xml'
