"""Marked floor points: map coordinates (measured) and pixels (read off a raw image).

Parsed from the command line (``name=x,y,z@u,v``) or a YAML/CSV file, and checked (in view,
no duplicates, spread over the floor) before the pose is solved.
"""

from __future__ import annotations

from collections.abc import Sequence
import csv
from dataclasses import dataclass
import math
import os
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from .errors import CalibrationError, format_problems
from .options import CalibrationOptions


@dataclass(frozen=True)
class FloorPoint:
    """A marked point: its map coordinates (m, z = 0 on the floor) and its raw-image pixel."""

    name: str
    map_xyz: tuple[float, float, float]
    pixel: tuple[float, float]

    def __post_init__(self) -> None:
        xyz = [float(v) for v in self.map_xyz]
        if len(xyz) == 2:
            xyz.append(0.0)
        uv = [float(v) for v in self.pixel]
        if len(xyz) != 3 or len(uv) != 2 or not all(map(math.isfinite, xyz + uv)):
            raise CalibrationError(
                f'floor point {self.name}: needs finite map x, y[, z] (m) and pixel u, v (px), '
                f'got {list(self.map_xyz)} and {list(self.pixel)}'
            )
        object.__setattr__(self, 'name', str(self.name))
        object.__setattr__(self, 'map_xyz', tuple(xyz))
        object.__setattr__(self, 'pixel', tuple(uv))


def _num(value: Any, what: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise CalibrationError(f'{what}: {value!r} is not a number') from exc
    if not math.isfinite(v):
        raise CalibrationError(f'{what}: {value!r} is not finite')
    return v


def _point(name: str, xyz: Sequence[Any], uv: Sequence[Any], where: str) -> FloorPoint:
    if len(xyz) not in (2, 3):
        raise CalibrationError(f'{where}: map coordinates need x, y[, z] (m), got {list(xyz)}')
    if len(uv) != 2:
        raise CalibrationError(f'{where}: pixel needs u, v (px), got {list(uv)}')
    x = [_num(v, f'{where} map coordinate') for v in xyz]
    if len(x) == 2:
        x.append(0.0)
    p = [_num(v, f'{where} pixel') for v in uv]
    return FloorPoint(str(name), (x[0], x[1], x[2]), (p[0], p[1]))


def parse_floor_point(text: str, index: int = 0) -> FloorPoint:
    """One point from the command line: ``[NAME=]X,Y[,Z]:U,V`` (m : px).

    Example: ``corner_a=1.6,2.4:612.5,80.25``.
    """
    s = str(text).strip()
    name = f'point {index + 1}'
    if '=' in s:
        name, s = (part.strip() for part in s.split('=', 1))
    if s.count(':') != 1:
        raise CalibrationError(
            f'floor point {text!r}: expected [NAME=]X,Y[,Z]:U,V (map m : pixel px), '
            'for example 1.6,2.4:612.5,80.25'
        )
    a, b = s.split(':')
    return _point(name, a.split(','), b.split(','), f'floor point {text!r}')


def load_floor_points(path: str | os.PathLike) -> list[FloorPoint]:
    """Read marked floor points from a YAML or CSV file.

    YAML::

        points:
          - {name: origin, map: [0.0, 0.0], pixel: [399.5, 299.5]}   # map z defaults to 0
          - {name: goal, map: [1.6, 2.4, 0.0], pixel: [712.0, 101.5]}

    (a bare list of such entries works too). CSV with a header row naming the columns
    ``x, y, [z,] u, v[, name]`` in any order; ``#`` starts a comment line.
    """
    p = Path(path)
    if not p.is_file():
        raise CalibrationError(f'floor points file not found: {p}')
    try:
        text = p.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise CalibrationError(f'{p}: cannot read floor points: {exc}') from exc
    if p.suffix.lower() == '.csv':
        return _floor_points_csv(p, text)
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise CalibrationError(f'{p}: not valid YAML: {exc}') from exc
    if isinstance(data, dict):
        data = data.get('points', data.get('floor_points'))
    if not isinstance(data, list):
        raise CalibrationError(
            f'{p}: expected a list under "points:" of entries {{name, map: [x, y], pixel: [u, v]}}'
        )
    points = []
    for i, entry in enumerate(data):
        where = f'{p} entry {i + 1}'
        if not isinstance(entry, dict):
            raise CalibrationError(
                f'{where}: expected a mapping with map and pixel, got {entry!r}'
            )
        name = entry.get('name', f'point {i + 1}')
        xyz = entry.get('map', entry.get('map_xyz'))
        uv = entry.get('pixel', entry.get('image'))
        if not isinstance(xyz, (list, tuple)) or not isinstance(uv, (list, tuple)):
            raise CalibrationError(f'{where} ({name}): needs map: [x, y(, z)] and pixel: [u, v]')
        points.append(_point(name, xyz, uv, f'{where} ({name})'))
    return points


def _floor_points_csv(p: Path, text: str) -> list[FloorPoint]:
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith('#')]
    rows = list(csv.reader(lines))
    if not rows:
        raise CalibrationError(f'{p}: no floor points')
    header = [h.strip().lower() for h in rows[0]]
    missing = [c for c in ('x', 'y', 'u', 'v') if c not in header]
    if missing:
        raise CalibrationError(
            f'{p}: the header row must name the columns x, y, [z,] u, v[, name]; '
            f'missing {", ".join(missing)} (header: {rows[0]})'
        )
    col = {h: i for i, h in enumerate(header)}
    points = []
    for n, row in enumerate(rows[1:], start=2):
        where = f'{p} row {n}'
        if len(row) < len(header):
            raise CalibrationError(f'{where}: {len(row)} columns, header has {len(header)}')
        name = row[col['name']].strip() if 'name' in col else f'row {n}'
        xyz = [row[col['x']], row[col['y']]] + ([row[col['z']]] if 'z' in col else [])
        points.append(_point(name, xyz, [row[col['u']], row[col['v']]], f'{where} ({name})'))
    return points


