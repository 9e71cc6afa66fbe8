"""One publisher per input (issue 24 Sec. 4): the gate's rule, without ROS."""

from glory_common.single_publisher import Publisher, SinglePublisherGate, qualify

PLANNER = Publisher('/glory_planner', 'aa')
STRAY = Publisher('/_ros2cli_123', 'bb')
PLANNER2 = Publisher('/glory_planner', 'cc')  # a second graph's planner


def test_the_first_publisher_matched_alone_is_the_source_and_its_sequence_is_checked():
    gate = SinglePublisherGate('/glory/motor_cmd')
    assert not gate.offer([], 1).taken  # a message before the graph lists its publisher
    assert gate.offer([PLANNER], 1).taken and gate.offer([PLANNER], 2).taken
    assert gate.source == PLANNER
    # a smaller sequence number: another writer the graph does not list yet
    v = gate.offer([PLANNER], 1)
    assert not v.taken and "out of /glory_planner's sequence (1 after 2)" in v.reason
    assert gate.offer([PLANNER], 5).taken  # gaps forward are lost samples, not a stranger


def test_any_other_publisher_refuses_every_message_and_is_named_until_it_leaves():
    gate = SinglePublisherGate('/glory/motor_cmd')
    assert gate.offer([PLANNER], 1).taken
    for seq in (2, 3):
        v = gate.offer([PLANNER, STRAY], seq)
        assert not v.taken and v.others == ('/_ros2cli_123',)
        assert '/_ros2cli_123 also publishes on /glory/motor_cmd' in v.reason
    assert gate.refused == 2 and 'every message refused' in gate.last_refusal
    assert gate.offer([PLANNER], 4).taken  # the stray left


def test_a_named_source_only_and_never_two_of_its_name():
    gate = SinglePublisherGate('/glory/motor_cmd', '/glory_planner')
    v = gate.offer([STRAY], 1)
    assert not v.taken and 'taken only from /glory_planner' in v.reason
    assert gate.offer([STRAY, PLANNER], 1).reason.startswith('/_ros2cli_123 also publishes')
    gate = SinglePublisherGate('/glory/motor_cmd', '/glory_planner')
    v = gate.offer([PLANNER, PLANNER2], 1)
    assert not v.taken and 'two publishers of node /glory_planner' in v.reason


def test_a_source_that_left_is_released_and_the_next_chosen_by_the_same_rule():
    gate = SinglePublisherGate('/glory/motor_cmd')
    assert gate.offer([PLANNER], 900).taken
    assert gate.offer([PLANNER2], 1).taken  # the respawned planner, numbering from 1
    assert gate.source == PLANNER2


def test_qualify():
    assert qualify('glory_planner', '/') == '/glory_planner'
    assert qualify('glory_planner', '/robot1') == '/robot1/glory_planner'
    assert qualify('/x/y', '/robot1') == '/x/y' and qualify('', '/a') == ''
