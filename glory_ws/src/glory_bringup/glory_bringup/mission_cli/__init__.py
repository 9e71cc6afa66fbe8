"""``scripts/mission.py``: Glory's mission command line, one module per verb.

Each verb module exposes ``add_parser(subparsers)`` (adds its sub-parser and sets
``func=run`` on it) and ``run(args, ros_argv) -> int`` (the exit code: 0 ok, 1 failure such as
a rejected goal or no planner, 2 bad bag or bad arguments). Adding a verb is one line: its
module name in :data:`VERB_NAMES`. The bag verbs are thin front ends of glory_bag's verbs
(:mod:`glory_bag.record`, ``play``, ``info``, ``reindex``), which ``ros2 bag`` uses too.
"""

from __future__ import annotations

import argparse
from importlib import import_module
import re
import sys
from types import ModuleType

from glory_bag.errors import BagError

EXIT_BAD = 2
VERB_NAMES = ('goal', 'record', 'play', 'info', 'report', 'reindex', 'fit', 'predict', 'excite')
VERBS: list[ModuleType] = [import_module(f'{__name__}.{name}') for name in VERB_NAMES]
# '-1e3', '-.5', '-2', '-inf': a negative number, not an option (argparse takes '-1e3' for one)
_NEGATIVE_NUMBER = re.compile(r'^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-(inf|infinity|nan)$', re.I)


def make_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog='mission.py',
        description='Glory missions: send a goal, record/play/inspect/reindex bags, plot a '
        'report, fit the robot to a bag, predict a mission open loop, excite a new robot.',
    )
    sub = p.add_subparsers(dest='command', required=True, metavar='VERB')
    for verb in VERBS:
        verb.add_parser(sub)
    return p


def protect_negative_numbers(argv: list[str]) -> list[str]:
    """Prefix negative numbers with a space so that argparse reads them as values.

    ``float(' -1e3')`` is -1000.0; argparse only treats arguments starting with '-' as options.
    """
    return [' ' + a if _NEGATIVE_NUMBER.match(a) else a for a in argv]


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    ros_argv: list[str] = []
    if '--ros-args' in argv:
        i = argv.index('--ros-args')
        argv, ros_argv = argv[:i], ['mission.py', *argv[i:]]
    args = make_parser().parse_args(protect_negative_numbers(argv))
    args.tool = 'mission'
    try:
        return args.func(args, ros_argv)
    except BagError as exc:
        print(f'mission {args.command}: {exc}', file=sys.stderr)
        return EXIT_BAD
