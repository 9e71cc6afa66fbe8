"""The rclpy side of the house pattern: one declare, one --help, one diagnostics helper, one main.

Every Glory node:
- keeps one table of ``glory_common.params.Param`` rows (``PARAMS``),
- calls :func:`declare` once: every row declared with its description and range, every value
  validated (an integer where a float is declared is accepted), an unknown ``-p`` name refused;
  a bad value raises ``ParamError`` (one line: name, value, allowed range),
- gives ``declare`` an ``on_change`` for its dynamic rows: ``ros2 param set`` on one is
  validated by the same row, then ``on_change`` checks the whole new configuration (building
  it raises ParamError for a bad combination) and applies it at the node's point (the next
  goal, the next frame); a refusal is the same one-line reason and leaves the running value as
  it was; a read-only row's refusal says how to restart with another value,
- builds its ``/diagnostics`` with :func:`diag_status`,
- has ``main(args=None)`` = :func:`run_node`, which prints ``--help`` from the table, turns a
  ``ParamError`` into one line on stderr and exit 2 before anything moves, and shuts down
  cleanly on SIGINT.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Mapping, Sequence
import enum
import signal
import sys
import threading
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from glory_common.dds import DdsScopeError, apply_dds_profile
from glory_common.graph import NameTakenError, refuse_if_taken
from glory_common.params import Changes, Param, ParamError, read_only_reason, validate

# Parameters rclpy or the ROS tools may set on any node.
_ALWAYS_ALLOWED = ('use_sim_time', 'start_type_description_service')


class DiagLevel(enum.IntEnum):
    """diagnostic_msgs/DiagnosticStatus levels."""

    OK = 0
    WARN = 1
    ERROR = 2
    STALE = 3


def descriptor(p: Param) -> ParameterDescriptor:
    """The ParameterDescriptor of a row: description with unit and when a change takes effect
    (or how to restart with another value), range as a constraint, read-only unless dynamic."""
    unit = f' [{p.unit}]' if p.unit else ''
    return ParameterDescriptor(
        description=f'{p.description}{unit}; {p.change_note()}',
        additional_constraints=p.allowed(),
        read_only=not p.dynamic,
        dynamic_typing=True,  # our validation decides, so an int for a float is accepted
    )


def declare(
    node: Node,
    table: Sequence[Param],
    on_change: Callable[[Changes], None] | None = None,
) -> dict[str, Any]:
    """Declare every row on ``node``; return the validated values by name.

    Raises ParamError for a value outside its row's range or of the wrong type, and for a
    ``-p`` override that names no row. ``on_change`` (required when a row is dynamic): called
    with the validated values of a ``ros2 param set`` on dynamic rows; it applies them (at the
    node's point) or raises ParamError (or a config's ValueError) to refuse them (its text is
    the refusal). The returned
    dict is kept up to date with every change that was taken.
    """
    by_name = {p.name: p for p in table}
    if on_change is None and any(p.dynamic for p in table):
        raise TypeError(f'{node.get_name()}: dynamic parameters but no on_change to apply them')
    values: dict[str, Any] = {}
    for p in table:
        try:
            param = node.declare_parameter(p.name, p.default, descriptor(p))
        except Exception as exc:  # rclpy's own refusals (e.g. a value it cannot represent)
            raise ParamError(f'parameter {p.name!r}: {exc}') from None
        value = param.value
        if value is None and p.kind == 'list':
            # rclpy has no type for an empty list (default [] or `-p name:=[]`): NOT_SET.
            value = []
        values[p.name] = validate(p, value)
    overrides = getattr(node, '_parameter_overrides', {}) or {}
    unknown = sorted(
        n
        for n in overrides
        if n not in by_name and n not in _ALWAYS_ALLOWED and not n.startswith('qos_overrides.')
    )
    if unknown:
        raise ParamError(
            f'unknown parameter {unknown[0]!r} for node {node.get_name()}'
            f'{" (and " + ", ".join(map(repr, unknown[1:])) + ")" if unknown[1:] else ""}; '
            f'known: {", ".join(sorted(by_name))}'
        )

    def on_set(changes: list[Any]) -> SetParametersResult:
        taken: dict[str, Any] = {}
        try:
            for change in changes:
                p = by_name.get(change.name)
                if p is None:
                    continue
                if not p.dynamic:
                    raise ParamError(read_only_reason(p))
                value = [] if change.value is None and p.kind == 'list' else change.value
                taken[p.name] = validate(p, value)
            if taken and on_change is not None:
                on_change(taken)
        except (ParamError, ValueError) as exc:  # a config's own refusal (its one line)
            return SetParametersResult(successful=False, reason=str(exc))
        except Exception as exc:  # never die on a value; say what went wrong instead
            node.get_logger().error(f'parameters {sorted(taken)} not applied: {exc!r}')
            return SetParametersResult(
                successful=False, reason=f'{", ".join(sorted(taken))}: not applied: {exc!r}'
            )
        values.update(taken)
        if taken:
            node.get_logger().info(
                'parameters set: '
                + ', '.join(f'{n} = {v!r} ({by_name[n].applies})' for n, v in taken.items())
            )
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(on_set)
    _explain_read_only(node, by_name)
    return values


def _explain_read_only(node: Node, by_name: Mapping[str, Param]) -> None:
    """rclpy refuses a read-only parameter before any callback, with 'Trying to set a read-only
    parameter: NAME.'; give the row's reason instead, which says how to restart with another
    value. (rclpy Jazzy checks it in ``Node._apply_descriptor``; test_params pins that.)"""
    check = getattr(node, '_apply_descriptor', None)
    if check is None:
        return

    def apply_descriptor(parameter: Any, *args: Any, **kwargs: Any) -> SetParametersResult:
        result = check(parameter, *args, **kwargs)
        p = by_name.get(parameter.name)
        if not result.successful and p is not None and 'read-only' in result.reason:
            result.reason = read_only_reason(p)
        return result

    node._apply_descriptor = apply_descriptor


def retime(timer: Any, period: float) -> None:
    """Give a running rclpy timer a new period [s]; it takes effect from its next period."""
    timer.timer_period_ns = int(round(period * 1e9))


def diag_status(
    name: str,
    hardware_id: str,
    level: DiagLevel | int | str,
    message: str,
    values: Mapping[str, Any],
) -> DiagnosticStatus:
    """A DiagnosticStatus with string key/values; ``level`` a DiagLevel, its value or name."""
    if isinstance(level, str):
        level = DiagLevel[level]
    return DiagnosticStatus(
        level=bytes([int(level)]),
        name=name,
        message=message,
        hardware_id=hardware_id,
        values=[KeyValue(key=str(k), value=str(v)) for k, v in values.items()],
    )


def handle_help(description: str, table: Sequence[Param], args: Sequence[str] | None) -> None:
    """Print usage with the parameter table and exit 0 when --help/-h is among the arguments."""
    from rclpy.utilities import remove_ros_args

    argv = list(sys.argv if args is None else args)
    parser = argparse.ArgumentParser(
        prog=argv[0] if argv else None,
        description=description,
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog='parameters (--ros-args -p name:=value, or --params-file FILE.yaml):\n'
        + '\n'.join('  ' + p.help_line() for p in table),
    )
    parser.parse_known_args(remove_ros_args(argv)[1:])


def run_node(
    make_node: Callable[[], Node],
    description: str,
    table: Sequence[Param],
    args: Sequence[str] | None = None,
    *,
    errors: tuple[type[BaseException], ...] = (),
    orderly_sigint: bool = True,
    name: str = '',
) -> int:
    """The Jazzy main: --help, init, build, spin until SIGINT, clean shutdown; the exit code.

    A ParamError (or one of ``errors``: a bad config file, a missing device the node cannot
    start without) while building the node is one line on stderr and exit 2.

    ``orderly_sigint`` (the default for every node; False gives rclpy's own SIGINT handler):
    rclpy's handler shuts the context down at once, under the feet of a thread that publishes
    (``Failed to publish: publisher's context is invalid``); here SIGINT only sets an event
    that the spin loop checks (the executor wakes every 0.1 s), so ``destroy_node`` stops them
    while the context is still valid, and only then is the context shut down. An event, not
    Python's KeyboardInterrupt: that would be raised wherever the main thread is, also inside
    rclpy's conversion of a message it is taking ("Unable to convert call argument").
    The node ends the spin itself by shutting its context down (``node.context.shutdown()``).

    Before ``rclpy.init`` the Glory Fast DDS profile is applied (`glory_common.dds`) unless
    the user chose one, so a node started alone gets the same transports as under bringup.py.

    ``name``: the node's name; before the node is built, a node of that name (with the command
    line's remappings) already on the domain makes it refuse to start: one line, exit 2
    (`glory_common.graph.refuse_if_taken`; issue 24 Sec. 4, one graph per robot).

    SIGINT may arrive blocked (the runner starts its children so, glory_bringup.named: a
    signal during the imports would end in a traceback); it stays blocked (or is blocked) while
    the node is built and is unblocked once it is, so a SIGINT that came during the imports or
    the build ends the node cleanly right after. The runner reads the blocked SIGINT as "still
    starting" and waits for it (glory_bringup.supervisor.Child.starting): a display node that
    takes seconds to build on a loaded machine is not escalated to SIGTERM while it builds.
    """
    handle_help(description, table, args)
    prog = (list(sys.argv if args is None else args) or ['node'])[0]
    try:
        apply_dds_profile()  # before the first participant: the graph's transports, discovery
    except DdsScopeError as exc:
        print(f'{prog}: {exc}', file=sys.stderr, flush=True)
        return 2
    if orderly_sigint:
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions

        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.SIGTERM)
    else:
        rclpy.init(args=args)
    node = None
    code = 0
    stop = threading.Event()
    if orderly_sigint:  # before the node is built: a SIGINT meanwhile ends it right after
        signal.signal(signal.SIGINT, lambda _signum, _frame: stop.set())
        # blocked while the node is built: the runner sees it still starting (SigBlk) and waits
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        if name:
            refuse_if_taken(None, name)
        node = make_node()
        if orderly_sigint:
            executor = SingleThreadedExecutor(context=node.context)
            executor.add_node(node)
            signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})  # a pending one: stop
            while node.context.ok() and not stop.is_set():
                executor.spin_once(timeout_sec=0.1)
        else:
            signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
            rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ParamError, NameTakenError, *errors) as exc:
        print(f'{prog}: {exc}', file=sys.stderr, flush=True)
        code = 2
    except Exception:
        # stopped while it was being built (SIGINT, or SIGTERM: rclpy shuts the context down
        # under the constructor): a stop, not a failure, and no traceback
        if not (stop.is_set() or not rclpy.ok()):
            raise
    finally:
        if orderly_sigint:  # a build that failed: a SIGINT pending meanwhile only sets ``stop``
            signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code
