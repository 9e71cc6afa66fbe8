"""The strategy registry: one place maps the configured name to the class, and each
strategy answers the planner's strategy-dependent questions itself."""

from glory_planner.closed_loop import ClosedLoopStrategy
from glory_planner.config import PlannerConfig
from glory_planner.paper import PaperStrategy
from glory_planner.planner import Planner
from glory_planner.registry import OPEN_LOOP, STRATEGIES, STRATEGY_CLASSES
from glory_sim.fit.api import OPEN_LOOP_STRATEGIES
import pytest


def test_the_registry_names_every_strategy_once_the_default_first():
    assert STRATEGIES == ('closed_loop', 'paper')
    assert PlannerConfig().strategy == STRATEGIES[0]
    assert all(STRATEGY_CLASSES[n].name == n for n in STRATEGIES)


def test_the_fit_refuses_the_open_loop_strategies_of_the_registry():
    """glory_sim cannot import the planner: its copy of the open-loop names is tied here."""
    assert OPEN_LOOP == OPEN_LOOP_STRATEGIES == {'paper'}


@pytest.mark.parametrize('name', STRATEGIES)
def test_the_planner_builds_the_configured_strategy(name):
    pl = Planner(PlannerConfig(strategy=name))
    assert type(pl.strategy) is STRATEGY_CLASSES[name]
    assert pl.status(0.0).strategy == name


def test_each_strategy_answers_for_itself():
    closed = Planner(PlannerConfig()).strategy
    paper = Planner(PlannerConfig(strategy='paper')).strategy
    assert isinstance(closed, ClosedLoopStrategy) and isinstance(paper, PaperStrategy)
    assert closed.follows_routes and not paper.follows_routes
    assert not closed.open_loop and paper.open_loop
    assert closed.loss_brake() is closed and paper.loss_brake() is None
    # the paper's goals are checked against the closed loop's nominal cruise (as before the
    # registry: one speed cap for both)
    assert paper.cruise_speed_cap() == pytest.approx(closed.cruise_speed_cap(), rel=1e-12)
    assert 0.2 < closed.cruise_speed_cap() < 0.25
