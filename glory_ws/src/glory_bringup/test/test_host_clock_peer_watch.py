"""The two-host parts without ROS: a host's own clock (host_clock), the peer watch (peer_watch)."""

from __future__ import annotations

from glory_bringup.host_clock import HostClock
from glory_bringup.peer_watch import PeerChange, PeerWatch
import pytest


def _feed(clock: HostClock, wall0: float, wall1: float, rate: float, world0: float) -> float:
    """World samples every 10 ms of wall time from wall0 to wall1 at ``rate``; the last world."""
    n = round((wall1 - wall0) / 0.01)
    world = world0
    for i in range(n + 1):
        world = world0 + rate * i * 0.01
        clock.on_world(world, wall0 + i * 0.01)
    return world


def test_the_host_clock_follows_runs_on_through_a_cut_and_never_goes_back():
    clock = HostClock(window=2.0, stale=0.1)
    assert clock.now(0.0) is None
    world = _feed(clock, 0.0, 3.0, 0.8, 10.0)  # a world slower than real time
    assert clock.rate == pytest.approx(0.8, abs=1e-6)
    reading = clock.now(3.0)
    assert reading.following and reading.time == pytest.approx(world)
    # the link is cut for 2 s: the host's time runs on at the measured rate
    cut = clock.now(5.0)
    assert not cut.following and cut.time == pytest.approx(world + 0.8 * 2.0, abs=1e-6)
    # the world comes back behind the host (it slowed during the cut): no step back
    clock.on_world(world + 1.0, 5.0)
    back = clock.now(5.0)
    assert back.time >= cut.time and clock.rate == pytest.approx(0.4)
    times = [clock.now(5.0 + 0.01 * i).time for i in range(50)]
    assert all(b >= a for a, b in zip(times[:-1], times[1:], strict=True))
    # the world ahead again: the host follows it
    clock.on_world(world + 5.0, 5.6)
    assert clock.now(5.6).time == pytest.approx(world + 5.0)


def test_peer_watch_names_the_missing_the_joined_and_the_left():
    watch = PeerWatch(['glory_tracker', 'glory_sim'], 'camera', grace=5.0, remind=30.0, start=0.0)
    assert watch.update(['glory_planner'], 1.0) == []  # within the grace
    (missing,) = watch.update(['glory_planner'], 5.0)
    assert missing.change is PeerChange.MISSING and missing.nodes == ('glory_tracker', 'glory_sim')
    assert missing.text() == (
        'expected on the camera host and not on the graph for 5.0 s: glory_tracker, glory_sim'
    )
    assert watch.update([], 6.0) == []  # said once per remind period
    (joined,) = watch.update(['glory_tracker', 'glory_sim'], 7.0)
    assert joined.change is PeerChange.JOINED and watch.missing == ()
    assert joined.text() == 'camera host: glory_tracker, glory_sim on the graph'
    assert watch.update(['glory_sim'], 10.0) == []  # gone for 3 s: not yet
    (left,) = watch.update(['glory_sim'], 12.5)
    assert left.change is PeerChange.LEFT and left.nodes == ('glory_tracker',)
    assert 'left the graph (not seen for 5.5 s)' in left.text()
    assert watch.missing == ('glory_tracker',)
