"""Contact between balls from the truth (glory_sim.contact): centre distance < 2R, one event
per touching episode, the closest approach, bad input."""

import math

from glory_sim.contact import ContactMonitor, centre_distances
import numpy as np
import pytest

R = 0.29


def test_centre_distances_are_pairwise():
    d = centre_distances(np.array([[0.0, 0.0], [3.0, 4.0], [0.0, 1.0]]))
    assert d[0, 1] == pytest.approx(5.0) and d[1, 0] == pytest.approx(5.0)
    assert d[0, 2] == pytest.approx(1.0) and math.isinf(d[1, 1])


def test_a_contact_is_one_event_with_its_smallest_distance_and_the_closest_approach():
    mon = ContactMonitor(('robot1', 'robot2', 'robot3'), R)
    far = np.array([[0.0, 0.0], [5.0, 0.0], [0.0, 5.0]])
    assert mon.tick(0.0, far) == []
    began = []
    for k, gap in enumerate([0.7, 0.59, 0.57, 0.55, 0.57, 0.62, 0.9]):
        p = far.copy()
        p[1] = (gap, 0.0)
        began += mon.tick(0.1 * (k + 1), p)
    assert len(began) == 1 and (began[0].a, began[0].b) == ('robot1', 'robot2')
    assert began[0].t == pytest.approx(0.3) and began[0].distance == pytest.approx(0.57)
    (c,) = mon.all_contacts()
    assert c.t == pytest.approx(0.3) and c.distance == pytest.approx(0.55)
    assert mon.closest.distance == pytest.approx(0.55) and mon.closest.t == pytest.approx(0.4)
    # exactly 2R apart is not a contact (touching needs centres closer than 2R)
    mon2 = ContactMonitor(('a', 'b'), R)
    assert mon2.tick(0.0, np.array([[0.0, 0.0], [2 * R, 0.0]])) == []
    assert mon2.all_contacts() == []


def test_a_lasting_contact_is_reported_while_it_lasts():
    mon = ContactMonitor(('a', 'b'), R)
    mon.tick(0.0, np.array([[0.0, 0.0], [0.3, 0.0]]))
    mon.tick(0.1, np.array([[0.0, 0.0], [0.2, 0.0]]))
    (c,) = mon.all_contacts()
    assert c.t == 0.0 and c.distance == pytest.approx(0.2)


@pytest.mark.parametrize(
    'names, radius, what',
    [(('a',), R, 'distinct'), (('a', 'a'), R, 'distinct'), (('a', 'b'), 0.0, 'radius')],
)
def test_bad_setup_is_refused_in_one_line(names, radius, what):
    with pytest.raises(ValueError, match=what):
        ContactMonitor(names, radius)


def test_a_wrong_number_of_centres_is_refused():
    mon = ContactMonitor(('a', 'b', 'c'), R)
    with pytest.raises(ValueError, match='2 centres for 3 robots'):
        mon.tick(0.0, np.zeros((2, 2)))
