"""Two planner nodes in one arena through real DDS (issue 26 phase B): /robot1 and /robot2
(``-r __ns:=/robotK``, ``arena_robots:=[robot1,robot2]``, the wall clock), the test playing
the tracker and the simulator (glory_testing.arena_feed: each ball at rest, then an ideal
follower of its FOLLOWING reservation). Both publish reservations the other receives (HOLDING
at their poses); a goal on /robot2/goal_pose makes robot2's reservation PENDING, then
FOLLOWING with a route, and robot2 commands its weights; robot1's goal on robot2's goal is
rejected (GOAL_TAKEN, in the status text; by navigate_to_pose, in the result); a path is
UNSUPPORTED; a reservation with NaN samples on /robot1/glory/reservation is refused and
counted, the node lives on; ~/stop brakes robot2; a planner whose namespace is not in the
roster, or a bad roster, exits 2 with one line."""

import math

from glory_msgs.action import FollowPath, NavigateToPose
from glory_msgs.msg import PlannerStatus
from glory_msgs.msg import Reservation as ReservationMsg
from glory_testing import script_path, wait_for
from glory_testing.arena_feed import ArenaFeed, seconds
import numpy as np
import pytest
from rclpy.action import ActionClient
from std_srvs.srv import Trigger

pytestmark = pytest.mark.slow

NODE = script_path('glory_planner', 'planner_node.py')
ROSTER = ('robot1', 'robot2')
STARTS = {'robot1': (0.6, 0.6), 'robot2': (1.8, 0.6)}
GOAL2 = (1.8, 2.0)
HOLDING, PENDING = ReservationMsg.HOLDING, ReservationMsg.PENDING
FOLLOWING = ReservationMsg.FOLLOWING


def action_result(ros_node, client, goal):
    """Send ``goal`` through ``client``, wait for its result (the Result message)."""
    assert client.wait_for_server(timeout_sec=30.0)
    fut = ros_node.call(lambda: client.send_goal_async(goal))
    wait_for(fut.done, 20)
    handle = fut.result()
    assert handle.accepted
    res = ros_node.call(handle.get_result_async)
    wait_for(res.done, 30)
    return res.result().result


def _nodes(start_node) -> dict:
    procs = {}
    for r in ROSTER:
        procs[r] = start_node(
            NODE,
            params={'arena_robots': list(ROSTER), 'diagnostics_period': 0.5},
            ros_args=['-r', f'__ns:=/{r}'],
            name=f'planner_{r}',
        )
    for proc in procs.values():
        proc.wait_log('planner ready', 60)
        assert 'arena: ' in proc.log()
    return procs


