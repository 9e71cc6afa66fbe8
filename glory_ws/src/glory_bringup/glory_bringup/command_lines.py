"""A graph profile resolved into its processes' command lines (no rclpy).

:func:`build_commands` turns a :class:`~glory_bringup.profiles.Profile` and what the command
line adds (:class:`LaunchOptions`: namespace, ``--param`` overrides, ``--set`` variables,
``--respawn``) into one :class:`Command` per enabled node: its entry script, ``${name}``
placeholders substituted, its package's ROS params files (``auto``: every file of
``config/`` that holds ``ros__parameters``), the profile's ``params`` and the overrides as
``-p`` (later wins, as rcl applies them), and ``-r __ns:=``; with it the ROS node's fully
qualified name (checked on the domain before the graph starts) and its scheduling class.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
import re
import sys
from typing import Any

from glory_common.params import RUNNER_NODE_ENV
import yaml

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


def _substitute_any(value: Any, variables: Mapping[str, str], where: str) -> Any:
    if isinstance(value, str):
        return substitute(value, variables, where)
    if isinstance(value, list):
        return [_substitute_any(v, variables, where) for v in value]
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
    for node in options.overrides:
        if node not in {n.name for n in profile.nodes}:
            raise ProfileError(f'--param: profile {profile.name!r} has no node {node!r}')
    for node in options.respawn:
        if node not in {n.name for n in profile.nodes}:
            raise ProfileError(f'--respawn: profile {profile.name!r} has no node {node!r}')
    commands = []
    base = profile.source.parent if profile.source else Path.cwd()
    for spec in profile.nodes:
        where = f'profile {profile.name!r}, node {spec.name!r}'
        enabled = substitute(spec.enabled, variables, where).strip().lower()
        if enabled not in ('on', 'off', 'true', 'false'):
            raise ProfileError(f'{where}: enabled is {enabled!r}; use on or off')
        if enabled in ('off', 'false'):
            continue
        if spec.package:
            scripts_dir, config_dir = package_dir(spec.package, src_root)
        else:
            scripts_dir = config_dir = base
        script = Path(substitute(spec.script, variables, where))
        script = script if script.is_absolute() else scripts_dir / script
        if check_files and not script.is_file():
            raise ProfileError(f'{where}: entry script {script} does not exist')
        argv = [options.python, str(script)]
        argv += [substitute(a, variables, where) for a in spec.args]
        if spec.ros_args:
            ros: list[str] = []
            for f in _params_files(spec, config_dir, where):
                ros += ['--params-file', str(f)]
            params = {k: _substitute_any(v, variables, where) for k, v in spec.params.items()}
            for key, value in params.items():
                ros += ['-p', f'{key}:={format_param(value)}']
            for key, value in options.overrides.get(spec.name, {}).items():
                ros += ['-p', f'{key}:={value}']
            if ns:
                ros += ['-r', f'__ns:={ns}']
            if ros:
                argv += ['--ros-args', *ros]
        elif options.overrides.get(spec.name):
            raise ProfileError(f'{where}: is not a ROS node; --param does not apply')
        env = {
            RUNNER_NODE_ENV: spec.name,
            **{k: substitute(v, variables, where) for k, v in spec.env.items()},
        }
        respawn = spec.respawn
        if spec.name in options.respawn:
            respawn = (respawn or Respawn()) if options.respawn[spec.name] else None
        node = f'{ns}/{spec.node}' if spec.node else ''
        sched = profile.classes[spec.scheduling]
        commands.append(Command(spec.name, tuple(argv), env, spec.on_exit, respawn, node, sched))
    return commands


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
