"""glory_sim.lockstep without ROS: the command queue's bounds and the tracker gate."""

from __future__ import annotations

import threading

from glory_sim.lockstep import CommandQueue, TrackerGate
import pytest


def test_overflow_drops_the_oldest_and_counts():
    q: CommandQueue[int] = CommandQueue(depth=3, max_age_s=0.05)
    results = [q.push(i, 0.0) for i in range(5)]
    assert results == [True, True, True, False, False]
    assert q.counters.overflowed == 2 and q.counters.received == 5
    assert [q.pop(10.0) for _ in range(4)] == [2, 3, 4, None]  # unstamped: never stale


def test_a_command_stamped_before_its_step_is_dropped_and_counted():
    q: CommandQueue[str] = CommandQueue(depth=10, max_age_s=0.05)
    q.push('old', 1.00)
    q.push('older', 0.5)
    q.push('current', 1.97)
    q.push('ahead', 2.10)
    assert q.pop(2.0) == 'current'
    assert q.counters.stale == 2
    assert q.pop(2.0) == 'ahead'
    assert q.pop(2.0) is None


def test_wait_pop_times_out_and_stops():
    q: CommandQueue[int] = CommandQueue(depth=2, max_age_s=1.0)
    stop = threading.Event()
    assert q.wait_pop(0.0, 0.05, stop) is None
    threading.Timer(0.05, lambda: q.push(7, 0.0)).start()
    assert q.wait_pop(0.0, 30.0, stop) == 7
    stop.set()
    assert q.wait_pop(0.0, 30.0, stop) is None


def test_tracker_gate_waits_for_the_frame():
    gate = TrackerGate()
    stop = threading.Event()
    assert not gate.wait_for(0.1, 0.05, stop)
    threading.Timer(0.05, lambda: gate.seen(0.1)).start()
    assert gate.wait_for(0.1, 30.0, stop)


@pytest.mark.parametrize(('depth', 'age'), [(0, 0.05), (5, 0.0)])
def test_bad_bounds_are_refused(depth, age):
    with pytest.raises(ValueError, match='depth'):
        CommandQueue(depth, age)
