"""``ros2 run PKG EXECUTABLE [args] [--ros-args ...]``: a package's entry script, exec'd.

Looks in the installed layout first (``<prefix>/lib/<pkg>/`` of the ament index), then in this
repository's source layout (``glory_ws/src/<pkg>/scripts/``, found from the package's editable
install or next to glory_cli). Python scripts run with this Python (the venv's), whatever their
shebang; the process is replaced (exec), so signals reach the node directly.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
from pathlib import Path
import shlex
import sys

from ..cli import CliError

DESCRIPTION = 'Run a package specific executable'
SRC = Path(__file__).resolve().parents[3]  # glory_ws/src of this checkout


def register(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        '--prefix',
        help='Prefix command, which should go before the '
        'executable. Command must be wrapped in quotes if it contains spaces '
        "(e.g. --prefix 'gdb -ex run --args').",
    )
    parser.add_argument('package_name', help='Name of the ROS package')
    parser.add_argument('executable_name', help='Name of the executable')
    parser.add_argument(
        'argv', nargs=argparse.REMAINDER, help='Pass arbitrary arguments to the executable'
    )
    parser.set_defaults(_main=run_main)


def package_dirs(package: str) -> list[Path]:
    """Directories that may hold the package's executables, installed ones first."""
    dirs: list[Path] = []
    try:
        from ament_index_python import PackageNotFoundError, get_package_prefix

        try:
            dirs.append(Path(get_package_prefix(package)) / 'lib' / package)
        except PackageNotFoundError:
            pass
    except (ImportError, OSError):  # OSError: no AMENT_PREFIX_PATH at all
        pass
    try:
        spec = importlib.util.find_spec(package)
    except (ImportError, ValueError):
        spec = None
    if spec is not None and spec.origin:
        dirs.append(Path(spec.origin).resolve().parents[1] / 'scripts')
    dirs.append(SRC / package / 'scripts')
    return dirs


def known_package(package: str) -> bool:
    try:
        from ament_index_python import get_package_prefix

        get_package_prefix(package)
        return True
    except Exception:  # PackageNotFoundError, or no ament prefix path
        pass
    return (SRC / package / 'package.xml').is_file()


def find_executable(package: str, name: str) -> Path:
    if not known_package(package):
        raise CliError(f"Package '{package}' not found")
    for d in package_dirs(package):
        path = d / name
        if path.is_file() and (os.access(path, os.X_OK) or path.suffix == '.py'):
            return path
    raise CliError('No executable found')


def _is_python(path: Path) -> bool:
    if path.suffix == '.py':
        return True
    try:
        with open(path, 'rb') as f:
            first = f.readline(200)
    except OSError:
        return False
    return first.startswith(b'#!') and b'python' in first


def run_main(args: argparse.Namespace) -> str | None:
    path = find_executable(args.package_name, args.executable_name)
    cmd = [sys.executable, str(path)] if _is_python(path) else [str(path)]
    cmd += list(args.argv)
    if args.prefix:
        cmd = shlex.split(args.prefix) + cmd
    sys.stdout.flush()
    try:
        os.execvp(cmd[0], cmd)
    except OSError as exc:
        raise CliError(f'cannot run {path}: {exc}') from None
    return None  # pragma: no cover - exec does not return