def _spread_ratio(pts: np.ndarray) -> float:
    """Second over first singular value of the centred points (0 for collinear points)."""
    c = pts - pts.mean(axis=0)
    s = np.linalg.svd(c, compute_uv=False)
    return float(s[1] / s[0]) if s[0] > 0 else 0.0


def check_floor_points(
    points: Sequence[FloorPoint],
    width: int,
    height: int,
    options: CalibrationOptions | None = None,
) -> None:
    """Raise CalibrationError for too few, duplicate, off-image or collinear floor points."""
    opts = options or CalibrationOptions()
    n = len(points)
    if n < int(opts.min_floor_points):
        names = ', '.join(pt.name for pt in points) or 'none'
        raise CalibrationError(
            f'{n} floor points given ({names}), need at least {opts.min_floor_points}: mark '
            'four or more points spread over the floor (not on one line), measure their map '
            'x, y in m and read their pixels in a raw image of the mounted camera'
        )
    xyz = np.array([pt.map_xyz for pt in points], dtype=float)
    uv = np.array([pt.pixel for pt in points], dtype=float)
    off = [
        (pt.name, f'pixel ({pt.pixel[0]:g}, {pt.pixel[1]:g}) outside the {width}x{height} image')
        for pt in points
        if not (-0.5 <= pt.pixel[0] <= width - 0.5 and -0.5 <= pt.pixel[1] <= height - 0.5)
    ]
    if off:
        raise CalibrationError(
            f'floor points outside the image:\n{format_problems(off)}\n'
            'pixels are (u right, v down) in the raw image, (0, 0) the top-left pixel',
            off,
        )
    dup = []
    for i in range(n):
        for j in range(i + 1, n):
            if np.linalg.norm(xyz[i] - xyz[j]) < 1e-3:
                dup.append((f'{points[i].name} and {points[j].name}', 'same map coordinates'))
            elif np.linalg.norm(uv[i] - uv[j]) < 0.5:
                dup.append((f'{points[i].name} and {points[j].name}', 'same pixel'))
    if dup:
        raise CalibrationError(f'duplicate floor points:\n{format_problems(dup)}', dup)
    names = ', '.join(pt.name for pt in points)
    for what, pts in (('map', xyz), ('image', uv)):
        ratio = _spread_ratio(pts)
        if ratio < float(opts.min_spread_ratio):
            raise CalibrationError(
                f'the floor points {names} are (nearly) collinear in the {what} (spread ratio '
                f'{ratio:.3g} < {opts.min_spread_ratio}): the camera pose is undetermined; '
                'mark points that span an area, for example the corners of the arena',
                [(pt.name, f'collinear in the {what}') for pt in points],
            )
