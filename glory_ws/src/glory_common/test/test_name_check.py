"""glory_common.graph.nodes_found: a graph's names found one by one are all named."""

from glory_common.graph import SETTLE_MAX_S, SETTLE_S, nodes_found


class Graph:
    """A stand-in for the probe node: the names on the domain at each (fake) time."""

    def __init__(self, arrivals: dict[str, float]) -> None:
        self.arrivals = arrivals
        self.t = 0.0

    def clock(self) -> float:
        self.t += 0.05
        return self.t

    def get_node_names_and_namespaces(self) -> list[tuple[str, str]]:
        return [(n.lstrip('/'), '/') for n, at in self.arrivals.items() if at <= self.t]


WANTED = ['/glory_markers', '/glory_planner', '/glory_sim', '/glory_tracker']


def test_names_discovered_seconds_apart_are_all_named():
    # a loaded machine: the tracker's participant found 1.2 s after the others (CI named 3)
    later = 0.7 + SETTLE_S - 0.1
    g = Graph(
        {'/glory_markers': 0.4, '/glory_planner': 0.5, '/glory_sim': 0.7, '/glory_tracker': later}
    )
    assert nodes_found(g, WANTED, 1.5, clock=g.clock, sleep=lambda s: None) == WANTED
    assert g.t < 0.7 + SETTLE_S  # every wanted name found: no settling wait


def test_a_name_that_never_comes_is_given_up_after_the_settle_time():
    g = Graph({'/glory_sim': 0.3, '/glory_planner': 0.6})
    assert nodes_found(g, WANTED, 1.5, clock=g.clock, sleep=lambda s: None) == [
        '/glory_planner',
        '/glory_sim',
    ]
    assert 0.6 + SETTLE_S - 0.06 <= g.t <= 0.6 + SETTLE_S + 0.11


def test_names_trickling_in_are_cut_at_the_maximum_and_an_empty_domain_at_the_window():
    trickle = {f'/n{k}': 0.2 + 0.4 * k for k in range(20)}
    g = Graph(trickle)
    got = nodes_found(g, list(trickle), 1.5, clock=g.clock, sleep=lambda s: None)
    assert 0.2 + SETTLE_MAX_S - 0.06 <= g.t <= 0.2 + SETTLE_MAX_S + 0.11 and len(got) < 20
    g = Graph({'/other': 0.1})
    assert (
        nodes_found(g, WANTED, 1.5, clock=g.clock, sleep=lambda s: None) == []
        and 1.5 <= g.t <= 1.61
    )
