"""``ros2 param``: list, get, set, dump, describe (through the node's parameter services)."""

from __future__ import annotations

import argparse
from collections.abc import Iterator
from contextlib import contextmanager
import re
import sys
from typing import Any

from ..cli import CliError, add_verbs
from ..rosnode import CliNode, add_spin_time, node_names

DESCRIPTION = 'Various param related sub-commands'
SERVICE_TIMEOUT_S = 5.0

TYPE_LABELS = {  # ParameterType -> (label of `param get`, ParameterValue field)
    1: ('Boolean value is:', 'bool_value'),
    2: ('Integer value is:', 'integer_value'),
    3: ('Double value is:', 'double_value'),
    4: ('String value is:', 'string_value'),
    5: ('Byte values are:', 'byte_array_value'),
    6: ('Boolean values are:', 'bool_array_value'),
    7: ('Integer values are:', 'integer_array_value'),
    8: ('Double values are:', 'double_array_value'),
    9: ('String values are:', 'string_array_value'),
}
TYPE_NAMES = {
    0: 'not set',
    1: 'boolean',
    2: 'integer',
    3: 'double',
    4: 'string',
    5: 'byte array',
    6: 'boolean array',
    7: 'integer array',
    8: 'double array',
    9: 'string array',
}


def _node_args(p: argparse.ArgumentParser, optional: bool = False) -> None:
    p.add_argument('node_name', nargs='?' if optional else None, help='Name of the ROS node')
    p.add_argument(
        '--include-hidden-nodes', action='store_true', help='Consider hidden nodes as well'
    )
    add_spin_time(p)


def _timeout(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        '--timeout',
        metavar='N',
        type=int,
        default=1,
        help='Wait for N seconds until node becomes available (default %(default)s sec)',
    )


def register(parser: argparse.ArgumentParser) -> None:
    verbs = add_verbs(parser, 'param')
    ls = verbs.add_parser('list', help='Output a list of available parameters')
    _node_args(ls, optional=True)
    ls.add_argument(
        '--filter', nargs=1, help='Only parameters matching the regex expression will be showed'
    )
    ls.add_argument(
        '--param-prefixes',
        nargs='+',
        default=[],
        help='Only list parameters with the provided prefixes',
    )
    ls.add_argument(
        '--param-type', action='store_true', help='Print parameter types with parameter names'
    )
    ls.set_defaults(_main=list_main)

    get = verbs.add_parser('get', help='Get parameter')
    _node_args(get)
    get.add_argument('parameter_name', help='Name of the parameter')
    get.add_argument('--hide-type', action='store_true', help='Hide the type information')
    _timeout(get)
    get.set_defaults(_main=get_main)

    st = verbs.add_parser('set', help='Set parameter')
    _node_args(st)
    st.add_argument('parameter_name', help='Name of the parameter')
    st.add_argument('value', help='Value of the parameter')
    _timeout(st)
    st.set_defaults(_main=set_main)

    dump = verbs.add_parser(
        'dump', help='Show all of the parameters of a node in a YAML file format'
    )
    _node_args(dump)
    _timeout(dump)
    dump.set_defaults(_main=dump_main)

    desc = verbs.add_parser(
        'describe', help='Show descriptive information about declared parameters'
    )
    _node_args(desc)
    desc.add_argument('parameter_names', nargs='+', help='Names of the parameters')
    _timeout(desc)
    desc.set_defaults(_main=describe_main)


def absolute(name: str) -> str:
    return name if name.startswith('/') else '/' + name


@contextmanager
def node_session(args: argparse.Namespace) -> Iterator[tuple[CliNode, str]]:
    """The CLI node once ``args.node_name`` is in the graph (``--timeout`` s), and its name."""
    name = absolute(args.node_name)
    with CliNode(args) as cli:

        def found() -> bool:
            return name in node_names(cli.node, args.include_hidden_nodes)

        if not cli.spin_until(found, args.timeout):
            raise CliError('Node not found')
        yield cli, name


def _call(cli: CliNode, node_name: str, service: str, srv_type: type, request: Any) -> Any:
    client = cli.node.create_client(srv_type, f'{node_name}/{service}')
    try:
        if not cli.spin_until(client.service_is_ready, SERVICE_TIMEOUT_S):
            raise CliError(
                f'Wait for service timed out waiting for parameter services for node {node_name}'
            )
        future = client.call_async(request)
        cli.spin_future(future)
        if future.result() is None:
            raise CliError(
                f"Exception while calling service of node '{node_name}': {future.exception()}"
            )
        return future.result()
    finally:
        cli.node.destroy_client(client)


def list_names(cli: CliNode, node_name: str, prefixes: list[str] | None = None) -> list[str]:
    from rcl_interfaces.srv import ListParameters

    req = ListParameters.Request(prefixes=prefixes or [])
    return sorted(_call(cli, node_name, 'list_parameters', ListParameters, req).result.names)


