"""The planner node's pure helpers, without ROS: the stop-sequence schedule and its worker,
the output-loss monitor, the route message of an accepted goal."""

from concurrent.futures import Future

from glory_planner.output_monitor import OutputMonitor
from glory_planner.planner import Planner, PlannerConfig
from glory_planner.stop_schedule import DelayedStopWorker, StopSchedule, cruise_for
from glory_planner.stop_sequence import StopSequenceConfig
from glory_planner.stop_worker import StopSequenceWorker
import pytest

CFG = StopSequenceConfig(stop_sequence_period=0.5, stop_cruise_time=0.25)


def test_the_schedule_skips_while_busy_and_predicts_the_smoothed_delay():
    jobs, renewed = [], []
    sched = StopSchedule(CFG, lambda: None, jobs.append, renew=lambda: renewed.append(1))
    sched.tick(0.0)
    assert len(jobs) == 1 and jobs[0].cruise_s == pytest.approx(0.25) and sched.busy
    sched.tick(0.5)  # still computing: skipped, the last one renewed
    assert len(jobs) == 1 and sched.skipped_busy == 1 and renewed == [1]
    sched.done(object(), 0.6)  # a sequence computed in 0.6 s
    assert sched.wall == pytest.approx(0.18) and not sched.busy
    sched.tick(1.0)
    assert jobs[1].cruise_s == pytest.approx(cruise_for(CFG, 0.18)) and jobs[1].t == 1.0
    sched.done(None, 5.0)  # refused: the smoothed delay stays
    assert sched.wall == pytest.approx(0.18)


@pytest.mark.parametrize(
    ('delay', 'ticks', 'arrivals'),
    [
        (0.0, [0.0, 0.5, 1.0, 1.5], [0.0, 0.5, 1.0, 1.5]),
        (0.6, [0.0, 1.0], [0.6, 1.6]),  # the tick at 0.5 s is skipped: 2 periods per renewal
        (1.2, [0.0, 1.5], [1.2]),
    ],
)
def test_the_in_process_worker_renews_as_the_node_timer_does(delay, ticks, arrivals):
    got = []
    worker = DelayedStopWorker(
        CFG, lambda: 'state', lambda st, c: ('plan', c), lambda p, t, t0: got.append(t), delay
    )
    for k in range(200):  # 2 s at 100 steps/s
        worker.tick(k * 0.01)
    assert [round(t, 2) for t, _ in worker.computed] == ticks
    assert [round(t, 2) for t in got] == arrivals
    assert all(c == pytest.approx(cruise_for(CFG, delay)) for _, (_, c) in worker.computed)


class _Out:
    def __init__(self) -> None:
        self.sent, self.renewed, self.stamps = [], 0, []

    def publish(self, plan, wall, t) -> None:
        self.sent.append(plan)
        self.stamps.append(t)

    def renew(self) -> None:
        self.renewed += 1


def _worker(result, planner=None):
    """A StopSequenceWorker whose 'process' finishes when the test says (futures by hand)."""
    futures = []

    def submit(fn, *args):
        fut = Future()
        futures.append((fut, result))
        return fut

    out, logs = _Out(), []
    pl = planner or Planner(PlannerConfig())
    clock = iter(x * 0.1 for x in range(1000))
    w = StopSequenceWorker(pl, submit, out, lambda: next(clock), logs.append, logs.append)
    return w, futures, out, logs


def test_the_worker_clears_at_once_when_there_is_nothing_to_stop():
    w, futures, out, _ = _worker('plan')
    w.tick(0.0)  # no estimate yet: a clear, no computation
    assert out.sent == [None] and not futures and w.stats.cleared == 1 and not w.schedule.busy


class _Plan:
    n_steps = 7
    cpu_s = 0.012


def test_the_worker_publishes_a_computed_sequence_and_renews_while_busy():
    pl = Planner(PlannerConfig())
    pl.on_pose(0.0, 0.0, 0.0, None, 0.0, 0.0)
    pl.set_goal(1.0, 1.0, 'map', 0.0)
    w, futures, out, logs = _worker(_Plan(), pl)
    w.tick(0.25)
    assert len(futures) == 1 and w.schedule.busy and out.sent == []
    w.tick(0.5)
    assert out.renewed == 1 and w.stats.skipped_busy == 1 and len(futures) == 1
    fut, plan = futures[0]
    fut.set_result(plan)
    assert out.sent == [plan] and w.stats.published == 1 and w.stats.steps == 7
    # stamped with its snapshot's time, not the time it was done (the robot judges its age)
    assert out.stamps == [0.25] and w.stats.cpu_ms == 12.0
    assert not w.schedule.busy and w.schedule.wall > 0 and not logs
    w.tick(1.0)
    futures[1][0].set_exception(RuntimeError('worker died'))
    assert out.sent == [plan] and w.stats.refused == 1 and 'worker died' in logs[-1]
    assert not w.schedule.busy  # the next tick computes again


def test_the_output_monitor_names_why_the_commands_go_nowhere():
    mon = OutputMonitor(sink_timeout=1.0, bridge_name='bridge', bridge_timeout=3.0)
    assert mon.check(0.0, subscribers=0) == ''  # not yet for long
    assert 'no subscriber' in mon.check(1.5, subscribers=0)
    assert mon.check(2.0, subscribers=1) == ''
    mon.on_status('someone else', 2, 'broken', 2.0)
    assert mon.check(2.1, subscribers=1) == ''
    mon.on_status('bridge', 2, 'serial port gone', 2.2)
    assert 'ERROR (serial port gone)' in mon.check(2.3, subscribers=1)
    mon.on_status('bridge', 0, 'ok', 2.4)
    assert mon.check(5.0, subscribers=1) == ''
    assert 'silent for 3.6 s' in mon.check(6.0, subscribers=1)


def test_the_route_message_is_the_accepted_goals_points_stamped_with_its_acceptance():
    from builtin_interfaces.msg import Time
    from glory_planner.goals import GoalKind, GoalRequest
    from glory_planner.messages import route_message

    pl = Planner(PlannerConfig(strategy='closed_loop'))
    pts = ((0.5, 0.5), (0.9, 0.6), (1.1, 1.0))
    req = GoalRequest(GoalKind.WAYPOINTS, pts, ('map',) * 3, stop_at_waypoints=True)
    assert pl.start_goal(req, 0.0).accepted
    stamp = Time(sec=12, nanosec=340_000_000)
    msg = route_message(pl, stamp)
    assert msg.header.frame_id == 'map' and msg.header.stamp == stamp
    assert [(p.pose.position.x, p.pose.position.y) for p in msg.poses] == list(pts)
    assert all(p.header.stamp == stamp and p.header.frame_id == 'map' for p in msg.poses)
    assert all(p.pose.position.z == pytest.approx(pl.robot.R) for p in msg.poses)
    refused = GoalRequest(GoalKind.PATH, ((9.0, 9.0), (9.5, 9.0)), ('map',) * 2, path_frame='map')
    assert not pl.start_goal(refused, 1.0).accepted  # a refusal leaves the accepted route
    assert len(route_message(pl, stamp).poses) == 3
    topic = GoalRequest.pose(0.7, 0.2, '', from_topic=True)  # an empty frame taken as map
    assert pl.start_goal(topic, 2.0).accepted
    (only,) = route_message(pl, stamp).poses
    assert (only.pose.position.x, only.pose.position.y, only.header.frame_id) == (0.7, 0.2, 'map')
