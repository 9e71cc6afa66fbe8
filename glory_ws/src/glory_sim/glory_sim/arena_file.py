"""The arena file: where each robot of an arena starts and which physics it has (pure).

``config/arena.yaml`` (issue 26 phase B, the contract's names)::

    robots:
      robot1: {x: 0.6, y: 0.6}                     # start centre (m, map); yaw optional (rad)
      robot2: {x: 1.8, y: 0.6, yaw: 1.57, robot_file: '', scenario_file: ''}  # '' = defaults

`load_arena_file` reads and checks it into a frozen `ArenaFile`; `ArenaFile.starts` gives the
robots an arena asks for (``arena_robots``), in that order. Every refusal is one line naming
the file, the robot and the key (`ArenaFileError`, a ParamError: a node exits 2 on it):

- a robot not named ``robot1`` .. ``robot9`` (the namespaces), an unknown key, a missing or
  non-finite ``x``/``y``, a non-finite ``yaw``;
- a start outside the arena: the floor the camera sees, less the ball's radius and
  `EDGE_MARGIN` (the planner's default arena: glory_planner.arena.camera_arena with its
  ``arena_margin``), checked as the footprint circle of radius R + margin around the start
  projected through the camera model, every point inside the image;
- two starts closer than `MIN_START_SEPARATION` (0.8 m: the arena scheme keeps reserved
  capsules 0.80 m apart, docs/planner.md, so closer starts cannot all be planned);
- a robot asked for that the file does not have (`ArenaFile.starts`).

``robot_file`` and ``scenario_file`` relative to the arena file's directory; '' = the defaults
(glory_sim config/robot.yaml, no scenario). The robot file is read here (its shell radius
sets the footprint), so a bad one is refused at load, naming the robot.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
import math
import os
from pathlib import Path
from typing import Any

from glory_common.arena_names import ROBOT_NAME
from glory_common.params import ParamError
import numpy as np
import yaml

__all__ = [
    'EDGE_MARGIN',
    'MIN_START_SEPARATION',
    'ArenaFile',
    'ArenaFileError',
    'ArenaStart',
    'default_arena_path',
    'load_arena_file',
]

MIN_START_SEPARATION = 0.8  # m between two starts (the reserved capsules' 0.80 m)
EDGE_MARGIN = 0.05  # m inside the camera's floor, beyond the radius (planner arena_margin)
KEYS = ('x', 'y', 'yaw', 'robot_file', 'scenario_file')


class ArenaFileError(ParamError):
    """An arena file that cannot be used (the text is one line: file, robot, key)."""


@dataclass(frozen=True)
class ArenaStart:
    """One robot of the file: its name, start centre ``x``, ``y`` (m, map), ``yaw`` (rad,
    about the map's z axis, applied to the initial orientation), its robot and scenario
    files ('' = the defaults; absolute paths once loaded)."""

    name: str
    x: float
    y: float
    yaw: float = 0.0
    robot_file: str = ''
    scenario_file: str = ''


@dataclass(frozen=True)
class ArenaFile:
    """The robots of an arena file, in file order; ``path`` the file read."""

    path: str
    robots: tuple[ArenaStart, ...]

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(r.name for r in self.robots)

    def starts(self, names: Sequence[str]) -> tuple[ArenaStart, ...]:
        """The starts of ``names`` (``arena_robots``), in that order; an ArenaFileError naming
        the file and the robot for one the file does not have."""
        have = {r.name: r for r in self.robots}
        missing = [n for n in names if n not in have]
        if missing:
            raise ArenaFileError(
                f'{self.path}: no start for {", ".join(missing)} ({len(names)} robots asked, '
                f'the file has {list(self.names)}); add them under robots:'
            )
        return tuple(have[n] for n in names)


def default_arena_path() -> Path:
    """glory_sim's config/arena.yaml (the source tree first, then the share directory)."""
    from glory_common.resources import MissingResourceError, package_file

    try:
        return package_file('glory_sim', 'config/arena.yaml', what='default arena file')
    except MissingResourceError as exc:
        raise ArenaFileError(str(exc)) from None


def _number(where: str, key: str, value: Any, required: bool) -> float | None:
    if value is None and not required:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        need = 'a number' if required else 'a number, or leave it out'
        raise ArenaFileError(f'{where}.{key}: {value!r} is not {need}')
    if not math.isfinite(float(value)):
        raise ArenaFileError(f'{where}.{key}: {value!r} is not finite')
    return float(value)


def _file(where: str, key: str, value: Any, base_dir: Path) -> str:
    if value is None or value == '':
        return ''
    if not isinstance(value, str):
        raise ArenaFileError(f"{where}.{key}: {value!r} is not a path ('' = the default)")
    p = Path(value).expanduser()
    p = p if p.is_absolute() else base_dir / p
    if not p.is_file():
        raise ArenaFileError(f'{where}.{key}: {p} not found')
    return str(p)


def _start(name: str, entry: Any, base_dir: Path) -> ArenaStart:
    where = f'robots.{name}'
    if not ROBOT_NAME.match(name):
        raise ArenaFileError(f'{where}: no robot name; name them robot1 .. robot9')
    if not isinstance(entry, dict):
        raise ArenaFileError(f'{where}: expected a mapping {{x: m, y: m}}, got {entry!r}')
    unknown = sorted(set(map(str, entry)) - set(KEYS))
    if unknown:
        raise ArenaFileError(f'{where}: unknown key(s) {unknown}; known: {list(KEYS)}')
    for key in ('x', 'y'):
        if key not in entry:
            raise ArenaFileError(f'{where}.{key}: missing (the start centre, m, map)')
    x = _number(where, 'x', entry['x'], True)
    y = _number(where, 'y', entry['y'], True)
    yaw = _number(where, 'yaw', entry.get('yaw'), False)
    return ArenaStart(
        name,
        x,  # type: ignore[arg-type]
        y,  # type: ignore[arg-type]
        0.0 if yaw is None else yaw,
        _file(where, 'robot_file', entry.get('robot_file'), base_dir),
        _file(where, 'scenario_file', entry.get('scenario_file'), base_dir),
    )


def _shell_radius(start: ArenaStart) -> float:
    from glory_sim.model import load_params

    try:
        return load_params(start.robot_file or None).shell_radius
    except ParamError as exc:
        raise ArenaFileError(f'robots.{start.name}.robot_file: {exc}') from None


def _check_in_view(start: ArenaStart, camera: Any, radius: float) -> None:
    """The footprint circle R + EDGE_MARGIN around the start on the floor, in the image."""
    a = np.linspace(0.0, 2.0 * math.pi, 32, endpoint=False)
    r = radius + EDGE_MARGIN
    ring = np.stack([start.x + r * np.cos(a), start.y + r * np.sin(a), np.zeros_like(a)], 1)
    cam = camera.map_to_camera(ring)
    inside = bool(np.all(cam[:, 2] > 0)) and bool(np.all(camera.in_image(camera.project(ring))))
    if not inside:
        raise ArenaFileError(
            f'robots.{start.name}: start ({start.x:g}, {start.y:g}) m is outside the arena (the '
            f'floor the camera sees less R + {EDGE_MARGIN} m = {r:.2f} m); move it inwards'
        )


def _check_apart(starts: Sequence[ArenaStart]) -> None:
    for i, a in enumerate(starts):
        for b in starts[:i]:
            d = math.hypot(a.x - b.x, a.y - b.y)
            if d < MIN_START_SEPARATION:
                raise ArenaFileError(
                    f'robots.{b.name} and {a.name}: starts {d:.3f} m apart, closer than '
                    f'{MIN_START_SEPARATION} m (reserved capsules are kept 0.80 m apart: they '
                    f'could not all be planned); move one'
                )


def arena_file_from_yaml(data: Any, source: str, base_dir: Path, camera: Any) -> ArenaFile:
    """The `ArenaFile` of parsed YAML ``data`` (``source`` names it in errors; relative files
    from ``base_dir``; ``camera`` a glory_vision CameraModel, the view the starts must be in)."""
    if not isinstance(data, dict) or set(data) != {'robots'}:
        keys = sorted(data) if isinstance(data, dict) else type(data).__name__
        raise ArenaFileError(
            f'{source}: expected one key robots: (robot1: {{x, y}}, ...), got {keys}'
        )
    robots = data['robots']
    if not isinstance(robots, dict) or not robots:
        raise ArenaFileError(
            f'{source}: robots: expected robot1: {{x: m, y: m}}, ..., got {robots!r}'
        )
    try:
        starts = tuple(_start(str(k), v, base_dir) for k, v in robots.items())
        for s in starts:
            _check_in_view(s, camera, _shell_radius(s))
        _check_apart(starts)
    except ArenaFileError as exc:
        raise ArenaFileError(f'{source}: {exc}') from None
    return ArenaFile(source, starts)


def load_arena_file(
    path: str | os.PathLike | None = None, camera_file: str | os.PathLike | None = None
) -> ArenaFile:
    """Read and check an arena file (None: config/arena.yaml); the starts must lie in the view
    of the camera of ``camera_file`` (None or '': glory_vision's config/camera.yaml).
    ArenaFileError (one line) for anything refused, a missing file included."""
    from glory_vision.camera import load_camera

    p = Path(path) if path else default_arena_path()
    try:
        data = yaml.safe_load(p.read_text())
    except OSError as exc:
        raise ArenaFileError(f'cannot read arena file {p}: {exc.strerror or exc}') from None
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        msg = ' '.join(str(exc).split())
        raise ArenaFileError(f'{p}: not valid YAML: {msg}') from None
    try:
        camera = load_camera(camera_file or None)
    except (OSError, ValueError) as exc:
        raise ArenaFileError(f'{p}: the camera the starts are checked against: {exc}') from None
    return arena_file_from_yaml(data, str(p), p.parent, camera)
