"""glory_sim.onboard_stop: the microcontroller's stop-sequence rule for a robot without radio
(docs/radio_protocol.md section 7): fresh within stop_max_age, runs once, then hold; new
commands take over; an empty message clears; a malformed one is refused."""

from glory_sim.onboard_stop import OnboardStop
import pytest

SEQ = [1, 0, 0, 0] * 2 + [0, -1, 0, 0] * 3  # 5 steps


def _silence(rule: OnboardStop, t0: float, n: int, dt: float = 0.01) -> list:
    return [rule.next_status(t0 + k * dt) for k in range(n)]


def test_runs_on_the_command_timeout_once_then_holds():
    rule = OnboardStop(0.3, 1.0)
    assert rule.store(SEQ, 0.0) == ''
    rule.on_command(0.5)
    out = _silence(rule, 0.51, 60)
    ran = [s for s in out if s is not None]
    assert ran == [(1, 0, 0, 0)] * 2 + [(0, -1, 0, 0)] * 3
    first = next(k for k, s in enumerate(out) if s is not None)
    assert 0.51 + first * 0.01 > 0.5 + 0.3  # not before the watchdog
    assert rule.counters.runs == 1 and rule.counters.steps == 5
    # runs once: the next silence after new commands holds
    rule.on_command(2.0)
    assert all(s is None for s in _silence(rule, 2.01, 60))
    assert rule.counters.holds == 1


def test_a_stale_sequence_does_not_run():
    rule = OnboardStop(0.3, 1.0)
    rule.store(SEQ, 0.0)
    rule.on_command(1.5)  # trigger at 1.8 s: 1.8 s after the sequence > 1.0 + 0.3
    assert all(s is None for s in _silence(rule, 1.51, 60))
    assert rule.counters.stale == 1 and rule.counters.runs == 0


def test_the_age_counts_from_when_the_sequence_was_computed_not_when_it_arrived():
    # computed at 0.0 s, delivered 0.9 s later (a slow computation, a late message): at the
    # trigger (1.5 + 0.3 s) it is 1.8 s old, over stop_max_age + watchdog, so it does not run,
    # although it arrived only 0.9 s before
    rule = OnboardStop(0.3, 1.0)
    assert rule.store(SEQ, 0.9, computed=0.0) == ''
    rule.on_command(1.5)
    assert all(s is None for s in _silence(rule, 1.51, 60))
    assert rule.counters.stale == 1 and rule.counters.runs == 0
    # computed at 0.0 s, a trigger at 1.2 s: 1.2 s old, within 1.0 + 0.3 s, it runs
    rule = OnboardStop(0.3, 1.0)
    assert rule.store(SEQ, 0.5, computed=0.0) == ''
    rule.on_command(0.9)
    assert any(s is not None for s in _silence(rule, 0.91, 60)) and rule.counters.runs == 1


def test_a_sequence_stamped_after_its_arrival_is_refused():
    rule = OnboardStop(0.3, 1.0)
    assert rule.store(SEQ, 5.0, computed=5.0) == ''
    why = rule.store([0, 0, 1, 0] * 3, 5.1, computed=1.7e9)  # a wall-clock stamp, sim time
    assert 'another clock' in why and rule.counters.future == 1
    assert rule.stored_steps == 5  # the previous one kept
    assert rule.store(SEQ, 5.2, computed=5.24) == ''  # within the clocks' granularity


def test_new_commands_take_over_and_an_empty_message_clears():
    rule = OnboardStop(0.3, 1.0)
    rule.store([1, 0, 0, 0] * 100, 0.0)
    rule.on_command(0.1)
    out = _silence(rule, 0.11, 40)
    assert any(s is not None for s in out) and rule.running
    rule.on_command(0.51)
    assert not rule.running and rule.counters.interrupted == 1
    rule.store([], 0.6)
    assert rule.counters.cleared == 1
    rule.on_command(0.7)
    assert all(s is None for s in _silence(rule, 0.71, 60))


def test_no_trigger_before_any_command():
    rule = OnboardStop(0.3, 1.0)
    rule.store(SEQ, 0.0)
    assert all(s is None for s in _silence(rule, 0.0, 100))  # idle robot: nothing to stop


@pytest.mark.parametrize('bad', [[1, 0, 0], [2, 0, 0, 0], [0, 0, 0, -2]])
def test_a_malformed_sequence_is_refused_and_the_old_one_kept(bad):
    rule = OnboardStop(0.3, 1.0)
    rule.store(SEQ, 0.0)
    assert 'need 4 per step' in rule.store(bad, 0.1)
    assert rule.stored_steps == 5


def test_bad_settings_are_refused():
    with pytest.raises(ValueError, match='watchdog_timeout'):
        OnboardStop(0.0, 1.0)
