"""The ~/stop service's answer (issue 24 Sec. 4): success only once the ball is at rest."""

from glory_planner.stop_answer import RestReading, StopAnswers

REST = RestReading('', False, 0.002, 'at (1.000, 0.500) m, HOLDING')


def _answers():
    return StopAnswers(rest_speed=0.01, rest_time=0.5, timeout=4.0)


def test_success_only_after_rest_time_at_rest():
    a, got = _answers(), []
    a.request(0.0, got.append)
    a.check(0.0, RestReading('', True, 0.2))  # still braking
    a.check(1.0, REST)
    a.check(1.4, REST)
    assert got == [] and a.pending == 1
    a.check(1.5, REST)
    assert got and got[0][0] is True and 'at rest: speed 0.002 m/s' in got[0][1], got
    assert '(1.000, 0.500)' in got[0][1] and a.pending == 0


def test_a_break_in_the_rest_starts_it_again():
    a, got = _answers(), []
    a.request(0.0, got.append)
    a.check(0.0, REST)
    a.check(0.3, RestReading('', False, 0.05))  # moving again
    a.check(0.6, REST)
    a.check(1.0, REST)
    assert not got
    a.check(1.1, REST)
    assert got[0][0] is True


def test_failure_when_not_at_rest_in_time_says_why():
    for reading, words in (
        (RestReading('the estimate turned non-finite', False, float('nan')), 'unknown'),
        (RestReading('', True, 0.21), 'still braking at 0.210 m/s'),
        (RestReading('', False, 0.03), 'moving at 0.030 m/s'),
    ):
        a, got = _answers(), []
        a.request(0.0, got.append)
        a.check(3.9, reading)
        assert not got
        a.check(4.0, reading)
        assert got[0][0] is False and 'not at rest 4 s after the stop' in got[0][1]
        assert words in got[0][1], got
