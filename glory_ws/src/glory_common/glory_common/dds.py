"""The Fast DDS profile of every Glory process and where it listens (``fastdds.xml``). No rclpy.

Large camera frames through shared memory, fast discovery and 0.1 s writer heartbeats; the
file says why for each setting. Where the graph listens (issue 29): on loopback only, unless
the process is told to listen on a dedicated link to a second host:

- ``GLORY_DDS_INTERFACES``: interfaces (names or IPv4 addresses) beyond loopback the UDP
  transport binds to, separated by ``;`` or ``,`` (the two-host profiles set it to the link's
  interface); empty by default.
- ``ROS_STATIC_PEERS``: the other host's addresses (``;``-separated, as ROS reads it); they
  become the profile's initial peers. Discovery is unicast only: nothing listens on multicast.
- ``GLORY_DDS_SHM=0``: no shared-memory transport (UDP on loopback between local processes;
  for a container that cannot share ``/dev/shm`` with the host's nodes).

The loopback-only profile is ``fastdds.xml`` itself; any other scope gets a copy of it with
the interfaces and peers filled in (:func:`render_profile`), written once under the temporary
directory. ``ROS_AUTOMATIC_DISCOVERY_RANGE`` is set to ``SYSTEM_DEFAULT`` (unless ``OFF``):
with ``LOCALHOST`` rmw_fastrtps appends a UDP transport of its own that binds every interface,
which would undo the allowlist; ``ROS_LOCALHOST_ONLY`` (deprecated, same effect) is dropped.
A profile the user chose (``FASTRTPS_DEFAULT_PROFILES_FILE`` naming another file) is left
alone, and so is everything with ``GLORY_DDS_PROFILE=0``. Inert for other RMWs.
"""

from __future__ import annotations

from collections.abc import Mapping, MutableMapping
from dataclasses import dataclass
import fcntl
import hashlib
import ipaddress
import os
from pathlib import Path
import socket
import struct
import tempfile
import xml.etree.ElementTree as ET

DDS_PROFILE = Path(__file__).with_name('fastdds.xml')
ENV = 'FASTRTPS_DEFAULT_PROFILES_FILE'
DISABLE_ENV = 'GLORY_DDS_PROFILE'
INTERFACES_ENV = 'GLORY_DDS_INTERFACES'
SHM_ENV = 'GLORY_DDS_SHM'
PEERS_ENV = 'ROS_STATIC_PEERS'
RANGE_ENV = 'ROS_AUTOMATIC_DISCOVERY_RANGE'
LOCALHOST_ONLY_ENV = 'ROS_LOCALHOST_ONLY'
RANGE_WITH_PROFILE = 'SYSTEM_DEFAULT'
LOOPBACK = '127.0.0.1'
NS = 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'
_SIOCGIFADDR = 0x8915


class DdsScopeError(ValueError):
    """A DDS scope that cannot be applied (says which variable, which value, what to do)."""


@dataclass(frozen=True)
class DdsScope:
    """Where a Glory process's DDS transports listen and whom it announces itself to.

    ``interfaces``: (name, IPv4 address) of each interface beyond loopback; ``peers``: IPv4
    addresses of the other host(s); ``shm``: shared memory between local processes.
    """

    interfaces: tuple[tuple[str, str], ...] = ()
    peers: tuple[str, ...] = ()
    shm: bool = True

    @property
    def addresses(self) -> tuple[str, ...]:
        """Every IPv4 address the transports bind to, loopback first."""
        return (LOOPBACK, *(addr for _, addr in self.interfaces))

    @property
    def loopback_only(self) -> bool:
        return not self.interfaces

    def allows(self, address: str) -> bool:
        """True when a socket bound to ``address`` listens where this scope says it may."""
        try:
            ip = ipaddress.ip_address(address)
        except ValueError:
            return False
        return ip.is_loopback or address in self.addresses

    def describe(self) -> str:
        """One line for the log: where the graph listens and whom it looks for."""
        if self.loopback_only:
            where = f'loopback only ({LOOPBACK})'
        else:
            links = ', '.join(f'{name} ({addr})' for name, addr in self.interfaces)
            where = f'loopback ({LOOPBACK}) and {links} only'
        peers = ', '.join(self.peers) if self.peers else 'none'
        shm = '' if self.shm else '; no shared memory'
        return f'DDS listens on {where}; static peers: {peers}; no multicast{shm}'


def interface_addresses() -> dict[str, str]:
    """{interface name: its IPv4 address} for the interfaces of this network namespace."""
    out = {}
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        for _, name in socket.if_nameindex():
            request = struct.pack('256s', name.encode()[:15])
            try:
                reply = fcntl.ioctl(sock.fileno(), _SIOCGIFADDR, request)
            except OSError:  # no IPv4 address
                continue
            out[name] = socket.inet_ntoa(reply[20:24])
    return out


def _items(text: str) -> list[str]:
    return [item.strip() for item in text.replace(',', ';').split(';') if item.strip()]


