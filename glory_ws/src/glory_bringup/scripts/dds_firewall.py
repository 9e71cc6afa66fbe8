#!/usr/bin/env python3
"""Restrict the DDS ports of a two-host link to the peer (nftables); see --help.

dds_firewall.py show   --link enp3s0 --peer 10.42.0.2 --domain 42   # print the rules
sudo dds_firewall.py apply  --link enp3s0 --peer 10.42.0.2 --domain 42
sudo dds_firewall.py remove
"""

import argparse
import os
import shutil
import subprocess
import sys

from glory_bringup.dds_firewall import FirewallError, removal, ruleset


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog='dds_firewall.py',
        description='The nftables table inet glory_dds: on the dedicated link of a two-host '
        'base station, DDS ports open to the peer only (docs/real_robot.md, "Two hosts"). '
        'Nothing is applied unless asked: show prints, apply and remove change the firewall.',
    )
    p.add_argument('action', choices=('show', 'apply', 'remove'))
    p.add_argument('--link', help="this host's interface on the link")
    p.add_argument('--peer', action='append', default=[], help="the other host's address")
    p.add_argument(
        '--domain',
        type=int,
        default=int(os.environ.get('ROS_DOMAIN_ID', '0') or 0),
        help='ROS domain (default: $ROS_DOMAIN_ID, else 0)',
    )
    args = p.parse_args(argv)
    try:
        text = (
            removal()
            if args.action == 'remove'
            else ruleset(args.link or '', args.peer, args.domain)
        )
    except FirewallError as exc:
        print(f'dds_firewall: {exc}', file=sys.stderr)
        return 2
    if args.action == 'show':
        print(text, end='')
        return 0
    if shutil.which('nft') is None:
        print('dds_firewall: no `nft` here: apt-get install nftables', file=sys.stderr)
        return 2
    res = subprocess.run(['nft', '-f', '-'], input=text, text=True, capture_output=True)
    if res.returncode != 0:
        print(f'dds_firewall: nft refused: {res.stderr.strip()}', file=sys.stderr)
        return 1
    done = 'removed' if args.action == 'remove' else 'applied'
    print(f'dds_firewall: {done}: table inet glory_dds')
    return 0


if __name__ == '__main__':
    sys.exit(main())
