"""glory_planner.arena_plan.verdicts.EventLog: a member's verdicts, bounded, read by index."""

from __future__ import annotations

from glory_planner.arena_plan.verdicts import ArenaEvent, ArenaVerdict, EventLog


def _ev(k: int) -> ArenaEvent:
    return ArenaEvent(float(k), 'robot1', ArenaVerdict.PLANNED, f'event {k}')


def test_the_log_keeps_the_newest_and_readers_keep_their_place_by_the_total():
    log = EventLog(keep=4)
    assert log.last is None and len(log) == 0 and log.total == 0 and log.since(0) == []
    for k in range(3):
        log.append(_ev(k))
    assert [e.t for e in log.since(0)] == [0.0, 1.0, 2.0]
    assert [e.t for e in log.since(2)] == [2.0] and log.since(3) == []
    for k in range(3, 10):  # 10 in all, 4 kept
        log.append(_ev(k))
    assert log.total == 10 and len(log) == 4 and log.last.t == 9.0 and log[-1].t == 9.0
    assert [e.t for e in log] == [6.0, 7.0, 8.0, 9.0]
    # a reader at 8 gets 8 and 9; one far behind gets what is kept, never a duplicate
    assert [e.t for e in log.since(8)] == [8.0, 9.0]
    assert [e.t for e in log.since(1)] == [6.0, 7.0, 8.0, 9.0]
    assert log.since(10) == []


def test_a_member_s_log_stays_bounded_over_many_goals():
    log = EventLog()
    for k in range(10_000):
        log.append(_ev(k))
    assert len(log) == 256 and log.total == 10_000 and log.last.t == 9999.0
