"""A graph profile resolved into its processes' command lines (no rclpy).

:func:`build_commands` turns a :class:`~glory_bringup.profiles.Profile` and what the command
line adds (:class:`LaunchOptions`: namespace, ``--param`` overrides, ``--set`` variables,
``--respawn``) into one :class:`Command` per enabled node: its entry script, ``${name}``
placeholders substituted, its package's ROS params files (``auto``: every file of
``config/`` that holds ``ros__parameters``), the profile's ``params`` and the overrides as
``-p`` (later wins, as rcl applies them), and ``-r __ns:=``; with it the ROS node's fully
qualified name (checked on the domain before the graph starts) and its scheduling class. A
``per_robot`` node of an arena profile is one command per robot (glory_bringup.arena_roster).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
import re
import sys
from typing import Any

from glory_common.arena_names import robot_names
from glory_common.params import RUNNER_NODE_ENV
import yaml

from .arena_roster import (
    ARENA_VAR,
    RobotCopy,
    arena_text,
    check_target,
    copy_name,
    expand,
    robot_count,
    robot_variables,
)
from .profiles import (
    NodeSpec,
    Profile,
    ProfileError,
    Respawn,
    find_src_root,
    normalize_namespace,
    package_dir,
)
from .scheduling import SchedClass

_PLACEHOLDER = re.compile(r'\$\{([A-Za-z0-9_.\-]+)\}')


@dataclass(frozen=True)
class LaunchOptions:
    """What the command line adds to a profile."""

    namespace: str = ''
    overrides: Mapping[str, Mapping[str, str]] = field(default_factory=dict)  # node -> k -> v
    variables: Mapping[str, str] = field(default_factory=dict)
    python: str = sys.executable
    src_root: Path | None = None  # glory_ws/src; None = autodetect
    respawn: Mapping[str, bool] = field(default_factory=dict)  # node -> respawn on/off


@dataclass(frozen=True)
class Command:
    """A resolved process: its name, argv, extra environment and exit policy."""

    name: str
    argv: tuple[str, ...]
    env: Mapping[str, str]
    on_exit: str
    respawn: Respawn | None = None
    node: str = ''  # the ROS node's fully qualified name ('' = none given)
    scheduling: SchedClass = field(default_factory=SchedClass)


def is_ros_params_file(path: Path) -> bool:
    """True for a ROS params file: a mapping whose entries hold ``ros__parameters``."""
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError):
        return False
    if not isinstance(data, dict) or not data:
        return False
    return any(_has_ros_parameters(v) for v in data.values())


def _has_ros_parameters(value: Any) -> bool:
    if not isinstance(value, dict):
        return False
    if 'ros__parameters' in value:
        return True
    return any(_has_ros_parameters(v) for v in value.values())  # nested namespaces


def format_param(value: Any) -> str:
    """A YAML value as the text of ``-p key:=<text>`` (parsed again as YAML by rcl)."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(_yaml_scalar(v) for v in value) + ']'
    if isinstance(value, str):
        if not value:
            return "''"
        try:
            parsed = yaml.safe_load(value)
        except yaml.YAMLError:
            parsed = None
        # A string that YAML would read as a number/bool/list ('0', 'true') must stay a
        # string parameter (e.g. the tracker's `source: '0'`): quote it.
        return value if isinstance(parsed, str) else _yaml_scalar(value)
    return _yaml_scalar(value)


def _yaml_scalar(value: Any) -> str:
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, str):
        return "'" + value.replace("'", "''") + "'"
    return str(value)


def substitute(text: str, variables: Mapping[str, str], where: str) -> str:
    """Replace ``${name}`` placeholders; an unknown name is an error naming it."""

    def repl(match: re.Match) -> str:
        key = match.group(1)
        if key not in variables:
            known = ', '.join(sorted(variables)) or 'none'
            raise ProfileError(
                f'{where}: unknown placeholder ${{{key}}} (known: {known}); '
                f'give it with --set {key}=VALUE'
            )
        return variables[key]

    return _PLACEHOLDER.sub(repl, text)


def _substitute_any(
    value: Any, variables: Mapping[str, str], where: str, lists: Mapping[str, list] | None = None
) -> Any:
    """``substitute`` through lists; a string that is one placeholder of ``lists`` alone
    (``'${arena_robots}'``) becomes that list (a string-array parameter)."""
    if isinstance(value, str):
        whole = _PLACEHOLDER.fullmatch(value)
        if whole and lists and whole.group(1) in lists:
            return list(lists[whole.group(1)])
        return substitute(value, variables, where)
    if isinstance(value, list):
        return [_substitute_any(v, variables, where, lists) for v in value]
    return value


