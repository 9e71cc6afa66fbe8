"""The strategy registry: the one place that maps a configured strategy name to its class.

`PlannerConfig.strategy` names one of `STRATEGIES`; `make_strategy` builds it with each
class's own ``from_planner``. Nothing else in the planner names a strategy: the questions
whose answer depends on it are the strategy's (`strategy.Strategy`). `OPEN_LOOP` lists the
open-loop ones (glory_sim's fit refuses their recordings: `glory_sim.fit.api`, tested equal).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from glory_sim.model import RobotParams

from .closed_loop import ClosedLoopStrategy
from .paper import PaperStrategy
from .robot import RobotConstants

if TYPE_CHECKING:  # config.py takes the names from here
    from .config import PlannerConfig
    from .strategy import Strategy

#: configured name -> strategy class (the first is the default)
STRATEGY_CLASSES: dict[str, type[ClosedLoopStrategy] | type[PaperStrategy]] = {
    ClosedLoopStrategy.name: ClosedLoopStrategy,
    PaperStrategy.name: PaperStrategy,
}
STRATEGIES: tuple[str, ...] = tuple(STRATEGY_CLASSES)
OPEN_LOOP: frozenset[str] = frozenset(n for n, c in STRATEGY_CLASSES.items() if c.open_loop)


def make_strategy(
    cfg: PlannerConfig, robot: RobotConstants, params: RobotParams, friction: float
) -> Strategy:
    """The strategy ``cfg.strategy`` for a planner of this robot (friction: the planner's
    rolling resistance, N m s/rad)."""
    return STRATEGY_CLASSES[cfg.strategy].from_planner(cfg, robot, params, friction)
