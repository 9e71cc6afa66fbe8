"""The suite's run order for pytest-xdist: the longest test files first (a pytest plugin).

``make test`` runs on 2 workers with ``--dist loadfile`` (one file per worker at a time,
handed out in collection order; ``--no-loadscope-reorder`` keeps that order instead of
xdist's "most tests first", which put the few-test graph files that run for minutes last:
one worker then ran them alone for about 8 minutes while the other sat idle). With the
longest files first, the short ones fill in at the end (longest-processing-time-first).

``WALL_S``: seconds per file measured on a quiet 2-core machine (``make test``'s durations,
rounded); a file not listed is short and keeps its place after them. Only the order
depends on it: a wrong or stale figure costs time, never a result.
"""

from __future__ import annotations

from pathlib import Path

import pytest

WALL_S = {
    'test_navigation.py': 150,
    'test_readme.py': 150,
    'test_system_closed_loop.py': 150,
    'test_real_teardown.py': 100,
    'test_fit_graph.py': 85,
    'test_fit_graph_workflow.py': 80,
    'test_goal.py': 80,
    'test_two_hosts.py': 75,
    'test_action_goals_bag.py': 70,
    'test_security_v2.py': 60,
    'test_goal_by_ros2_pub.py': 45,
    'test_one_graph.py': 40,
    'test_respawn_graph.py': 40,
    'test_markers_shutdown.py': 40,
    'test_viewer_system.py': 35,
    'test_reindex.py': 35,
    'test_dds_isolation.py': 35,
    'test_loaded_graph.py': 30,
}


def pytest_collection_modifyitems(
    session: pytest.Session, config: pytest.Config, items: list[pytest.Item]
) -> None:
    """Stable sort: the listed files by their time, longest first; the rest as collected."""
    index = {id(item): k for k, item in enumerate(items)}
    items.sort(key=lambda item: (-WALL_S.get(Path(str(item.path)).name, 0), index[id(item)]))