def test_two_planners_share_an_arena_through_dds(start_node, ros_node):
    procs = _nodes(start_node)
    feed = ArenaFeed(ros_node, STARTS)
    fake = feed.node.create_publisher(ReservationMsg, '/robot1/glory/reservation', 10)
    wait_for(feed.matched, 30)
    # both hold at their poses and hear each other
    for r in ROSTER:
        wait_for(lambda r=r: feed.newest(r, HOLDING) is not None, 30)
        held = feed.newest(r, HOLDING)
        assert held.robot == r and len(held.x) == 1
        assert (held.x[0], held.y[0]) == pytest.approx(STARTS[r], abs=0.01)
    for r, other in (('robot1', 'robot2'), ('robot2', 'robot1')):
        wait_for(lambda r=r, o=other: feed.diag_values(r).get(f'arena_peer_{o}') == 'ok', 30)
    n0 = len(feed.cmds['robot2'])

    # a goal for robot2: PENDING (announced at once), then FOLLOWING with a route
    feed.send_goal('robot2', *GOAL2)
    wait_for(lambda: feed.newest('robot2', PENDING) is not None, 20)
    pending = feed.newest('robot2', PENDING, first=True)
    assert (pending.goal.x, pending.goal.y) == pytest.approx(GOAL2)
    assert (pending.x[0], pending.y[0]) == pytest.approx(STARTS['robot2'], abs=0.02)
    wait_for(lambda: feed.newest('robot2', FOLLOWING) is not None, 30)
    route = feed.newest('robot2', FOLLOWING, first=True)
    assert len(route.x) > 50 and route.dt == pytest.approx(0.1)
    assert (route.x[0], route.y[0]) == pytest.approx(STARTS['robot2'], abs=0.02)
    assert (route.x[-1], route.y[-1]) == pytest.approx(GOAL2, abs=1e-6)
    assert max(route.speed) == pytest.approx(0.16, abs=0.01)  # schedule_speed_max
    # planned batch_window after the wait began, moving commit_delay after that
    assert seconds(route.t_start) >= seconds(pending.t_start) + 0.3 + 0.6 - 1e-6
    assert seconds(route.t_start) >= seconds(route.header.stamp) + 0.3 - 1e-6

    # the status that says so is the next one after the route (its own timer): waited for
    def texts() -> list[str]:
        return [s.text for s in feed.status['robot2'].messages]

    wait_for(lambda: any(t.startswith('planned (') for t in texts()), 20)
    assert any('accepted: planning with robot1' in t for t in texts()), texts()[-5:]
    # robot2 commands its weights once its start comes (on /robot2 only)
    t_start = seconds(route.t_start)

    def moving():
        later = [c for c in feed.cmds['robot2'].messages[n0:] if seconds(c.header.stamp) > t_start]
        return any(np.any(c.direction) for c in later)

    wait_for(moving, 20)

    # robot1 asks for robot2's goal: rejected, GOAL_TAKEN in the status text
    feed.status['robot1'].clear()
    feed.send_goal('robot1', GOAL2[0], GOAL2[1] + 0.05)

    def taken():
        return [s for s in feed.status['robot1'].messages if '[GOAL_TAKEN]' in s.text]

    wait_for(taken, 20)
    st = taken()[0]
    assert 'robot2' in st.text and st.phase == PlannerStatus.REJECTED, st.text
    assert 'GOAL_TAKEN' in procs['robot1'].log()
    # the same by robot1's navigate_to_pose: the result carries the verdict; a path for
    # robot2 is refused (only pose goals are planned together)
    nav = NavigateToPose.Goal()
    nav.pose.header.frame_id = 'map'
    nav.pose.pose.position.x, nav.pose.pose.position.y = GOAL2[0] - 0.05, GOAL2[1]
    result = action_result(
        ros_node, ActionClient(feed.node, NavigateToPose, '/robot1/navigate_to_pose'), nav
    )
    assert result.error_code == NavigateToPose.Result.GOAL_TAKEN, result.error_msg
    assert 'robot2' in result.error_msg
    client = ActionClient(feed.node, FollowPath, '/robot2/follow_path')
    result = action_result(ros_node, client, FollowPath.Goal())
    assert result.error_code == FollowPath.Result.UNSUPPORTED and 'pose goals' in result.error_msg

    # a reservation with NaN samples on robot1's topic: refused, counted, robot2 lives on
    bad = ReservationMsg(robot='robot1', state=HOLDING, dt=0.1, x=[math.nan], y=[0.6])
    bad.speed = [0.0]
    bad.header.stamp = bad.t0 = feed.node.get_clock().now().to_msg()
    for _ in range(3):
        fake.publish(bad)
    wait_for(lambda: int(feed.diag_values('robot2').get('arena_refused_not_finite', 0)) >= 3, 20)
    values = feed.diag_values('robot2')
    assert values['arena_peer_robot1'] == 'ok' and values['arena_mode'] == 'following'
    assert values['arena_brakes'] == '0' and values['arena_plans'] == '1'
    log = procs['robot2'].log()
    assert log.count('non-finite samples: refused and counted') == 1, log[-3000:]
    n1 = len(feed.res['robot2'])
    wait_for(lambda: len(feed.res['robot2']) > n1 + 5, 10)  # it lives on, publishing
    assert all(p.alive() for p in procs.values())
    # the reservations came every publish_period (0.1 s), none as late as a silence
    for r in ROSTER:
        gaps = feed.gaps(r)
        assert np.max(gaps) < 0.4, np.sort(gaps)[-5:]  # peer_timeout: a silence

    # ~/stop: robot2 drops its goal and brakes (BRAKING for robot1). Its answer (at rest)
    # is the planner's, as for one robot: not waited for (the ball here follows no physics)
    stop = feed.node.create_client(Trigger, '/robot2/glory_planner/stop')
    assert stop.wait_for_service(timeout_sec=20.0)
    n2 = len(feed.res['robot2'])
    ros_node.call(lambda: stop.call_async(Trigger.Request()))
    wait_for(
        lambda: ReservationMsg.BRAKING in [m.state for m in feed.res['robot2'].messages[n2:]], 20
    )
    wait_for(
        lambda: 'goal dropped, braking to rest' in feed.status['robot2'].messages[-1].text, 10
    )
    wait_for(lambda: 'braking' in feed.diag_values('robot1').get('arena_peer_robot2', ''), 10)


def test_a_planner_outside_the_roster_exits_2_in_one_line(start_node):
    for ns, params in [
        ('/robot3', {'arena_robots': ['robot1', 'robot2']}),
        ('/robot1', {'arena_robots': ['robot1', 'robot1']}),
        ('/robot1', {'arena_robots': ['robot1', 'rover']}),
    ]:
        proc = start_node(NODE, params=params, ros_args=['-r', f'__ns:={ns}'])
        wait_for(lambda p=proc: not p.alive(), 60)
        log = proc.log()
        assert proc.popen.returncode == 2, log
        lines = [ln for ln in log.splitlines() if 'arena_robots' in ln]
        assert len(lines) == 1 and 'Traceback' not in log, log
