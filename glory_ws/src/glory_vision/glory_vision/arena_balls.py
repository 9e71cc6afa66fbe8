"""The balls of an arena (issue 26): one appearance per robot, told apart by stripe colour.

Every robot's ball is the ball of :mod:`glory_vision.ball` (same radius, same two stripes,
same blue shell, which is what the detector finds); only the stripe colour differs, so the
tracker can tell the robots apart by the hue of the stripe pixels inside each ball's disc.
Hue (the angle of a colour in the opponent plane, :func:`hue_deg`) is what survives the
renderer's and a real camera's changes of light: a gain, the Lambert shading, the vignette
and a brightness offset change every channel by the same factor or the same amount, which
leaves the angle unchanged; sensor noise moves it by about sqrt(1.5) sigma / chroma rad,
the chroma being the colour's distance from grey (docs/camera.md has the measured figures).

One file, ``config/arena_balls.yaml`` (:func:`load_arena_balls`), names the shared ball file
(the geometry has one home) and gives each robot ``robot1`` .. ``robotN`` (N <= 4) its
colours; each robot's ball is built by the ball loader
(:meth:`~glory_vision.ball.BallAppearance.from_yaml_dict`), so its errors are the ball
file's, prefixed with the file and the robot. One file rather than one per robot because
what must hold is a property of the set: every two stripe hues at least
:data:`MIN_HUE_SEPARATION_DEG` apart and from every shell hue, checked at load.

No ROS imports.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
import math
import os
from pathlib import Path
from typing import Any

from glory_common.arena_names import MAX_ROBOTS, check_robot_names
from glory_common.params import ParamError
import numpy as np
import yaml

from glory_vision.ball import BallAppearance, BallConfigError, load_ball
from glory_vision.config_files import default_config_path

__all__ = [
    'MAX_ROBOTS',
    'MIN_CHROMA',
    'MIN_HUE_SEPARATION_DEG',
    'ArenaBalls',
    'arena_balls_from_yaml_dict',
    'chroma',
    'default_arena_balls_path',
    'hue_deg',
    'hue_distance_deg',
    'load_arena_balls',
]

MIN_HUE_SEPARATION_DEG = 40.0  # between two robots' stripes, and a stripe and a shell
MIN_CHROMA = 80.0  # grey levels: a stripe colour's distance from grey (its hue is defined)
ROBOT_FIELDS = ('shell_bgr', 'stripe_bgr')  # what a robot's entry may set
#: A robot's name: its namespace /robotK (issue 26's contract: ``arena_robots`` of every node).


def _opponent(bgr: Any) -> tuple[np.ndarray, np.ndarray]:
    a = np.asarray(bgr, dtype=np.float64)
    b, g, r = a[..., 0], a[..., 1], a[..., 2]
    return r - 0.5 * (g + b), (math.sqrt(3.0) / 2.0) * (g - b)


def hue_deg(bgr: Any) -> np.ndarray:
    """Hue, degrees in [0, 360), of BGR colours (..., 3): the angle of the colour in the
    opponent plane (red 0, yellow 60, green 120, cyan 180, blue 240, magenta 300 for the
    pure colours). Unchanged by a common gain or a common offset of the three channels."""
    x, y = _opponent(bgr)
    return np.degrees(np.arctan2(y, x)) % 360.0


def chroma(bgr: Any) -> np.ndarray:
    """Distance of BGR colours (..., 3) from the grey axis, grey levels (0 for grey; 255 for
    pure red). Independent noise sigma per channel moves the hue by about
    sqrt(1.5) sigma / chroma rad."""
    x, y = _opponent(bgr)
    return np.hypot(x, y)


def hue_distance_deg(a: Any, b: Any) -> np.ndarray:
    """Circular distance between hues a and b, degrees in [0, 180]."""
    d = np.abs(np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64)) % 360.0
    return np.minimum(d, 360.0 - d)


@dataclass(frozen=True)
class ArenaBalls:
    """The appearances of an arena's robots.

    Attributes:
        names: the robots (their namespaces): ``('robot1', ..., 'robotN')`` from a file,
            any 1..4 distinct robot names (glory_common.arena_names) from :meth:`select`.
        appearances: each robot's ball, in the order of ``names``.
    """

    names: tuple[str, ...]
    appearances: tuple[BallAppearance, ...]

    def __post_init__(self) -> None:
        if not 1 <= len(self.names) <= MAX_ROBOTS:
            raise BallConfigError(
                f'robots: {len(self.names)} robots {list(self.names)}; an arena has 1..'
                f'{MAX_ROBOTS}'
            )
        _robot_names(self.names, 'robots')
        if len(self.appearances) != len(self.names):
            raise BallConfigError(
                f'robots: {len(self.names)} names but {len(self.appearances)} appearances'
            )
        _check_told_apart(self.names, self.appearances)

    def appearance(self, robot: str) -> BallAppearance:
        """The ball of ``robot`` ('robot2'); a ValueError naming the robots if unknown."""
        if robot not in self.names:
            raise ValueError(
                f'{robot!r}: no such robot in the arena; the robots are {list(self.names)}'
            )
        return self.appearances[self.names.index(robot)]

    def first(self, n: int) -> ArenaBalls:
        """The arena of the first ``n`` robots (``robots=n``: robot1 .. robotn)."""
        if not 1 <= n <= len(self.names):
            raise ValueError(f'robots: {n} asked, the file describes 1..{len(self.names)}')
        return ArenaBalls(self.names[:n], self.appearances[:n])

    def select(self, robots: Sequence[str], where: str = 'arena_robots') -> ArenaBalls:
        """The arena of ``robots`` (e.g. a node's ``arena_robots``), in that order: each a
        robot of this file (else a one-line BallConfigError naming ``where``), no
        duplicates."""
        names = _robot_names(robots, where)
        missing = [r for r in names if r not in self.names]
        if missing:
            raise BallConfigError(
                f'{where}: {missing} not in the arena ball appearances (the file describes '
                f'{list(self.names)}); add their colours to arena_balls.yaml or drop them'
            )
        return ArenaBalls(names, tuple(self.appearance(r) for r in names))


def _robot_names(robots: Sequence[str], where: str) -> tuple[str, ...]:
    """`glory_common.arena_names.check_robot_names` as a BallConfigError (one line)."""
    try:
        return check_robot_names(robots, where)
    except ParamError as exc:
        raise BallConfigError(str(exc)) from None


def _check_told_apart(names: tuple[str, ...], balls: tuple[BallAppearance, ...]) -> None:
    stripe = [float(hue_deg(b.stripe_bgr)) for b in balls]
    for name, b in zip(names, balls, strict=True):
        c = float(chroma(b.stripe_bgr))
        if c < MIN_CHROMA:
            raise BallConfigError(
                f'robots.{name}.stripe_bgr: {list(b.stripe_bgr)} is too grey to be told apart '
                f'by hue (chroma {c:.0f}, need >= {MIN_CHROMA:.0f}); choose a saturated colour'
            )
    shells = sorted({b.shell_bgr for b in balls})
    for i, name in enumerate(names):
        for shell in shells:
            d = float(hue_distance_deg(stripe[i], hue_deg(shell)))
            if d < MIN_HUE_SEPARATION_DEG:
                raise BallConfigError(
                    f'robots.{name}.stripe_bgr: hue {stripe[i]:.0f} deg is {d:.0f} deg from the '
                    f'shell {list(shell)} (need >= {MIN_HUE_SEPARATION_DEG:.0f}); choose a '
                    f'stripe colour further from the shell'
                )
        for j in range(i):
            d = float(hue_distance_deg(stripe[i], stripe[j]))
            if d < MIN_HUE_SEPARATION_DEG:
                raise BallConfigError(
                    f'robots.{names[j]} and {name}: stripe hues {stripe[j]:.0f} and '
                    f'{stripe[i]:.0f} deg are {d:.0f} deg apart (need >= '
                    f'{MIN_HUE_SEPARATION_DEG:.0f}); choose colours further apart '
                    f'(docs/camera.md, "Several balls")'
                )


def default_arena_balls_path() -> Path:
    """Path of the package's config/arena_balls.yaml (source tree first, then share)."""
    return default_config_path('arena_balls.yaml', 'arena ball appearances')


def _robot_ball(base: dict[str, Any], name: str, entry: Any) -> BallAppearance:
    if entry is None:
        entry = {}
    if not isinstance(entry, dict):
        raise BallConfigError(
            f'robots.{name}: expected a mapping of {list(ROBOT_FIELDS)}, got {entry!r}'
        )
    unknown = sorted(set(entry) - set(ROBOT_FIELDS))
    if unknown:
        raise BallConfigError(
            f'robots.{name}: unknown field(s) {unknown}; a robot sets only '
            f"{list(ROBOT_FIELDS)} (the geometry is the shared ball file's)"
        )
    try:
        return BallAppearance.from_yaml_dict({**base, **entry})
    except BallConfigError as exc:
        raise BallConfigError(f'robots.{name}: {exc}') from exc


def arena_balls_from_yaml_dict(data: Any, base_dir: Path) -> ArenaBalls:
    """The `ArenaBalls` of a parsed arena file (``ball``: the shared ball file, relative to
    ``base_dir``; ``robots``: robot1 .. robotN with their colours)."""
    if not isinstance(data, dict):
        raise BallConfigError(f'top level must be a mapping, got {type(data).__name__}')
    unknown = sorted(set(data) - {'ball', 'robots'})
    if unknown:
        raise BallConfigError(f"unknown field(s) {unknown}; known: ['ball', 'robots']")
    if not isinstance(data.get('ball'), str):
        raise BallConfigError(
            f'ball: expected the path of the shared ball file (e.g. ball.yaml), got '
            f'{data.get("ball")!r}'
        )
    ball_path = Path(data['ball'])
    if not ball_path.is_absolute():
        ball_path = base_dir / ball_path
    base = load_ball(ball_path).to_yaml_dict()
    robots = data.get('robots')
    if not isinstance(robots, dict) or not robots:
        raise BallConfigError(
            f'robots: expected a mapping robot1: {{stripe_bgr: [b, g, r]}}, ..., got {robots!r}'
        )
    names = tuple(str(k) for k in robots)
    want = tuple(f'robot{k}' for k in range(1, len(names) + 1))
    if not 1 <= len(names) <= MAX_ROBOTS or names != want:
        raise BallConfigError(
            f'robots: expected robot1 .. robotN (N = 1..{MAX_ROBOTS}) in order, got '
            f'{list(names)}; name them by their namespaces /robot1, /robot2, ...'
        )
    balls = tuple(_robot_ball(base, str(k), v) for k, v in robots.items())
    return ArenaBalls(names, balls)


def load_arena_balls(path: str | os.PathLike | None = None) -> ArenaBalls:
    """Load and validate the arena's appearances (default: config/arena_balls.yaml).

    Errors are one-line `BallConfigError` naming the file, the robot and the field; a missing
    file is FileNotFoundError."""
    p = Path(path) if path is not None else default_arena_balls_path()
    if not p.is_file():
        raise FileNotFoundError(f'arena ball appearances file not found: {p}')
    try:
        data = yaml.safe_load(p.read_text())
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        msg = str(exc).replace('\n', ' ')
        raise BallConfigError(f'{p}: not valid YAML: {msg}') from exc
    try:
        return arena_balls_from_yaml_dict(data, p.parent)
    except (BallConfigError, FileNotFoundError) as exc:
        raise BallConfigError(f'{p}: {exc}') from exc
