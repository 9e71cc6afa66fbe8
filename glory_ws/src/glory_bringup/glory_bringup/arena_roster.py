"""Per-robot nodes of an arena profile (issue 26 phase B): the roster and its names. No rclpy.

A node with ``per_robot: true`` is started once per robot of the arena, robots ``robot1`` ..
``robotN`` with N the profile variable ``robots`` (``--set robots=N``, 1..4). Robot K's copy:

- its name (log prefix ``[robot2.planner]``, ``--param`` and ``--respawn`` target, the
  ``GLORY_RUNNER_NODE`` its hints name) is ``robotK.<name>``; ``--param planner.key:=v``
  reaches every robot's planner, ``--param robot2.planner.key:=v`` robot 2's only (it
  replaces the value for every robot: a key's value is the robot's own, else everyone's);
- it runs under ``-r __ns:=/robotK`` (with ``--ns X``: ``X/robotK``), its ROS node
  ``/robotK/<node>`` (``/robot2/glory_planner``) checked on the domain before the start;
- ``${robot}`` is ``robotK`` inside it (and nowhere else: a shared node's ``${robot}`` is
  refused when the profile file is read).

A pty pair of the profile's ``robot_pty_pairs`` (``radio: [bridge, mcu]``) is made once per
robot, as ``robotK.radio`` (:func:`robot_pty_pairs`); inside robot K's nodes
``${radio.bridge}`` is the bridge end of robot K's pair (:func:`robot_variables`), so that
every robot's radio bridge and emulator share a pseudo-terminal of their own.

``${arena_robots}`` (``[robot1, robot2, robot3]``) is known in every node of such a profile: a
parameter that is that placeholder alone becomes a string array (``-p arena_robots:=['robot1',
...]``), as every arena node takes it (glory_common.arena_names).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
import re
from typing import Any

from glory_common.arena_names import MAX_ROBOTS, ROBOT_NAME, robot_names

from .profiles import NodeSpec, Profile, ProfileError

ROBOTS_VAR = 'robots'  # the profile variable: how many robots
ROBOT_VAR = 'robot'  # ${robot}: this robot's name, in a per-robot node
ARENA_VAR = 'arena_robots'  # ${arena_robots}: every robot's name
RESERVED = ('ns', ROBOT_VAR, ARENA_VAR)  # names no profile variable may take
_ROBOT_PLACEHOLDER = re.compile(r'\$\{robot\}')


@dataclass(frozen=True)
class RobotCopy:
    """One process of a node: the node itself (robot '') or robot ``robot``'s copy of it."""

    spec: NodeSpec
    robot: str = ''

    @property
    def name(self) -> str:
        """The process's name: ``planner`` or ``robot2.planner``."""
        return copy_name(self.robot, self.spec.name)

    def namespace(self, ns: str) -> str:
        """Its ROS namespace under the graph's ``ns`` ('' or ``/x``)."""
        return f'{ns}/{self.robot}' if self.robot else ns


def copy_name(robot: str, node: str) -> str:
    """``robot2.planner`` (``planner`` for robot '')."""
    return f'{robot}.{node}' if robot else node


def robot_count(profile: Profile, variables: Mapping[str, str]) -> int:
    """The number of robots of an arena profile from its ``robots`` variable (0: no arena).

    ProfileError, one line naming the value and the range, for anything but 1..4.
    """
    if ROBOTS_VAR not in profile.variables:
        return 0
    text = str(variables.get(ROBOTS_VAR, profile.variables[ROBOTS_VAR])).strip()
    if not re.fullmatch(r'[0-9]+', text) or not 1 <= int(text) <= MAX_ROBOTS:
        raise ProfileError(
            f'--set robots={text}: profile {profile.name!r} runs 1..{MAX_ROBOTS} robots; give '
            f'an integer in that range (e.g. --set robots=3)'
        )
    return int(text)


def arena_text(names: Sequence[str]) -> str:
    """``[robot1, robot2]``: ``${arena_robots}`` inside a longer text."""
    return '[' + ', '.join(names) + ']'


def expand(profile: Profile, count: int) -> list[RobotCopy]:
    """Every process of the profile in its order: a per-robot node once per robot."""
    robots = robot_names(count) if count else ()
    out: list[RobotCopy] = []
    for spec in profile.nodes:
        if spec.per_robot:
            out += [RobotCopy(spec, robot) for robot in robots]
        else:
            out.append(RobotCopy(spec))
    return out


