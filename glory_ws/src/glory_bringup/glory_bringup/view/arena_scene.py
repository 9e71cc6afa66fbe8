"""The live view of an arena (issue 26 phase B): every robot's scene, each in its colour. Pure.

An arena's robots (``arena_robots``, glory_common.arena_names) share the camera, the floor and
the view; each has its own :class:`~.scene.SceneState` (ball, stripes, spokes, weights, goal,
planned line, waypoints, travelled path, ghost), fed from its namespace's topics
(``/robot2/glory/pose``, :func:`.scene_ros.subscribe_scene` with ``robot``). The stripes, the
goal, the planned line, the waypoints and the travelled path are drawn in the robot's stripe
colour of glory_vision's ``config/arena_balls.yaml`` (the colour it is painted and rendered
in: the colour you see on the camera); the shell, spokes, weights and ghost are the
one-robot ball's. :class:`ArenaScene` lists the whole scene: the shared items (arena, grid,
camera field of view) once, then each robot's items named ``robotK/<item>`` (its Foxglove
entity id: ``robot2/ball``, ``robot2/stripes``, ...), its body frame ``robotK/base_link``.

The one-robot view is the arena of one unnamed robot (:data:`ONE_ROBOT`): the names, frame and
colours of today, unchanged.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

from glory_common.arena_names import MAX_ROBOTS, check_robot_names
from glory_common.params import ParamError, set_hint, setting, validate_fields
import numpy as np

from .scene import GOAL, LINE, PATH, STRIPE, WAYPOINT, Rgba, SceneItem, ScenePalette, SceneState

#: The robots of the one-robot view: one, unnamed (its topics in the node's namespace).
ONE_ROBOT: tuple[str, ...] = ('',)


@dataclass(frozen=True)
class ArenaViewOptions:
    """Which robots the view shows (each field a parameter row)."""

    arena_robots: tuple[str, ...] = setting(
        (),
        "the arena's robots (namespaces /robotK), robot1 .. robot9, each once, at most 4; "
        'empty: one robot, its topics in the node namespace',
        item='str',
    )
    arena_balls_file: str = setting(
        '', 'the robots\' appearances ("" = glory_vision config/arena_balls.yaml)'
    )

    def __post_init__(self) -> None:
        validate_fields(self)
        names = check_robot_names(self.arena_robots)
        if len(names) > MAX_ROBOTS:
            raise ParamError(
                f'arena_robots: {list(names)} has {len(names)} robots, an arena has at most '
                f'{MAX_ROBOTS}: {set_hint("arena_robots", "[robot1,robot2]")}'
            )

    @property
    def robots(self) -> tuple[str, ...]:
        """The robots drawn: ``arena_robots``, or :data:`ONE_ROBOT`."""
        return tuple(self.arena_robots) or ONE_ROBOT


def bgr_rgba(bgr: Sequence[float], alpha: float = 1.0) -> Rgba:
    """A BGR colour of 0..255 levels (glory_vision's order) as an :class:`~.scene.Rgba`."""
    b, g, r = (min(max(float(v) / 255.0, 0.0), 1.0) for v in bgr)
    return Rgba(r, g, b, alpha)


def robot_palette(stripe_bgr: Sequence[float]) -> ScenePalette:
    """A robot's colours: its stripe colour for the stripes, goal, planned line, waypoints and
    travelled path (each at the one-robot item's opacity), the rest the one-robot ball's."""
    return ScenePalette(
        stripe=bgr_rgba(stripe_bgr, STRIPE.a),
        goal=bgr_rgba(stripe_bgr, GOAL.a),
        waypoint=bgr_rgba(stripe_bgr, WAYPOINT.a),
        line=bgr_rgba(stripe_bgr, LINE.a),
        path=bgr_rgba(stripe_bgr, PATH.a),
    )


def robot_frame(robot: str) -> str:
    """A robot's body frame in /tf: ``robot2/base_link`` (``base_link`` for '')."""
    return f'{robot}/base_link' if robot else 'base_link'


def entity_name(robot: str, item: str) -> str:
    """A robot's scene item name (its Foxglove entity id, RViz namespace): ``robot2/ball``."""
    return f'{robot}/{item}' if robot else item


@dataclass(frozen=True)
class ArenaScene:
    """Every robot's scene state (``scenes[i]`` is ``robots[i]``'s); the first holds the
    shared items (arena, grid, camera field of view)."""

    robots: tuple[str, ...]
    scenes: tuple[SceneState, ...]

    def __post_init__(self) -> None:
        if not self.robots or len(self.robots) != len(self.scenes):
            raise ValueError(f'{len(self.robots)} robots but {len(self.scenes)} scenes')

    def scene(self, robot: str) -> SceneState:
        """``robot``'s scene state (ValueError naming the robots for another)."""
        if robot not in self.robots:
            raise ValueError(f'{robot!r}: not a robot of the view; its robots: {self.robots}')
        return self.scenes[self.robots.index(robot)]

    @property
    def any_pose(self) -> bool:
        """True once some robot's tracked pose has come."""
        return any(s.centre is not None for s in self.scenes)

    @property
    def rejected(self) -> int:
        """Non-finite inputs refused, every robot's."""
        return sum(s.rejected for s in self.scenes)

    def items(self, with_static: bool = True) -> list[SceneItem]:
        """The whole scene: the shared items once (``with_static``), then every robot's."""
        items = self.scenes[0].static_items() if with_static else []
        for robot, scene in zip(self.robots, self.scenes, strict=True):
            own = scene.items(with_static=False)
            items += [replace(i, name=entity_name(robot, i.name)) for i in own] if robot else own
        return items


def arena_scene(
    robots: Sequence[str],
    make: Callable[[ScenePalette | None, bool], SceneState],
    stripe_bgr: Callable[[str], Sequence[float]],
) -> ArenaScene:
    """The :class:`ArenaScene` of ``robots``: ``make(palette, shared)`` builds one robot's
    state (``shared``: it draws the shared items; the first robot's), ``stripe_bgr(robot)``
    gives a named robot's stripe colour (the unnamed one keeps the one-robot palette)."""
    robots = tuple(robots)
    scenes = tuple(
        make(robot_palette(stripe_bgr(r)) if r else None, i == 0) for i, r in enumerate(robots)
    )
    return ArenaScene(robots, scenes)


def combined_draw(draws: Sequence[Callable[[np.ndarray], Any]]) -> Callable[[np.ndarray], None]:
    """One camera overlay ``draw(frame)`` of several (each robot's pose, goal and trail)."""

    def draw(frame: np.ndarray) -> None:
        for d in draws:
            d(frame)

    return draw
