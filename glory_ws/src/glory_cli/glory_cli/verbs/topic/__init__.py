"""``ros2 topic``: pub, echo, list, info, hz, type (Jazzy ros2topic's options and output).

One module per verb, as ros2topic has them (``glory_cli.verbs.topic.<verb>``: ``add_parser``
and ``main``); what several verbs share is :mod:`glory_cli.verbs.topic.api`, the argument
types are :mod:`glory_cli.argtypes`, filling and rendering messages :mod:`glory_cli.fill` and
:mod:`glory_cli.render`.
"""

from __future__ import annotations

import argparse
from importlib import import_module

from ...cli import add_verbs

DESCRIPTION = 'Various topic related sub-commands'
VERBS = ('pub', 'echo', 'list', 'info', 'hz', 'type')  # in ros2topic's help order


def register(parser: argparse.ArgumentParser) -> None:
    """The verbs of ``ros2 topic`` on its parser."""
    parser.add_argument(
        '--include-hidden-topics', action='store_true', help='Consider hidden topics as well'
    )
    verbs = add_verbs(parser, 'topic')
    for name in VERBS:
        import_module(f'{__name__}.{name}').add_parser(verbs)
