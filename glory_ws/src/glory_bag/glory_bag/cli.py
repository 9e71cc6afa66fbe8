"""What the bag verbs share: exit codes, one-line errors, the recorder's defaults (no rclpy).

Each verb (:func:`glory_bag.record.record`, :func:`glory_bag.play.play`,
:func:`glory_bag.info.info`, :func:`glory_bag.reindex.reindex`) takes an
``argparse.Namespace`` with ros2bag's option names and returns an exit code: 0 ok,
:data:`EXIT_FAIL` a failure such as nothing to play, :data:`EXIT_BAD` a bad bag or bad
arguments (one line on stderr, never a traceback). Every message starts with ``args.tool``
(default ``mission``) and the verb, so ``ros2 bag`` and ``mission.py`` each say who speaks.
"""

from __future__ import annotations

import argparse
from pathlib import Path
import sys

from glory_common.resources import MissingResourceError, package_file
import yaml

from .errors import BagError

EXIT_FAIL = 1
EXIT_BAD = 2


def prefix(args: argparse.Namespace, verb: str) -> str:
    """'mission record', 'ros2 bag play': who speaks in the verb's messages."""
    return f'{getattr(args, "tool", "mission")} {verb}'


def fail(args: argparse.Namespace, verb: str, text: str, code: int = EXIT_BAD) -> int:
    """Print ``text`` as the verb's one-line error on stderr; returns ``code``."""
    print(f'{prefix(args, verb)}: {text}', file=sys.stderr, flush=True)
    return code


def positive(text: str) -> float:
    """argparse type: a number > 0."""
    value = float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f'{text}: must be > 0')
    return value


def config_path() -> Path:
    """The recorder's defaults, glory_bag's ``config/record.yaml`` (source tree or share)."""
    try:
        return package_file('glory_bag', 'config/record.yaml', what='recorder defaults')
    except MissingResourceError as exc:
        raise BagError(str(exc)) from None


def load_config(path: Path | None = None) -> dict:
    """The recorder's defaults (``config/record.yaml``; ``path`` to read another file)."""
    path = config_path() if path is None else path
    try:
        return yaml.safe_load(path.read_text()) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise BagError(f'{path}: cannot read the recorder defaults: {exc}') from None
