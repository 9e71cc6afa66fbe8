"""The one place where ``ros2 bag`` meets Glory's bag implementation (glory_bag).

``ros2 bag record|play|info|reindex`` parse ros2bag's options in :mod:`glory_cli.verbs.bag` and
call ``record/play/info/reindex(args) -> int`` here, which hand the parsed Namespace to the verb
of the same name in glory_bag (``glory_bag.<verb>.<verb>``, the one implementation that
``mission.py`` uses too):

- record: ``output`` (str, the bag directory, never an existing path), ``topics`` (list),
  ``all_topics`` (bool), ``storage`` ('mcap' | 'sqlite3' | None = default), ``images``
  ('raw' | 'jpeg' | None = default)
- play: ``bag_path``, ``rate`` (float > 0), ``clock`` (Hz, 0 = no /clock), ``loop`` (bool),
  ``topics`` (list or None = all)
- info: ``bag_path``; reindex: ``bag_path``, ``storage``

glory_bag is imported when a bag verb runs, not when ``ros2`` starts (rosbags, OpenCV).
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
import importlib

BACKEND = 'glory_bag'


def verb_function(verb: str) -> Callable[[argparse.Namespace], int]:
    """glory_bag's implementation of ``verb`` (``glory_bag.<verb>.<verb>``)."""
    return getattr(importlib.import_module(f'{BACKEND}.{verb}'), verb)


def record(args: argparse.Namespace) -> int:
    return verb_function('record')(args)


def play(args: argparse.Namespace) -> int:
    return verb_function('play')(args)


def info(args: argparse.Namespace) -> int:
    return verb_function('info')(args)


def reindex(args: argparse.Namespace) -> int:
    return verb_function('reindex')(args)