def scope_from_env(env: Mapping[str, str], addresses: Mapping[str, str] | None = None) -> DdsScope:
    """The scope that ``env`` asks for; DdsScopeError names a bad interface or peer.

    ``addresses``: the interfaces of this host (default: :func:`interface_addresses`).
    """
    names = _items(env.get(INTERFACES_ENV, ''))
    if names and addresses is None:
        addresses = interface_addresses()
    interfaces = []
    for name in names:
        by_address = {addr: iface for iface, addr in (addresses or {}).items()}
        if name in (addresses or {}):
            pair = (name, addresses[name])
        elif name in by_address:
            pair = (by_address[name], name)
        else:
            known = ', '.join(f'{k} ({v})' for k, v in sorted((addresses or {}).items()))
            raise DdsScopeError(
                f'{INTERFACES_ENV}={env[INTERFACES_ENV]!r}: no interface {name!r} with an IPv4 '
                f'address on this host (interfaces: {known or "none"}); name the link to the '
                'other host, or unset it for loopback only'
            )
        if ipaddress.ip_address(pair[1]).is_loopback:
            continue  # loopback is always in
        if pair not in interfaces:
            interfaces.append(pair)
    peers = []
    for peer in _items(env.get(PEERS_ENV, '')):
        try:
            address = socket.gethostbyname(peer)
        except OSError:
            raise DdsScopeError(
                f'{PEERS_ENV}: peer {peer!r} does not resolve to an IPv4 address; give the '
                "other host's address"
            ) from None
        if address not in peers:
            peers.append(address)
    shm = env.get(SHM_ENV, '1') != '0'
    return DdsScope(tuple(interfaces), tuple(peers), shm)


def render_profile(scope: DdsScope) -> str:
    """``fastdds.xml`` for ``scope``: its interfaces in the allowlist, its peers as initial
    peers, the shared-memory transport dropped when ``scope.shm`` is False."""
    ET.register_namespace('', NS)
    root = ET.parse(DDS_PROFILE).getroot()
    q = f'{{{NS}}}'
    for descriptor in root.iter(f'{q}transport_descriptor'):
        allowlist = descriptor.find(f'{q}interfaces/{q}allowlist')
        if allowlist is None:
            continue
        for _, address in scope.interfaces:
            ET.SubElement(allowlist, f'{q}interface', name=address)
    builtin = root.find(f'{q}participant/{q}rtps/{q}builtin')
    peers = builtin.find(f'{q}initialPeersList')
    for address in scope.peers:
        locator = ET.SubElement(peers, f'{q}locator')
        ET.SubElement(ET.SubElement(locator, f'{q}udpv4'), f'{q}address').text = address
    if not scope.shm:
        transports = root.find(f'{q}participant/{q}rtps/{q}userTransports')
        for item in list(transports):
            if item.text == 'glory_shm':
                transports.remove(item)
    text = ET.tostring(root, encoding='unicode')
    return (
        '<?xml version="1.0" encoding="UTF-8" ?>\n'
        f'<!-- generated by glory_common.dds from {DDS_PROFILE.name}: {scope.describe()} -->\n'
        f'{text}\n'
    )


def rendered_dir() -> Path:
    """Where rendered profiles are written: a directory of this user's under the temp dir."""
    return Path(tempfile.gettempdir()) / f'glory-dds-{os.getuid()}'


def _write_rendered(scope: DdsScope) -> Path:
    text = render_profile(scope)
    folder = rendered_dir()
    folder.mkdir(mode=0o700, exist_ok=True)
    if folder.stat().st_uid != os.getuid():
        raise DdsScopeError(f'{folder} belongs to another user; remove it or set TMPDIR')
    path = folder / f'fastdds-{hashlib.sha256(text.encode()).hexdigest()[:16]}.xml'
    if not path.is_file() or path.read_text() != text:
        tmp = path.with_suffix(f'.{os.getpid()}.tmp')
        tmp.write_text(text)
        os.replace(tmp, path)
    return path


def is_glory_profile(path: str | None) -> bool:
    """True for ``fastdds.xml`` and the copies :func:`render_profile` wrote."""
    if not path:
        return False
    p = Path(path)
    return p == DDS_PROFILE or p.parent == rendered_dir()


def apply_dds_profile(env: MutableMapping[str, str] | None = None) -> str | None:
    """Point Fast DDS at the Glory profile for the scope ``env`` asks for (see the module doc).

    Must run before the process creates its first DDS participant (``rclpy.init``); children
    started with ``env`` (default: this process's environment) inherit it, and apply it again
    for their own scope. Returns the profile in effect (None when disabled and none chosen).
    Raises DdsScopeError for an interface or peer that is not there.
    """
    env = os.environ if env is None else env
    if env.get(DISABLE_ENV, '1') == '0':
        if is_glory_profile(env.get(ENV)):
            del env[ENV]  # inherited from a Glory parent: this one runs Fast DDS's defaults
        return env.get(ENV)
    if env.get(ENV) and not is_glory_profile(env[ENV]):
        return env[ENV]  # the user's own profile
    scope = scope_from_env(env)
    default = scope == DdsScope() and DDS_PROFILE.is_file()
    env[ENV] = str(DDS_PROFILE) if default else str(_write_rendered(scope))
    if env.get(RANGE_ENV, '').upper() != 'OFF':
        env[RANGE_ENV] = RANGE_WITH_PROFILE
    env.pop(LOCALHOST_ONLY_ENV, None)
    return env[ENV]


def dds_scope(env: Mapping[str, str] | None = None) -> DdsScope | None:
    """The scope a process started with ``env`` listens in; None when it runs another
    profile (the user's, or Fast DDS's defaults with ``GLORY_DDS_PROFILE=0``)."""
    env = os.environ if env is None else env
    if env.get(DISABLE_ENV, '1') == '0' or (env.get(ENV) and not is_glory_profile(env[ENV])):
        return None
    return scope_from_env(env)
