"""The arena's robot names, namespaces and bag topics (glory_common.arena_names; pure)."""

from glory_common.arena_names import (
    bag_robot,
    in_namespace,
    robot_names,
    robot_topic,
    robots_in,
)
import pytest

ARENA = {
    '/robot1/glory/pose',
    '/robot2/glory/pose',
    '/robot2/glory/sim/odom',
    '/robot10/glory/pose',  # not a robot's name: robot1 .. robot9
    '/camera/image_raw',
    '/diagnostics',
}


def test_names_namespaces_and_topics():
    assert robot_names(3) == ('robot1', 'robot2', 'robot3')
    for bad in (0, 5):
        with pytest.raises(ValueError, match='1..4 robots'):
            robot_names(bad)
    assert robot_topic('robot2', '/glory/pose') == '/robot2/glory/pose'
    assert robot_topic('robot2', 'goal_pose') == '/robot2/goal_pose'
    assert robot_topic('', 'glory/pose') == '/glory/pose'
    with pytest.raises(ValueError, match='robot1 .. robot9'):
        robot_topic('robotX', '/glory/pose')
    assert robots_in(ARENA) == ('robot1', 'robot2')
    assert in_namespace('/robot2/glory/pose', 'robot2')
    assert not in_namespace('/robot2/glory/pose', 'robot1')
    assert not in_namespace('/robot22/x', 'robot2')
    assert in_namespace('/glory/pose', '') and not in_namespace('/robot1/glory/pose', '')


def test_which_robot_a_bag_report_reads():
    track = ('/glory/pose',)
    assert bag_robot(ARENA, 'robot2', track) == 'robot2'
    with pytest.raises(ValueError, match=r'of 2 robots \(robot1, robot2\): choose one'):
        bag_robot(ARENA, '', track)
    with pytest.raises(ValueError, match=r'no topics under /robot3 \(robots found: robot1'):
        bag_robot(ARENA, 'robot3', track)
    assert bag_robot({'/glory/pose', '/robot1/glory/pose'}, '', track) == ''  # one robot's
    assert bag_robot({'/robot3/glory/pose'}, '', track) == 'robot3'  # one namespace only
    with pytest.raises(ValueError, match='leave out --robot'):
        bag_robot({'/glory/pose'}, 'robot1', track)


def test_arena_topics_share_the_camera_and_give_every_robot_the_rest():
    from glory_common.arena_names import arena_topics

    got = arena_topics(['/camera/image_raw', '/glory/pose', '/goal_pose', '/diagnostics'], 2)
    assert got == (
        '/camera/image_raw',
        '/diagnostics',
        '/robot1/glory/pose',
        '/robot1/goal_pose',
        '/robot2/glory/pose',
        '/robot2/goal_pose',
    )
    with pytest.raises(ValueError, match='1..4'):
        arena_topics(['/glory/pose'], 5)
