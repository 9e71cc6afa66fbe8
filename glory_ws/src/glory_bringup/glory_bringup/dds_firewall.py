"""The firewall of a host of two (issue 29): the DDS ports of the link open to the peer only.

The graph of a two-host profile listens on loopback and the dedicated link (glory_common.dds);
Fast DDS matches any participant whose announcement reaches it, so on the link the DDS ports
are restricted to the other host's address by an nftables table (``inet glory_dds``). This
module writes the ruleset; ``scripts/dds_firewall.py`` shows it, applies it (``nft -f -``, only
when told: bringup never touches the firewall) or removes it. No rclpy.

The DDS ports of a domain ``d`` (the RTPS port mapping, Fast DDS's defaults): 7400 + 250 d up
to 249 above (discovery and user traffic of up to 120 participants), and 7000-7399, where
Fast DDS puts the readers that ask for a network flow of their own. What remains without DDS
security: a host on the link that sends with the peer's address (spoofing; a switch port or
the cable taken over) passes these rules; docs/real_robot.md.
"""

from __future__ import annotations

from collections.abc import Sequence
import ipaddress
import re

TABLE = 'glory_dds'
PORT_BASE, DOMAIN_GAIN, PORTS_PER_DOMAIN = 7400, 250, 250
FLOW_PORTS = (7000, 7399)
_IFACE = re.compile(r'^[A-Za-z0-9_.:@-]{1,15}$')


class FirewallError(ValueError):
    """A link, peer or domain the rules cannot be written for (one line)."""


def domain_ports(domain: int) -> tuple[int, int]:
    """The first and last UDP port of DDS domain ``domain``."""
    if not 0 <= domain <= 232:
        raise FirewallError(f'domain {domain}: ROS domains are 0-232 (ROS_DOMAIN_ID)')
    first = PORT_BASE + DOMAIN_GAIN * domain
    return first, min(65535, first + PORTS_PER_DOMAIN - 1)


def ruleset(link: str, peers: Sequence[str], domain: int) -> str:
    """The nftables script for ``link`` (interface name), ``peers`` (IPv4) and ``domain``."""
    if not _IFACE.match(link):
        raise FirewallError(f'--link {link!r}: give the interface name of the dedicated link')
    if not peers:
        raise FirewallError("--peer: give the other host's address on the link")
    for peer in peers:
        try:
            ipaddress.IPv4Address(peer)
        except ValueError:
            raise FirewallError(f'--peer {peer!r}: an IPv4 address') from None
    first, last = domain_ports(domain)
    ports = f'{{ {FLOW_PORTS[0]}-{FLOW_PORTS[1]}, {first}-{last} }}'
    allowed = '{ ' + ', '.join(peers) + ' }'
    return '\n'.join(
        [
            f'# Glory: DDS on {link} for domain {domain} from {", ".join(peers)} only',
            f'table inet {TABLE}',
            f'delete table inet {TABLE}',
            f'table inet {TABLE} {{',
            '  chain input {',
            '    type filter hook input priority filter; policy accept;',
            f'    iifname "{link}" udp dport {ports} ip saddr != {allowed} counter drop',
            f'    iifname "{link}" udp dport {ports} meta nfproto ipv6 counter drop',
            '  }',
            '}',
            '',
        ]
    )


def removal() -> str:
    """The nftables script that removes the table (and nothing else)."""
    return f'table inet {TABLE}\ndelete table inet {TABLE}\n'
