"""Command line of ``scripts/bringup.py``: start a profile's graph and supervise it."""

from __future__ import annotations

import argparse
import os
import signal
import sys
import threading

from glory_common.dds import DdsScopeError, apply_dds_profile

from .arena_roster import robot_count, robot_pty_pairs
from .command_lines import Command, LaunchOptions, build_commands
from .dds_watch import ListenWatch, graph_scope_line, node_scope
from .enclaves import with_enclaves
from .host_split import link_env
from .name_check import mark_checked, names_taken
from .profiles import (
    Profile,
    ProfileError,
    default_profiles,
    describe,
    load_profiles,
    parse_overrides,
    parse_variables,
)
from .pty_pair import LinkedPtyPair
from .supervisor import Supervisor, SupervisorOptions

EXIT_USAGE = 2


def resolve(
    profile: Profile, options: LaunchOptions, dry: bool = False
) -> tuple[list[Command], list[LinkedPtyPair]]:
    """A profile's commands, with its pty pairs made (none for a dry run); ProfileError."""
    count = robot_count(profile, {**profile.variables, **options.variables})
    pairs = {**profile.pty_pairs, **robot_pty_pairs(profile, count)}
    relays = [] if dry else [LinkedPtyPair(n, e) for n, e in pairs.items()]
    try:
        pty_paths = {}
        for relay in relays:
            pty_paths.update(relay.paths)
        for pair, ends in pairs.items():  # placeholders for a dry run
            for end in ends:
                pty_paths.setdefault(f'{pair}.{end}', f'<pty {pair}.{end}>')
        return build_commands(profile, options, pty_paths, check_files=not dry), relays
    except BaseException:
        for relay in relays:
            relay.close()
        raise


def graph_commands(
    profile_name: str, params: list[str], variables: dict[str, str] | None = None
) -> tuple[list[Command], list[LinkedPtyPair]]:
    """The commands (and pty relays) of a bringup profile, as bringup.py would start them."""
    profiles = load_profiles()
    profile = profiles[profile_name]
    options = LaunchOptions(
        overrides=parse_overrides(params, profile), variables=dict(variables or {})
    )
    return resolve(profile, options)


def make_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog='bringup.py',
        description=(
            'Start a Glory graph (a profile of config/profiles.yaml) as processes, prefix their '
            'logs, forward SIGINT/SIGTERM and stop every node cleanly. Exits non-zero naming '
            'the node that died.'
        ),
        epilog='Example: bringup.py sim --ns robot1 --param planner.strategy:=paper',
    )
    p.add_argument('profile', nargs='?', help='profile name (see --list)')
    p.add_argument('--ns', default='', help='namespace for every node (-r __ns:=/NS)')
    p.add_argument(
        '--param',
        '-p',
        action='append',
        default=[],
        metavar='NODE.KEY:=VALUE',
        help='override a parameter of one node of the profile (repeatable)',
    )
    p.add_argument(
        '--set',
        action='append',
        default=[],
        metavar='NAME=VALUE',
        help='value of a ${NAME} placeholder of the profile (e.g. --set bag=out/mission)',
    )
    p.add_argument(
        '--respawn',
        action='append',
        default=[],
        metavar='NODE',
        help='restart NODE when it dies (after 0.2 s, backoff x2 up to 30 s, limit 5 in a row; '
        'from a spare process kept ready; repeatable)',
    )
    p.add_argument(
        '--no-respawn',
        action='append',
        default=[],
        metavar='NODE',
        help='never restart NODE, whatever the profile says (repeatable)',
    )
    p.add_argument('--list', action='store_true', help='list profiles (or the commands of one)')
    p.add_argument('--dry-run', action='store_true', help='print the commands, start nothing')
    p.add_argument('--profiles', default=str(default_profiles()), help='profiles YAML file')
    p.add_argument(
        '--grace',
        type=float,
        default=3.0,
        help='seconds a node gets after SIGINT before SIGTERM (default 3)',
    )
    p.add_argument(
        '--term-grace',
        type=float,
        default=1.0,
        help='seconds after SIGTERM before SIGKILL (default 1)',
    )
    return p


def main(argv: list[str] | None = None) -> int:
    args = make_parser().parse_args(argv)
    try:
        profiles = load_profiles(args.profiles)
        if args.list and not args.profile:
            for profile in profiles.values():
                print(describe(profile))
            return 0
        if not args.profile:
            print(
                'bringup: give a PROFILE (or --list); profiles: ' + ', '.join(profiles),
                file=sys.stderr,
            )
            return EXIT_USAGE
        if args.profile not in profiles:
            print(
                f'bringup: unknown profile {args.profile!r}; profiles: ' + ', '.join(profiles),
                file=sys.stderr,
            )
            return EXIT_USAGE
        profile = profiles[args.profile]
        respawn = {n: True for n in args.respawn}
        respawn.update({n: False for n in args.no_respawn})
        options = LaunchOptions(
            namespace=args.ns,
            overrides=parse_overrides(args.param, profile),
            variables=parse_variables(args.set, profile),
            respawn=respawn,
        )
        dry = args.list or args.dry_run
        variables = {**profile.variables, **options.variables}
        link = {} if args.list else link_env(profile.link, variables, profile.name)
        commands, relays = resolve(profile, options, dry)
    except ProfileError as exc:
        print(f'bringup: {exc}', file=sys.stderr)
        return EXIT_USAGE
    if dry:
        print(describe(profile))
        for cmd in commands:
            print(f'{cmd.name}: {" ".join(cmd.argv)}')
        return 0
    env = dict(os.environ)
    env.update(link)  # a host of two: the dedicated link and its peer (host_split)
    commands = with_enclaves(commands, env)  # SROS2: each node in its own enclave
    try:
        # loopback only unless on a link; large frames through shared memory (fastdds.xml)
        apply_dds_profile(env)
        scopes = {c.name: node_scope({**env, **c.env}) for c in commands}
    except DdsScopeError as exc:
        for relay in relays:
            relay.close()
        print(f'bringup: {exc}', file=sys.stderr)
        return EXIT_USAGE
    apply_dds_profile()  # the name check's participant too
    taken = names_taken(commands, env)  # one graph per robot (name_check.py)
    if taken:
        for relay in relays:
            relay.close()
        print(f'bringup: {taken}', file=sys.stderr, flush=True)
        return EXIT_USAGE
    mark_checked(env)
    print(f'bringup: {graph_scope_line(scopes)}', file=sys.stderr, flush=True)
    for relay in relays:
        print(f'bringup: pty pair {relay.name}: {relay.paths}', file=sys.stderr, flush=True)
    sup = Supervisor(commands, SupervisorOptions(args.grace, args.term_grace), env=env)
    watch_stop = threading.Event()
    watch = ListenWatch(
        scopes, lambda text: print(f'bringup: {text}', file=sys.stderr, flush=True)
    )
    threading.Thread(
        target=watch.run,
        args=(lambda: [(c.name, c.pid) for c in sup.children if c.popen.returncode is None],),
        kwargs={'stop': watch_stop, 'period': 2.0},
        name='dds-watch',
        daemon=True,
    ).start()

    def on_signal(signum: int, _frame: object) -> None:
        sup.request_stop(signum)

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGHUP, on_signal)
    try:
        outcome = sup.run()
    finally:
        watch_stop.set()
        for relay in relays:
            relay.close()
    for name, how in (outcome.results or {}).items():
        print(f'bringup: {name}: {how}', file=sys.stderr)
    print(f'bringup: {outcome.closing_line()}', file=sys.stderr, flush=True)
    return outcome.exit_code


if __name__ == '__main__':
    sys.exit(main())
