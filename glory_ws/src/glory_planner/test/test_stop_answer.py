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


def test_the_timeout_is_the_robots_time_not_the_wall_clock():
    """ci28: a lockstep simulation at half real time took 7.9 s of wall time for a stop. The
    answer waits for the node's clock: 6 wall s of a clock at 0.5x are 3 robot s, no failure."""
    a, got = _answers(), []
    a.request(0.0, got.append, wall=100.0)
    for k in range(1, 61):  # 6 s of wall time, the node's clock at half speed
        a.check(0.05 * k, RestReading('', True, 0.1), wall=100.0 + 0.1 * k)
    assert not got and a.pending == 1
    for k in range(61, 81):  # it rests from 3.05 s (robot); 0.5 s of it take 1 s of wall time
        a.check(0.05 * k, REST, wall=100.0 + 0.1 * k)
    assert got and got[0][0] is True, got


def test_a_clock_that_stops_fails_the_pending_request_at_once_saying_so():
    a, got = _answers(), []
    a.request(5.0, got.append, wall=10.0)
    a.check(5.1, RestReading('', True, 0.1), wall=10.1)
    for k in range(2, 21):  # the clock stays at 5.1 s: /clock lost
        a.check(5.1, RestReading('', True, 0.1), wall=10.0 + 0.1 * k)
    assert not got  # 1.9 s without an advance
    a.check(5.1, RestReading('', True, 0.1), wall=12.2)
    assert got and got[0][0] is False and a.pending == 0
    assert 'clock has not advanced for 2.1 s' in got[0][1] and '/clock' in got[0][1], got
    # a later request on a running clock is judged as usual
    a.request(6.0, got.append, wall=20.0)
    a.check(6.5, REST, wall=20.5)
    a.check(7.0, REST, wall=21.0)
    assert len(got) == 2 and got[1][0] is True


def test_a_clock_that_jumps_back_restarts_the_request():
    """A simulator restarted: its clock starts again from 0; the request's time with it."""
    a, got = _answers(), []
    a.request(50.0, got.append, wall=0.0)
    a.check(50.5, RestReading('', True, 0.1), wall=0.5)
    a.check(0.1, RestReading('', True, 0.1), wall=0.6)  # jumped back
    a.check(3.9, RestReading('', True, 0.1), wall=4.4)
    assert not got
    a.check(4.2, RestReading('', True, 0.1), wall=4.7)
    assert got and got[0][0] is False and 'not at rest 4 s after the stop' in got[0][1]
