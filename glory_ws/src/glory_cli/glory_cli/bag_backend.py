"""The one place where ``ros2 bag`` meets Glory's bag implementation (glory_bringup).

``ros2 bag record|play|info|reindex`` parse ros2bag's options in :mod:`glory_cli.verbs.bag` and
call ``record/play/info/reindex(args) -> int`` here. When ``glory_bringup.bagtool`` exists it is
the implementation (one implementation per verb), called with the parsed Namespace:

- record: ``output`` (str, the bag directory, never an existing path), ``topics`` (list),
  ``all`` (bool), ``storage`` ('mcap' | 'sqlite3' | None = default), ``images``
  ('raw' | 'jpeg' | None = default)
- play: ``bag_path``, ``rate`` (float > 0), ``clock`` (Hz, 0 = no /clock), ``loop`` (bool),
  ``topics`` (list or None = all)
- info: ``bag_path``; reindex: ``bag_path``, ``storage``

Until it exists, record/play/info go to ``glory_bringup.mission``'s commands (translated
below); reindex says it is not available.
"""

from __future__ import annotations

import argparse
import importlib
from types import ModuleType

BACKEND = 'glory_bringup.bagtool'


def _bagtool() -> ModuleType | None:
    try:
        return importlib.import_module(BACKEND)
    except ModuleNotFoundError as exc:
        if exc.name not in (BACKEND, 'glory_bringup'):
            raise
        return None


def _mission_call(name: str, ns: argparse.Namespace) -> int:
    from glory_bringup import mission
    from glory_bringup.bag import BagError

    try:
        return getattr(mission, name)(ns, [])
    except BagError as exc:
        print(f'[ERROR] [ros2bag]: {exc}', flush=True)
        return 1


def record(args: argparse.Namespace) -> int:
    tool = _bagtool()
    if tool is not None:
        return tool.record(args)
    if args.images not in (None, 'raw'):
        print(f'[ERROR] [ros2bag]: --images {args.images} needs {BACKEND} (not installed)')
        return 1
    ns = argparse.Namespace(
        out=args.output,
        topics=list(args.topics) or None,
        all=args.all_topics,
        storage=args.storage,
        images=args.images,
        compression=None,
        image_every=None,
        duration=0.0,
        ns='',
    )
    return _mission_call('cmd_record', ns)


def play(args: argparse.Namespace) -> int:
    tool = _bagtool()
    if tool is not None:
        return tool.play(args)
    ns = argparse.Namespace(
        bag=args.bag_path,
        rate=args.rate,
        topics=args.topics,
        loop=args.loop,
        clock=args.clock > 0,
        clock_hz=args.clock or 100.0,
        keep_compressed=False,
        wait_subscribers=0.0,
        ns='',
        no_verify=False,
    )
    return _mission_call('cmd_play', ns)


def info(args: argparse.Namespace) -> int:
    tool = _bagtool()
    if tool is not None:
        return tool.info(args)
    return _mission_call('cmd_info', argparse.Namespace(bag=args.bag_path, fast=False))


def reindex(args: argparse.Namespace) -> int:
    tool = _bagtool()
    if tool is not None:
        return tool.reindex(args)
    print(f'[ERROR] [ros2bag]: reindex needs {BACKEND} (not installed)')
    return 1
