"""Where a package's files are: its source tree, else an installed (ament) prefix. No rclpy.

Two lookups, one home each:

- :func:`package_file`: ``<relative>`` of a package (a config file, or a directory such as
  ``config``) in its source tree first (``glory_ws/src/<package>`` with its ``package.xml``:
  an editable ``make setup`` install or a checkout), else in ``share/<package>/`` of an
  installed prefix (a colcon install, the docker image);
- :func:`interface_dir`: the installed interface definitions ``share/<package>/<kind>``
  (``msg``, ``srv``, ``action``) of an ament prefix, else the source tree's ``<package>/<kind>``.
  Installed first: the generated classes a process imports were built from those.

The prefixes (:func:`prefixes`) are AMENT_PREFIX_PATH's entries, then the active venv, then this
Python's prefix: the pip wheels install ROS into the venv without setting AMENT_PREFIX_PATH.
A file found nowhere is a :class:`MissingResourceError` naming what was looked for and where.
"""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path
import sys

INDEX = Path('share') / 'ament_index' / 'resource_index' / 'packages'


class MissingResourceError(FileNotFoundError):
    """A package file that is neither in the source tree nor installed (one-line message)."""


def source_root() -> Path | None:
    """The ``glory_ws/src`` of the checkout this module runs from (None when installed)."""
    root = Path(__file__).resolve().parents[2]
    return root if (root / 'glory_common' / 'package.xml').is_file() else None


def source_dir(package: str, src_root: Path | None = None) -> Path | None:
    """``<src_root>/<package>`` when it holds the package's ``package.xml``, else None.

    Without ``src_root``: where the package's Python package is imported from (an editable
    install: ``glory_ws/src/<package>/<package>/``; an installed one has no source tree); a
    package that Python cannot import (no Python, not built): the checkout this module runs
    from.
    """
    if src_root is not None:
        candidate: Path | None = Path(src_root) / package
    else:
        try:
            spec = importlib.util.find_spec(package)
        except (ImportError, ValueError):
            spec = None
        if spec is not None:  # <package>/<package>/__init__.py -> <package>
            candidate = Path(spec.origin).resolve().parents[1] if spec.origin else None
        else:
            root = source_root()
            candidate = root / package if root is not None else None
    if candidate is not None and (candidate / 'package.xml').is_file():
        return candidate
    return None


def prefixes() -> list[Path]:
    """The install prefixes searched: AMENT_PREFIX_PATH, then VIRTUAL_ENV, then sys.prefix."""
    found: list[Path] = []
    entries = os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep)
    for entry in [*entries, os.environ.get('VIRTUAL_ENV', ''), sys.prefix]:
        if entry and Path(entry) not in found:
            found.append(Path(entry))
    return found


def installed_prefix(package: str) -> Path | None:
    """The first prefix whose ament resource index lists ``package`` (None: not installed)."""
    for prefix in prefixes():
        if (prefix / INDEX / package).is_file():
            return prefix
    return None


def package_file(
    package: str, relative: str | Path, what: str, src_root: Path | None = None
) -> Path:
    """``<relative>`` of ``package``: the source tree first, then ``share/<package>/``.

    ``what`` names the file for the error (e.g. 'camera calibration'); ``src_root`` overrides
    where the source tree is (default :func:`source_dir`'s search). Raises
    MissingResourceError naming every place looked in.
    """
    looked: list[str] = []
    src = source_dir(package, src_root)
    if src is not None:
        path = src / relative
        if path.exists():
            return path
        looked.append(str(path))
    for prefix in prefixes():
        path = prefix / 'share' / package / relative
        if path.exists():
            return path
        looked.append(str(path))
    raise MissingResourceError(
        f'{what} not found: {package} has no {relative} in its source tree nor in an installed '
        f'share directory (looked in {", ".join(looked)}); run `make setup` or pass a path'
    )


def interface_dir(package: str, kind: str = 'msg') -> Path:
    """The directory of ``package``'s ``.<kind>`` definitions (kind: msg, srv or action).

    ``share/<package>/<kind>`` of the first prefix that has it, else the source tree's
    ``<package>/<kind>``. Raises MissingResourceError naming every place looked in.
    """
    looked: list[str] = []
    for prefix in prefixes():
        path = prefix / 'share' / package / kind
        if path.is_dir():
            return path
        looked.append(str(path))
    src = source_dir(package)
    if src is not None:
        if (src / kind).is_dir():
            return src / kind
        looked.append(str(src / kind))
    raise MissingResourceError(
        f'{package} {kind} definitions not found (looked in {", ".join(looked)}); is '
        f'{package} installed? run `make setup` (or source the workspace)'
    )