def robot_pty_pairs(profile: Profile, count: int) -> dict[str, tuple[str, str]]:
    """The pty pairs to make for ``count`` robots: ``robotK.<pair>`` -> its two ends, for
    each of the profile's ``robot_pty_pairs`` (robot1 .. robotN, in order)."""
    return {
        copy_name(robot, pair): ends
        for robot in (robot_names(count) if count else ())
        for pair, ends in profile.robot_pty_pairs.items()
    }


def robot_variables(profile: Profile, robot: str, variables: Mapping[str, str]) -> dict[str, str]:
    """Robot ``robot``'s copy's variables: ``variables`` with ``${robot}`` and each of its own
    pty pairs' ends (``radio.bridge`` = ``variables['robot2.radio.bridge']``)."""
    own = {**variables, ROBOT_VAR: robot}
    for pair, ends in profile.robot_pty_pairs.items():
        for end in ends:
            own[f'{pair}.{end}'] = variables[f'{copy_name(robot, pair)}.{end}']
    return own


def split_target(target: str, profile: Profile, what: str) -> tuple[str, str]:
    """``robot2.planner.rate`` -> (``robot2.planner``, ``rate``); ``planner.rate`` ->
    (``planner``, ``rate``). ``what`` names the option in the error (``--param 'x'``)."""
    head, _, rest = target.partition('.')
    if ROBOT_NAME.match(head) and head not in {n.name for n in profile.nodes}:
        node, _, key = rest.partition('.')
        check_target(copy_name(head, node), profile, what)
        return copy_name(head, node), key
    node, _, key = target.partition('.')
    check_target(node, profile, what)
    return node, key


def check_target(name: str, profile: Profile, what: str, count: int | None = None) -> None:
    """A ``--param``/``--respawn`` node: a node of the profile or ``robotK.<per-robot node>``
    with K within the arena (``count`` robots; None: up to 4). ProfileError naming them."""
    nodes = {n.name: n for n in profile.nodes}
    if name in nodes:
        return
    robot, _, node = name.partition('.')
    if ROBOT_NAME.match(robot) and node in nodes:
        if not nodes[node].per_robot:
            raise ProfileError(
                f'{what}: node {node!r} of profile {profile.name!r} is shared, not per robot; '
                f'give {node}.KEY:=VALUE'
            )
        most = MAX_ROBOTS if count is None else count
        if int(robot[5:]) > most:
            raise ProfileError(
                f'{what}: {robot} is not a robot of this arena (robot1 .. robot{most}; '
                f'--set robots=N for more)'
            )
        return
    per = [n for n in nodes.values() if n.per_robot]
    extra = f'; per robot: robotK.{per[0].name}' if per else ''
    raise ProfileError(
        f'{what}: profile {profile.name!r} has no node {name!r} '
        f'(nodes: {", ".join(sorted(nodes))}{extra})'
    )


def check_arena_profile(nodes: Sequence[NodeSpec], variables: Mapping[str, Any], where: str):
    """The profile file's arena rules: ProfileError naming the node or the variable."""
    for name in RESERVED:
        if name in variables:
            raise ProfileError(f"{where}: variable {name!r} is the runner's; choose another name")
    per_robot = [n.name for n in nodes if n.per_robot]
    if per_robot and ROBOTS_VAR not in variables:
        raise ProfileError(
            f'{where}: per_robot nodes ({", ".join(per_robot)}) need the variable "robots" '
            f'(the number of robots, e.g. variables: {{robots: 3}})'
        )
    for node in nodes:
        if ROBOT_NAME.match(node.name):
            raise ProfileError(
                f"{where}: node name {node.name!r} is a robot's name; choose another"
            )
        if not node.per_robot and any(_ROBOT_PLACEHOLDER.search(t) for t in _texts(node)):
            raise ProfileError(
                f'{where}, node {node.name!r}: ${{robot}} is known in a per_robot node only '
                '(per_robot: true); a shared node takes ${arena_robots}'
            )


def _texts(node: NodeSpec) -> Iterable[str]:
    yield node.script
    yield node.enabled
    yield from node.args
    yield from node.env.values()
    for value in node.params.values():
        yield from _strings(value)


def _strings(value: Any) -> Iterable[str]:
    if isinstance(value, str):
        yield value
    elif isinstance(value, (list, tuple)):
        for v in value:
            yield from _strings(v)