def get_values(cli: CliNode, node_name: str, names: list[str]) -> list[Any]:
    from rcl_interfaces.srv import GetParameters

    req = GetParameters.Request(names=names)
    return list(_call(cli, node_name, 'get_parameters', GetParameters, req).values)


def python_value(pvalue: Any) -> Any:
    """rcl_interfaces ParameterValue -> plain Python (lists for arrays), None when not set."""
    entry = TYPE_LABELS.get(pvalue.type)
    if entry is None:
        return None
    value = getattr(pvalue, entry[1])
    if hasattr(value, 'tolist'):
        return value.tolist()
    if isinstance(value, (list, tuple)) or type(value).__name__ == 'array':
        return list(value)
    return value


def list_main(args: argparse.Namespace) -> str | None:
    regex = re.compile(args.filter[0]) if args.filter else None
    with CliNode(args) as cli:
        names = sorted(node_names(cli.node, args.include_hidden_nodes))
        if args.node_name:
            target = absolute(args.node_name)
            if target not in names:
                return 'Node not found'
            names = [target]
        for node_name in names:
            try:
                params = list_names(cli, node_name, args.param_prefixes)
            except CliError as exc:
                print(exc, file=sys.stderr)
                continue
            if regex is not None:
                params = [p for p in params if regex.match(p)]
            if not args.node_name and params:
                print(f'{node_name}:')
            types = {}
            if args.param_type and params:
                from rcl_interfaces.srv import DescribeParameters

                req = DescribeParameters.Request(names=params)
                resp = _call(cli, node_name, 'describe_parameters', DescribeParameters, req)
                types = {d.name: TYPE_NAMES.get(d.type, 'unknown') for d in resp.descriptors}
            for p in params:
                print(f'  {p} (type: {types[p]})' if args.param_type else f'  {p}')
    return None


def get_main(args: argparse.Namespace) -> str | None:
    with node_session(args) as (cli, node_name):
        values = get_values(cli, node_name, [args.parameter_name])
    if not values:
        return 'Parameter not set'
    pvalue = values[0]
    if pvalue.type == 0:
        print('Parameter not set.')
        return None
    if pvalue.type not in TYPE_LABELS:
        return f"Unknown parameter type '{pvalue.type}'"
    value = python_value(pvalue)
    if args.hide_type:
        print(value)
    else:
        print(TYPE_LABELS[pvalue.type][0], value)
    return None


def set_main(args: argparse.Namespace) -> str | None:
    from rcl_interfaces.msg import Parameter
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import get_parameter_value

    with node_session(args) as (cli, node_name):
        param = Parameter(name=args.parameter_name, value=get_parameter_value(args.value))
        req = SetParameters.Request(parameters=[param])
        result = _call(cli, node_name, 'set_parameters', SetParameters, req).results[0]
    if result.successful:
        print('Set parameter successful' + (f': {result.reason}' if result.reason else ''))
        return None
    print(
        'Setting parameter failed' + (f': {result.reason}' if result.reason else ''),
        file=sys.stderr,
    )
    return 1


def _insert(tree: dict, key: str, value: Any) -> None:
    head, dot, rest = key.partition('.')
    if dot:
        _insert(tree.setdefault(head, {}), rest, value)
    else:
        tree[key] = value


def dump_main(args: argparse.Namespace) -> str | None:
    import yaml

    with node_session(args) as (cli, node_name):
        names = list_names(cli, node_name)
        values = get_values(cli, node_name, names)
    params: dict = {}
    for name, pvalue in zip(names, values, strict=False):
        _insert(params, name, python_value(pvalue))
    print(yaml.dump({node_name: {'ros__parameters': params}}, default_flow_style=False))
    return None


def describe_main(args: argparse.Namespace) -> str | None:
    from rcl_interfaces.srv import DescribeParameters

    with node_session(args) as (cli, node_name):
        req = DescribeParameters.Request(names=args.parameter_names)
        resp = _call(cli, node_name, 'describe_parameters', DescribeParameters, req)
    for d in resp.descriptors:
        print(f'Parameter name: {d.name}')
        print(f'  Type: {TYPE_NAMES.get(d.type, "unknown")}')
        if d.description:
            print(f'  Description: {d.description}')
        if d.additional_constraints:
            print(f'  Constraints: {d.additional_constraints}')
        if d.read_only:
            print('  Read only: true')
        for r in d.floating_point_range:
            print(f'  Min value: {r.from_value}\n  Max value: {r.to_value}')
            if r.step:
                print(f'  Step: {r.step}')
        for r in d.integer_range:
            print(f'  Min value: {r.from_value}\n  Max value: {r.to_value}')
            if r.step:
                print(f'  Step: {r.step}')
    return None