def build_commands(
    profile: Profile,
    options: LaunchOptions,
    pty_paths: Mapping[str, str] | None = None,
    check_files: bool = True,
) -> list[Command]:
    """Resolve a profile into argv lists; raises ProfileError for anything missing.

    ``pty_paths`` maps ``<pair>.<end>`` to the slave device path of that end.
    ``check_files=False`` (dry runs) accepts entry scripts that do not exist yet.
    """
    ns = normalize_namespace(options.namespace)
    src_root = options.src_root or find_src_root()
    variables = dict(profile.variables)
    variables.update(options.variables)
    variables.update(pty_paths or {})
    variables['ns'] = ns
    count = robot_count(profile, variables)
    copies = expand(profile, count)
    lists: dict[str, list] = {}
    if count:
        lists[ARENA_VAR] = list(robot_names(count))
        variables[ARENA_VAR] = arena_text(lists[ARENA_VAR])
    for name in options.overrides:
        check_target(name, profile, f'--param {name}.KEY', count or None)
    for name in options.respawn:
        check_target(name, profile, f'--respawn {name}', count or None)
    base = profile.source.parent if profile.source else Path.cwd()
    commands = []
    for copy in copies:
        own = robot_variables(profile, copy.robot, variables) if copy.robot else variables
        command = _command(profile, copy, options, own, lists, src_root, base, check_files)
        if command is not None:
            commands.append(command)
    return commands


def _command(
    profile: Profile,
    copy: RobotCopy,
    options: LaunchOptions,
    variables: Mapping[str, str],
    lists: Mapping[str, list],
    src_root: Path,
    base: Path,
    check_files: bool,
) -> Command | None:
    """One process of the profile (None: it is not enabled)."""
    spec = copy.spec
    where = f'profile {profile.name!r}, node {copy.name!r}'
    enabled = substitute(spec.enabled, variables, where).strip().lower()
    if enabled not in ('on', 'off', 'true', 'false'):
        raise ProfileError(f'{where}: enabled is {enabled!r}; use on or off')
    if enabled in ('off', 'false'):
        return None
    if spec.package:
        scripts_dir, config_dir = package_dir(spec.package, src_root)
    else:
        scripts_dir = config_dir = base
    script = Path(substitute(spec.script, variables, where))
    script = script if script.is_absolute() else scripts_dir / script
    if check_files and not script.is_file():
        raise ProfileError(f'{where}: entry script {script} does not exist')
    ns = copy.namespace(variables['ns'])
    # every robot's overrides (planner.key), then this robot's own (robot2.planner.key)
    overrides = dict(options.overrides.get(spec.name, {}))
    if copy.robot:
        overrides.update(options.overrides.get(copy.name, {}))
    argv = [options.python, str(script)]
    argv += [substitute(a, variables, where) for a in spec.args]
    if spec.ros_args:
        ros: list[str] = []
        for f in _params_files(spec, config_dir, where):
            ros += ['--params-file', str(f)]
        for key, value in spec.params.items():
            value = _substitute_any(value, variables, where, lists)
            ros += ['-p', f'{key}:={format_param(value)}']
        for key, value in overrides.items():
            ros += ['-p', f'{key}:={value}']
        if ns:
            ros += ['-r', f'__ns:={ns}']
        if ros:
            argv += ['--ros-args', *ros]
    elif overrides:
        raise ProfileError(f'{where}: is not a ROS node; --param does not apply')
    env = {
        RUNNER_NODE_ENV: copy.name,
        **{k: substitute(v, variables, where) for k, v in spec.env.items()},
    }
    respawn = spec.respawn
    for target in (spec.name, copy_name(copy.robot, spec.name)):  # the robot's own wins
        if target in options.respawn:
            respawn = (respawn or Respawn()) if options.respawn[target] else None
    node = f'{ns}/{spec.node}' if spec.node else ''
    sched = profile.classes[spec.scheduling]
    return Command(copy.name, tuple(argv), env, spec.on_exit, respawn, node, sched)


def _params_files(spec: NodeSpec, config_dir: Path, where: str) -> list[Path]:
    if spec.params_files is None:
        if not config_dir.is_dir():
            return []
        return sorted(
            p
            for p in config_dir.iterdir()
            if p.suffix in ('.yaml', '.yml') and is_ros_params_file(p)
        )
    files = []
    for name in spec.params_files:
        path = Path(name)
        path = path if path.is_absolute() else config_dir / path
        if not path.is_file():
            raise ProfileError(f'{where}: params file {path} does not exist')
        files.append(path)
    return files
