"""Graph profiles as data: load ``config/profiles.yaml`` and check every key of it.

A profile is a list of nodes, each started as a plain process from its package's entry script
(there is no launch here). Nothing of the other Glory packages is imported: a node is a script
path, its parameters come from ROS params files and ``-p`` overrides. No rclpy in this module.

Profile file layout (see ``config/profiles.yaml``)::

    profiles:
      sim:
        description: ...
        pty_pairs: {radio: [bridge, mcu]}      # optional: linked pseudo-terminals
        robot_pty_pairs: {radio: [bridge, mcu]}  # optional, an arena: one pair per robot
        variables: {bag: ''}                   # optional: defaults for ${name} placeholders
        required: [bag]                        # optional: variables that must be set (paths
                                               #   that must exist); --set of any other
                                               #   name than a variable is an error
        nodes:
          - name: sim                          # log prefix and --param target
            package: glory_sim                 # or omit and give an absolute/relative script
            script: sim_node.py                # in <package>/scripts/
            params_files: auto                 # default: every ROS params file in config/
            params: {motor_topic: /glory/mcu/applied}
            args: []                           # plain arguments before --ros-args
            ros_args: true                     # false: a plain script without --ros-args
            on_exit: fail                      # fail | shutdown | ignore
            respawn: false                     # true: restart it when it dies (see below)
            respawn_delay: 0.2                 # s before the first restart
            respawn_backoff: 2.0               # each further restart waits this much longer
            respawn_max_delay: 30.0            # s, the longest wait between restarts
            respawn_limit: 5                   # restarts in a row; then on_exit applies
            respawn_reset: 10.0                # s: a run this long resets delay and count
            respawn_standby: true              # keep a spare process, imports done
            enabled: '${viewer}'               # optional: on | off (a variable), default on
            node: glory_sim                    # the ROS node's name: the runner refuses to
                                               #   start when it is on the domain already
            scheduling: control                # a class of scheduling_classes (default normal)
            per_robot: true                    # one process per robot of the arena (below)

    scheduling_classes:                        # at the top, beside profiles: (scheduling.py)
      control: {nice: -5, policy: rr, priority: 20}

A ``respawn: true`` node that ends is started again (see `Respawn`; docs/missions.md).

Placeholders ``${name}`` in params and args are replaced by variables: the profile's
``variables``, ``--set name=value`` on the command line, ``${<pair>.<end>}`` for the pty pair
paths, and ``${ns}`` for the namespace ('' when none). The command lines themselves are built
by :mod:`glory_bringup.command_lines`.

An arena (issue 26 phase B; :mod:`glory_bringup.arena_roster`): a profile with a ``per_robot:
true`` node declares the variable ``robots`` (the number of robots, 1..4); such a node is
started once per robot, as ``robotK.<name>`` under ``-r __ns:=/robotK``, with ``${robot}``
(``robotK``) known inside it only, and ``${arena_robots}`` (``[robot1, robot2, ...]``) known
in every node of the profile. Its ``robot_pty_pairs`` are made once per robot (pair
``robotK.<pair>``); inside robot K's nodes ``${<pair>.<end>}`` is robot K's pair's end.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
import os
from pathlib import Path
import re
from typing import Any

from glory_common.resources import installed_prefix, source_dir
import yaml

from .scheduling import DEFAULT_CLASS, SchedClass, SchedClassError, parse_classes

ON_EXIT = ('fail', 'shutdown', 'ignore')
_NAME = re.compile(r'^[A-Za-z][A-Za-z0-9_\-]*$')


class ProfileError(ValueError):
    """A profile file, profile or command-line override that cannot be used (says what/where)."""


@dataclass(frozen=True)
class NodeSpec:
    """One process of a profile."""

    name: str
    script: str
    package: str | None = None
    params_files: tuple[str, ...] | None = None  # None = auto (every ROS params file)
    params: Mapping[str, Any] = field(default_factory=dict)
    args: tuple[str, ...] = ()
    ros_args: bool = True
    on_exit: str = 'fail'
    env: Mapping[str, str] = field(default_factory=dict)
    respawn: Respawn | None = None
    enabled: str = 'on'  # 'on' | 'off' after substitution (e.g. '${viewer}')
    node: str = ''  # the ROS node's name ('' = not checked on the domain before a start)
    scheduling: str = DEFAULT_CLASS  # a class of the file's scheduling_classes
    per_robot: bool = False  # one process per robot of the arena (arena_roster)


@dataclass(frozen=True)
class Respawn:
    """When and how often a node that died is started again (delays in s).

    ``delay`` before the first restart, each further one ``backoff`` times longer up to
    ``max_delay``; after ``limit`` restarts in a row the node's on_exit applies. A run of at
    least ``reset_after`` s was healthy: the next death counts as the first again (a node
    killed once a day is not stopped for good after ``limit`` days). ``standby``: the runner
    keeps a spare process of the node with its modules already imported, waiting, and a
    restart only tells it to go (a Python node's imports are most of its start; see
    glory_bringup.named).
    """

    delay: float = 0.2
    backoff: float = 2.0
    max_delay: float = 30.0
    limit: int = 5
    reset_after: float = 10.0
    standby: bool = True

    def delay_before(self, restart: int) -> float:
        """Seconds to wait before restart number ``restart`` (1 = the first)."""
        return min(self.max_delay, self.delay * self.backoff ** max(0, restart - 1))


RESPAWN_KEYS = {
    'respawn_delay': ('delay', float, 0.0, 3600.0),
    'respawn_backoff': ('backoff', float, 1.0, 100.0),
    'respawn_max_delay': ('max_delay', float, 0.0, 3600.0),
    'respawn_limit': ('limit', int, 0, 1_000_000),
    'respawn_reset': ('reset_after', float, 0.0, 1e9),
}


@dataclass(frozen=True)
class Profile:
    """A named graph: its nodes, pseudo-terminal pairs and variable defaults."""

    name: str
    nodes: tuple[NodeSpec, ...]
    description: str = ''
    pty_pairs: Mapping[str, tuple[str, str]] = field(default_factory=dict)
    robot_pty_pairs: Mapping[str, tuple[str, str]] = field(default_factory=dict)
    variables: Mapping[str, str] = field(default_factory=dict)
    required: tuple[str, ...] = ()
    source: Path | None = None
    link: Any = None  # host_split.HostLink: a profile that runs one host of two
    classes: Mapping[str, SchedClass] = field(default_factory=lambda: parse_classes(None, ''))


def load_profiles(path: str | Path | None = None) -> dict[str, Profile]:
    """Load every profile of a profiles YAML file (default: this package's config)."""
    path = Path(path).resolve() if path is not None else default_profiles()
    try:
        data = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise ProfileError(f'profiles file {path} does not exist') from None
    except yaml.YAMLError as exc:
        raise ProfileError(f'profiles file {path} is not valid YAML: {exc}') from None
    if not isinstance(data, dict) or not isinstance(data.get('profiles'), dict):
        raise ProfileError(f'{path}: expected a mapping with a "profiles:" mapping at the top')
    try:
        classes = parse_classes(data.get('scheduling_classes'), str(path))
    except SchedClassError as exc:
        raise ProfileError(str(exc)) from None
    profiles = {}
    for name, body in data['profiles'].items():
        profiles[str(name)] = _parse_profile(str(name), body, path, classes)
    return profiles


def _parse_profile(
    name: str, body: Any, path: Path, classes: Mapping[str, SchedClass] | None = None
) -> Profile:
    where = f'{path}: profile {name!r}'
    if not isinstance(body, dict):
        raise ProfileError(f'{where}: expected a mapping')
    unknown = set(body) - {
        'description',
        'nodes',
        'pty_pairs',
        'robot_pty_pairs',
        'variables',
        'required',
        'link',
    }
    if unknown:
        raise ProfileError(f'{where}: unknown keys {sorted(unknown)}')
    nodes_raw = body.get('nodes')
    if not isinstance(nodes_raw, list) or not nodes_raw:
        raise ProfileError(f'{where}: "nodes" must be a non-empty list')
    nodes = tuple(_parse_node(n, f'{where}, node #{i + 1}') for i, n in enumerate(nodes_raw))
    classes = dict(classes or parse_classes(None, ''))
    for node in nodes:
        if node.scheduling not in classes:
            raise ProfileError(
                f'{where}, node {node.name!r}: scheduling class {node.scheduling!r} is not one '
                f'of scheduling_classes ({", ".join(sorted(classes))})'
            )
    names = [n.name for n in nodes]
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise ProfileError(f'{where}: duplicate node names {sorted(dup)}')
    pairs = _parse_pairs(body.get('pty_pairs'), 'pty_pairs', where)
    robot_pairs = _parse_pairs(body.get('robot_pty_pairs'), 'robot_pty_pairs', where)
    both = sorted(set(pairs) & set(robot_pairs))
    if both:
        raise ProfileError(f'{where}: pty pair {both[0]!r} is in pty_pairs and robot_pty_pairs')
    variables = body.get('variables') or {}
    if not isinstance(variables, dict):
        raise ProfileError(f'{where}: "variables" must be a mapping')
    required = body.get('required') or []
    if not isinstance(required, list) or not all(r in variables for r in required):
        raise ProfileError(f'{where}: "required" must list names of its "variables"')
    from .arena_roster import check_arena_profile  # it builds on this module

    check_arena_profile(nodes, variables, where)
    if robot_pairs and not any(n.per_robot for n in nodes):
        raise ProfileError(
            f'{where}: robot_pty_pairs are made once per robot; the profile has no per_robot '
            'node to use them (use pty_pairs)'
        )
    return Profile(
        name=name,
        nodes=nodes,
        description=str(body.get('description', '')).strip(),
        pty_pairs=pairs,
        robot_pty_pairs=robot_pairs,
        variables={str(k): '' if v is None else str(v) for k, v in variables.items()},
        required=tuple(str(r) for r in required),
        source=path,
        link=_parse_link(body.get('link'), where),
        classes=classes,
    )


def _parse_pairs(raw: Any, key: str, where: str) -> dict[str, tuple[str, str]]:
    """``{pair: [end, end]}`` of ``key``; ProfileError naming the pair."""
    if raw is None:
        return {}
    if not isinstance(raw, dict):
        raise ProfileError(f'{where}: {key} must be a mapping of pair: [end, end]')
    pairs: dict[str, tuple[str, str]] = {}
    for pair, ends in raw.items():
        if not (
            _NAME.match(str(pair))
            and isinstance(ends, list)
            and len(ends) == 2
            and all(_NAME.match(str(e)) for e in ends)
        ):
            raise ProfileError(f'{where}: {key}.{pair} must be a list of two end names')
        pairs[str(pair)] = (str(ends[0]), str(ends[1]))
    return pairs


def _parse_link(raw: Any, where: str) -> Any:
    from .host_split import parse_link  # it builds on this module

    return parse_link(raw, where)


def _parse_node(raw: Any, where: str) -> NodeSpec:
    if not isinstance(raw, dict):
        raise ProfileError(f'{where}: expected a mapping')
    known = {'name', 'package', 'script', 'params_files', 'params', 'args', 'ros_args', 'on_exit'}
    known |= {'env', 'respawn', 'respawn_standby', *RESPAWN_KEYS}
    known.update(('env', 'enabled', 'node', 'scheduling', 'per_robot'))
    unknown = set(raw) - known
    if unknown:
        raise ProfileError(f'{where}: unknown keys {sorted(unknown)}')
    name = raw.get('name')
    if not isinstance(name, str) or not _NAME.match(name):
        raise ProfileError(f'{where}: "name" must be an identifier, got {name!r}')
    where = f'{where} ({name})'
    script = raw.get('script')
    if not isinstance(script, str) or not script:
        raise ProfileError(f'{where}: "script" is required')
    files = raw.get('params_files', 'auto')
    if files == 'auto' or files is None:
        params_files = None
    elif isinstance(files, list) and all(isinstance(f, str) for f in files):
        params_files = tuple(files)
    else:
        raise ProfileError(f'{where}: "params_files" must be "auto" or a list of paths')
    params = raw.get('params') or {}
    if not isinstance(params, dict):
        raise ProfileError(f'{where}: "params" must be a mapping')
    args = raw.get('args') or []
    if not isinstance(args, list):
        raise ProfileError(f'{where}: "args" must be a list')
    on_exit = raw.get('on_exit', 'fail')
    if on_exit not in ON_EXIT:
        raise ProfileError(f'{where}: "on_exit" must be one of {ON_EXIT}, got {on_exit!r}')
    env = raw.get('env') or {}
    respawn = _parse_respawn(raw, where)
    per_robot = raw.get('per_robot', False)
    if not isinstance(per_robot, bool):
        raise ProfileError(f'{where}: "per_robot" must be true or false, got {per_robot!r}')
    return NodeSpec(
        name=name,
        script=script,
        package=raw.get('package'),
        params_files=params_files,
        params=dict(params),
        args=tuple(str(a) for a in args),
        ros_args=bool(raw.get('ros_args', True)),
        on_exit=on_exit,
        env={str(k): str(v) for k, v in env.items()},
        respawn=respawn,
        enabled=str(raw.get('enabled', 'on')).lower()
        if raw.get('enabled') is not False
        else 'off',
        node=_text(raw, 'node', where),
        scheduling=_text(raw, 'scheduling', where) or DEFAULT_CLASS,
        per_robot=per_robot,
    )


def _text(raw: Mapping[str, Any], key: str, where: str) -> str:
    value = raw.get(key, '')
    if not isinstance(value, str) or (value and not _NAME.match(value)):
        raise ProfileError(f'{where}: "{key}" must be a name, got {value!r}')
    return value


def _parse_respawn(raw: Mapping[str, Any], where: str) -> Respawn | None:
    on = raw.get('respawn', False)
    if not isinstance(on, bool):
        raise ProfileError(f'{where}: "respawn" must be true or false, got {on!r}')
    values: dict[str, Any] = {}
    for key, (attr, kind, lo, hi) in RESPAWN_KEYS.items():
        if key not in raw:
            continue
        value = raw[key]
        ok = isinstance(value, (int, float)) and not isinstance(value, bool)
        if kind is int and ok and float(value) != int(value):
            ok = False
        if not ok or not lo <= value <= hi:
            raise ProfileError(
                f'{where}: "{key}" must be a{"n integer" if kind is int else " number"} in '
                f'[{lo:g}, {hi:g}], got {value!r}'
            )
        values[attr] = kind(value)
    if 'respawn_standby' in raw:
        standby = raw['respawn_standby']
        if not isinstance(standby, bool):
            raise ProfileError(
                f'{where}: "respawn_standby" must be true or false, got {standby!r}'
            )
        values['standby'] = standby
    if values and not on:
        raise ProfileError(f'{where}: {sorted(values)} given but "respawn" is not true')
    return Respawn(**values) if on else None


def parse_overrides(items: Sequence[str], profile: Profile) -> dict[str, dict[str, str]]:
    """``node.key:=value`` strings -> {node: {key: value}}; unknown nodes are an error.

    In an arena profile ``robotK.node.key:=value`` targets robot K's copy of a per-robot node
    only (``robotK.node``), ``node.key:=value`` every robot's (arena_roster).
    """
    from .arena_roster import split_target  # it builds on this module

    out: dict[str, dict[str, str]] = {}
    for item in items:
        target, sep, value = item.partition(':=')
        if not sep or '.' not in target:
            raise ProfileError(
                f'--param {item!r}: expected NODE.KEY:=VALUE (e.g. planner.rate:=50)'
            )
        node, key = split_target(target, profile, f'--param {item!r}')
        if not node or not key:
            raise ProfileError(
                f'--param {item!r}: expected NODE.KEY:=VALUE (e.g. planner.rate:=50)'
            )
        out.setdefault(node, {})[key] = value
    return out


def parse_variables(items: Sequence[str], profile: Profile | None = None) -> dict[str, str]:
    """``name=value`` strings -> dict; with ``profile``, checked against its variables.

    A name the profile does not declare is an error (a typo would otherwise be ignored), and
    so is a required variable left empty or, being a path, naming nothing.
    """
    out = {}
    for item in items:
        name, sep, value = item.partition('=')
        if not sep or not name:
            raise ProfileError(f'--set {item!r}: expected NAME=VALUE')
        if profile is not None and name not in profile.variables:
            known = ', '.join(sorted(profile.variables)) or 'none'
            raise ProfileError(
                f'--set {item!r}: profile {profile.name!r} has no variable {name!r} '
                f'(variables: {known})'
            )
        out[name] = value
    if profile is not None:
        for name in profile.required:
            value = out.get(name, profile.variables.get(name, ''))
            if not value:
                raise ProfileError(
                    f'profile {profile.name!r} needs --set {name}=VALUE '
                    f'(e.g. bringup.py {profile.name} --set {name}=out/mission)'
                )
            if not Path(value).exists():
                raise ProfileError(
                    f'--set {name}={value}: {value} does not exist; give an existing path'
                )
    return out


def normalize_namespace(ns: str) -> str:
    """'' or 'robot1' or '/robot1/' -> '' or '/robot1'; invalid names are an error."""
    ns = ns.strip()
    if not ns or ns == '/':
        return ''
    ns = '/' + ns.strip('/')
    if not re.fullmatch(r'(/[A-Za-z][A-Za-z0-9_]*)+', ns):
        raise ProfileError(
            f'namespace {ns!r}: use letters, digits and underscores, each token starting '
            'with a letter (e.g. /robot1)'
        )
    return ns


def default_profiles() -> Path:
    """glory_bringup's config/profiles.yaml (source tree, else the share directory)."""
    return package_dir('glory_bringup', find_src_root())[1] / 'profiles.yaml'


def find_src_root() -> Path:
    """The workspace's ``src`` dir when running from the source tree (``glory_ws/src``)."""
    env = os.environ.get('GLORY_SRC')
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[2]


def package_dir(package: str, src_root: Path) -> tuple[Path, Path]:
    """(scripts dir, config dir) of a package: source tree first, then the ament index."""
    src = source_dir(package, src_root)
    if src is not None:
        return src / 'scripts', src / 'config'
    prefix = installed_prefix(package)
    if prefix is None:
        raise ProfileError(
            f'package {package!r} not found in {src_root} nor in the ament index '
            '(is the workspace sourced?)'
        )
    return prefix / 'lib' / package, prefix / 'share' / package / 'config'


def describe(profile: Profile) -> str:
    """Human-readable summary of a profile for ``--list``."""
    lines = [f'{profile.name}: {profile.description}' if profile.description else profile.name]
    for node in profile.nodes:
        where = f'{node.package}/scripts/{node.script}' if node.package else node.script
        each = '  (per robot: robotK.' + node.name + ' in /robotK)' if node.per_robot else ''
        lines.append(f'    {node.name:<14} {where}{each}')
    return '\n'.join(lines)
