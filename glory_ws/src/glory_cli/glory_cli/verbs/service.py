"""``ros2 service``: list [-t], type, call SERVICE TYPE [VALUES] [-r RATE]."""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

from ..cli import CliError, add_verbs
from ..fill import fill_message, parse_values
from ..interfaces import get_service
from ..rosnode import NODE_NAME_PREFIX, CliNode, add_spin_time, is_hidden_name

DESCRIPTION = 'Various service related sub-commands'


def register(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        '--include-hidden-services', action='store_true', help='Consider hidden services as well'
    )
    verbs = add_verbs(parser, 'service')
    ls = verbs.add_parser('list', help='Output a list of available services')
    ls.add_argument(
        '-t', '--show-types', action='store_true', help='Additionally show the service type'
    )
    ls.add_argument(
        '-c',
        '--count-services',
        action='store_true',
        help='Only display the number of services discovered',
    )
    ls.add_argument(
        '--include-hidden-services', action='store_true', help='Consider hidden services as well'
    )
    add_spin_time(ls)
    ls.set_defaults(_main=list_main)

    ty = verbs.add_parser('type', help="Output a service's type")
    ty.add_argument(
        'service_name', help="Name of the ROS service to get type (e.g. '/talker/list_parameters')"
    )
    add_spin_time(ty)
    ty.set_defaults(_main=type_main)

    call = verbs.add_parser('call', help='Call a service')
    call.add_argument(
        'service_name', help="Name of the ROS service to call to (e.g. '/add_two_ints')"
    )
    call.add_argument('service_type', help="Type of the ROS service (e.g. 'std_srvs/srv/Empty')")
    group = call.add_mutually_exclusive_group()
    group.add_argument(
        'values',
        nargs='?',
        default='{}',
        help='Values to fill the service '
        "request with in YAML format (e.g. '{a: 1, b: 2}'), otherwise the "
        'service request will be published with default values',
    )
    group.add_argument('--stdin', action='store_true', help='Read values from standard input')
    call.add_argument(
        '-r', '--rate', metavar='N', type=float, help='Repeat the call at a specific rate in Hz'
    )
    call.set_defaults(_main=call_main)


def _services(node: Any, hidden: bool) -> list[tuple[str, list[str]]]:
    return [
        (n, list(t))
        for n, t in node.get_service_names_and_types()
        if hidden or not is_hidden_name(n)
    ]


def list_main(args: argparse.Namespace) -> None:
    with CliNode(args) as cli:
        services = _services(cli.node, args.include_hidden_services)
    if args.count_services:
        print(len(services))
        return
    for name, types in services:
        print(f'{name} [{", ".join(types)}]' if args.show_types else name)


def type_main(args: argparse.Namespace) -> int | None:
    with CliNode(args) as cli:
        services = dict(_services(cli.node, True))
    if args.service_name not in services:
        return 1
    for t in services[args.service_name]:
        print(t)
    return None


def call_main(args: argparse.Namespace) -> str | None:
    if args.rate is not None and args.rate <= 0:
        raise CliError('rate must be greater than zero')
    period = 1.0 / args.rate if args.rate else None
    try:
        srv = get_service(args.service_type)
    except LookupError as exc:
        raise CliError(f'The passed service type is invalid: {exc}') from None
    values = parse_values(sys.stdin.read() if args.stdin else args.values)
    request = srv.Request()
    fill_message(request, values)
    package, _, name = args.service_type.split('/')[0], None, args.service_type.split('/')[-1]
    with CliNode(
        node_name=f'{NODE_NAME_PREFIX}_requester_{package}_{name}', discover=False
    ) as cli:
        client = cli.node.create_client(srv, args.service_name)
        if not client.service_is_ready():
            print('waiting for service to become available...')
            cli.spin_until(client.service_is_ready)
        while True:
            print(f'requester: making request: {request!r}\n')
            last = time.monotonic()
            future = client.call_async(request)
            cli.spin_future(future)
            if future.result() is None:
                raise CliError(f'Exception while calling service: {future.exception()!r}')
            print(f'response:\n{future.result()!r}\n')
            if period is None:
                break
            wait = last + period - time.monotonic()
            if wait > 0:
                cli.spin_for(wait)
    return None
