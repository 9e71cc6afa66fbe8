"""The robots of an arena by name (issue 26 phase B): ``robot1`` .. ``robot4``, their namespaces
and their topics. Pure, no rclpy.

Robot K's one-robot topics (docs/topics.md) live in the namespace ``/robotK``
(``/robotK/glory/pose``); what the arena shares (``/camera/image_raw``, ``/clock``,
``/diagnostics``, ``/glory/arena``) stays absolute. The graph runner names the robots from the
profile variable ``robots`` (glory_bringup), the reports find them in a bag's topics.
"""

from __future__ import annotations

from collections.abc import Collection, Iterable, Sequence
import re

from glory_common.params import ParamError, set_hint

#: A robot's name: ``robot1`` .. ``robot9`` (an arena has at most :data:`MAX_ROBOTS`).
ROBOT_NAME = re.compile(r'^robot[1-9]$')
#: The most robots an arena graph runs (the floor holds four 0.29 m balls 0.8 m apart).
MAX_ROBOTS = 4
_ROBOT_TOPIC = re.compile(r'^/(robot[1-9])/')
#: What an arena shares: every other one-robot topic is each robot's, under ``/robotK``.
SHARED_TOPICS = frozenset(
    {'/camera/image_raw', '/camera/camera_info', '/clock', '/diagnostics', '/glory/arena'}
)


def robot_names(count: int) -> tuple[str, ...]:
    """``('robot1', ..., 'robotN')`` for ``count`` = N in 1..MAX_ROBOTS (ValueError else)."""
    if not 1 <= count <= MAX_ROBOTS:
        raise ValueError(f'an arena has 1..{MAX_ROBOTS} robots, not {count}')
    return tuple(f'robot{k}' for k in range(1, count + 1))


def check_robot_names(names: Sequence[str], what: str = 'arena_robots') -> tuple[str, ...]:
    """``names`` as a tuple if each matches ``^robot[1-9]$`` and none repeats; else a
    ParamError naming ``what`` (one line)."""
    names = tuple(names)
    bad = [n for n in names if not isinstance(n, str) or not ROBOT_NAME.match(n)]
    if bad:
        raise ParamError(
            f'{what}: {bad[0]!r} is no robot name; name them robot1 .. robot9 (their '
            f'namespaces /robot1, ...): {set_hint(what, "[robot1,robot2]")}'
        )
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ParamError(
            f'{what}: {dup[0]!r} given twice in {list(names)}; each robot once: '
            f'{set_hint(what, "[robot1,robot2]")}'
        )
    return names


def robot_namespace(robot: str) -> str:
    """``'robot2'`` -> ``'/robot2'`` (ValueError for a name that is not ``robotK``)."""
    if not ROBOT_NAME.match(robot):
        raise ValueError(f'robot name {robot!r}: use robot1 .. robot9')
    return f'/{robot}'


def robot_topic(robot: str, topic: str) -> str:
    """Robot ``robot``'s absolute name of a one-robot topic (``/glory/pose`` or
    ``glory/pose`` -> ``/robot2/glory/pose``); ``robot`` '' leaves it absolute as it is."""
    relative = topic.lstrip('/')
    return f'{robot_namespace(robot)}/{relative}' if robot else f'/{relative}'


def arena_topics(topics: Iterable[str], count: int) -> tuple[str, ...]:
    """The one-robot ``topics`` (absolute) as an arena of ``count`` robots has them: a shared
    topic once as it is, every other one per robot (``/robotK/...``), robot by robot."""
    topics = list(topics)
    shared = [t for t in topics if t in SHARED_TOPICS]
    own = [robot_topic(r, t) for r in robot_names(count) for t in topics if t not in shared]
    return (*shared, *own)


def robots_in(topics: Iterable[str]) -> tuple[str, ...]:
    """The robots whose namespace holds any of ``topics`` (``/robotK/...``), sorted."""
    found = {m.group(1) for t in topics if (m := _ROBOT_TOPIC.match(t))}
    return tuple(sorted(found))


def in_namespace(topic: str, robot: str) -> bool:
    """True when ``topic`` is robot ``robot``'s (under ``/robotK/``); ``robot`` '' = any topic
    outside every robot's namespace (a one-robot bag's)."""
    if robot:
        return topic.startswith(robot_namespace(robot) + '/')
    return _ROBOT_TOPIC.match(topic) is None


def bag_robot(topics: Collection[str], robot: str, one_robot: Collection[str]) -> str:
    """Which robot's topics a report of a bag reads ('' = a one-robot bag's absolute topics).

    ``topics``: the bag's; ``robot``: what the user chose (``--robot robotK``, '' = none);
    ``one_robot``: the topics whose presence outside every namespace makes a one-robot bag
    (its track). A bag of one robot's namespace only (``bringup.py sim --ns robot1``, an arena
    of one) is that robot's. ValueError, one line, for a robot the bag does not hold, and for
    an arena bag of several robots without a robot: it lists the robots found.
    """
    robots = robots_in(topics)
    if robot:
        if not ROBOT_NAME.match(robot):
            raise ValueError(f'--robot {robot!r}: a robot is named robot1 .. robot9')
        if robot not in robots:
            found = ', '.join(robots) if robots else 'none: a one-robot bag, leave out --robot'
            raise ValueError(f'--robot {robot}: no topics under /{robot} (robots found: {found})')
        return robot
    if robots and not any(t in topics for t in one_robot):
        if len(robots) == 1:
            return robots[0]
        raise ValueError(
            f'an arena bag of {len(robots)} robots ({", ".join(robots)}): choose one with '
            f'--robot {robots[0]}'
        )
    return ''
