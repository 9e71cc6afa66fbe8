"""Default config files of glory_vision, in the source tree or an installed (colcon) layout."""

from pathlib import Path

from glory_common.resources import package_file


def default_config_path(name: str, what: str) -> Path:
    """``config/<name>`` of glory_vision: the source tree first, then its share directory.

    Raises FileNotFoundError (glory_common's MissingResourceError) naming ``what`` (e.g.
    'camera calibration') and where it looked when neither has it.
    """
    return package_file('glory_vision', f'config/{name}', what=f'default {what}')
