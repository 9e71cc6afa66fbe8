"""``ros2``: the top-level parser, the command table, and ros2cli's exit-code conventions.

Each command module (``glory_cli.verbs.<command>``) has ``DESCRIPTION`` and
``register(parser)``, which adds its verbs; a verb sets ``_main`` to a function
``(args) -> int | str | None``. As in ros2cli: None/0 is success, a string is an error printed to
stderr with exit code 1, argparse errors exit 2 with the usage, Ctrl-C exits 2 (SIGINT's number),
an external shutdown 15. No traceback reaches the user (GLORY_CLI_TRACEBACK=1 shows one).
"""

from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys
import traceback

from . import interrupted
from .fill import FieldError
from .interfaces import InterfaceError, ensure_ament_prefix

COMMANDS = ('action', 'bag', 'interface', 'node', 'param', 'run', 'service', 'topic')


class CliError(RuntimeError):
    """A user-facing error of a verb (the message is the whole story)."""


def make_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='ros2',
        description='ros2 is an extensible command-line tool for ROS 2.',
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        '--use-python-default-buffering',
        action='store_true',
        help='Do not force line buffering in stdout and instead use the python default buffering',
    )
    modules = {name: importlib.import_module(f'glory_cli.verbs.{name}') for name in COMMANDS}
    width = max(len(n) for n in COMMANDS)
    listing = '\n'.join(f'  {n.ljust(width)}  {modules[n].DESCRIPTION}' for n in COMMANDS)
    sub = parser.add_subparsers(
        title='Commands',
        description=listing,
        metavar='Call `ros2 <command> -h` for more detailed usage.',
        dest='_command',
    )
    for name, module in modules.items():
        command = sub.add_parser(
            name,
            description=module.DESCRIPTION,
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        command.set_defaults(_help=command.print_help)
        module.register(command)
    parser.set_defaults(_help=parser.print_help)
    return parser


def add_verbs(parser: argparse.ArgumentParser, command: str) -> argparse._SubParsersAction:
    """The verb sub-parsers of one command, ros2cli-style."""
    return parser.add_subparsers(
        title='Commands',
        metavar=f'Call `ros2 {command} <command> -h` for more detailed usage.',
        dest='_verb',
    )


def main(argv: list[str] | None = None) -> int:
    try:
        return _run(argv)
    except KeyboardInterrupt:
        return int(signal.SIGINT)
    except Exception as exc:
        if not interrupted(exc):  # a Ctrl-C inside an import comes out as its ImportError
            raise
        return int(signal.SIGINT)


def _run(argv: list[str] | None) -> int:
    ensure_ament_prefix()
    parser = make_parser()
    args = parser.parse_args(argv)
    if not args.use_python_default_buffering and hasattr(sys.stdout, 'reconfigure'):
        sys.stdout.reconfigure(line_buffering=True)
    func = getattr(args, '_main', None)
    if func is None:
        args._help()
        return 0
    try:
        rc = func(args)
    except KeyboardInterrupt:
        return int(signal.SIGINT)
    except BrokenPipeError:
        # the reader went away (`ros2 topic echo ... | head`): stop quietly, as a Unix tool
        # killed by SIGPIPE would; stdout to /dev/null so the exit flush does not fail again
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 128 + int(signal.SIGPIPE)
    except (CliError, FieldError, InterfaceError) as exc:
        rc = str(exc)
    except Exception as exc:  # never a traceback for the user; the lead can ask for one
        if interrupted(exc):  # a Ctrl-C inside a lazy import comes out as its ImportError
            return int(signal.SIGINT)
        try:
            from rclpy.executors import ExternalShutdownException
        except ImportError:  # pragma: no cover - rclpy is always there
            ExternalShutdownException = ()  # noqa: N806
        if isinstance(exc, ExternalShutdownException):
            return int(signal.SIGTERM)
        if os.environ.get('GLORY_CLI_TRACEBACK'):
            traceback.print_exc()
        rc = f'ros2: {type(exc).__name__}: {exc}'
    if rc is None:
        return 0
    if isinstance(rc, str):
        print(rc, file=sys.stderr)
        return 1
    return int(rc)
