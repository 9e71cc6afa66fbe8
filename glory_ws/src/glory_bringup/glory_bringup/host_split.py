"""A base station of two hosts (issue 24 Sec. 3): the dedicated link a host profile listens on.

A profile that runs the nodes of one host of two names the link in a ``link:`` mapping::

    link:
      host: camera                  # this host's part of the split (for the log)
      interface: '${link}'          # the dedicated link's interface (name or IPv4 address)
      peers: ['${peer}']            # the other host's address(es)

Every node of the profile then gets ``GLORY_DDS_INTERFACES`` and ``ROS_STATIC_PEERS`` (each
node applies ``glory_common.dds`` with them): the graph listens on loopback and that interface
only, and announces itself to the peers only (unicast; no multicast). Which nodes the other
host runs is said by the profile's ``peer_watch`` node (glory_bringup.peer_watch). No rclpy.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from glory_common.dds import INTERFACES_ENV, PEERS_ENV

from .command_lines import substitute
from .profiles import ProfileError


@dataclass(frozen=True)
class HostLink:
    """The ``link:`` of a profile (placeholders not yet substituted)."""

    host: str
    interface: str
    peers: tuple[str, ...]


def parse_link(raw: Any, where: str) -> HostLink | None:
    """The ``link:`` mapping of a profile (None when absent); ProfileError says what is wrong."""
    if raw is None:
        return None
    if not isinstance(raw, dict) or set(raw) - {'host', 'interface', 'peers'}:
        raise ProfileError(f'{where}: "link" must be a mapping of host, interface and peers')
    peers = raw.get('peers')
    if not isinstance(peers, list) or not peers or not all(isinstance(p, str) for p in peers):
        raise ProfileError(f'{where}: link.peers must be a non-empty list of addresses')
    interface = raw.get('interface')
    if not isinstance(interface, str) or not interface:
        raise ProfileError(f'{where}: link.interface must name the interface of the link')
    return HostLink(str(raw.get('host', '')), interface, tuple(peers))


def link_env(link: HostLink | None, variables: Mapping[str, str], profile: str) -> dict[str, str]:
    """The environment every node of the profile gets for ``link``; ProfileError when the
    interface or a peer is left empty (with the ``--set`` that gives it)."""
    if link is None:
        return {}
    where = f'profile {profile!r}, link'
    interface = substitute(link.interface, variables, where).strip()
    peers = [substitute(p, variables, where).strip() for p in link.peers]
    if not interface or not all(peers):
        raise ProfileError(
            f'profile {profile!r} runs one host of two and needs the dedicated link: '
            f"--set link=INTERFACE (this host's interface on it) --set peer=ADDRESS (the "
            'other host\'s address on it); docs/real_robot.md, "Two hosts"'
        )
    return {INTERFACES_ENV: interface, PEERS_ENV: ';'.join(peers)}
