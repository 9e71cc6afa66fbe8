"""Entry scripts of glory_bringup itself, in the source tree or in an installed (colcon) layout."""

from pathlib import Path

from glory_bringup.profiles import find_src_root, package_dir


def script_file(name: str) -> Path:
    """Entry script ``<name>`` of glory_bringup: ``scripts/`` or ``lib/glory_bringup/``."""
    return package_dir('glory_bringup', find_src_root())[0] / name
