"""Which UDP sockets a process has bound, read from /proc (what ``ss -lunp`` shows). No rclpy.

Used by the graph runner to warn when a process of the graph listens beyond the interfaces of
its DDS scope (glory_common.dds), and by the tests that prove it does not. Linux only: the
sockets of the process's network namespace are in ``/proc/<pid>/net/udp`` and ``udp6``, and a
socket belongs to a process when one of its ``/proc/<pid>/fd`` links names its inode.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
import ipaddress
import os
from pathlib import Path
import socket
import struct

PROC = Path('/proc')


@dataclass(frozen=True, order=True)
class BoundSocket:
    """A bound UDP socket: its local address and port, and the inode that names it."""

    address: str
    port: int
    inode: int

    def __str__(self) -> str:
        host = f'[{self.address}]' if ':' in self.address else self.address
        return f'{host}:{self.port}/udp'


def _address(hex_addr: str) -> str:
    raw = bytes.fromhex(hex_addr)
    if len(raw) == 4:
        return socket.inet_ntop(socket.AF_INET, struct.pack('<I', int(hex_addr, 16)))
    # IPv6: four 32-bit words, each in host (little-endian) order
    words = struct.unpack('>4I', raw)
    return socket.inet_ntop(socket.AF_INET6, struct.pack('<4I', *words))


def parse_proc_net_udp(text: str) -> list[BoundSocket]:
    """The sockets of a ``/proc/net/udp`` or ``udp6`` table (header line first)."""
    out = []
    for line in text.splitlines()[1:]:
        fields = line.split()
        if len(fields) < 10:
            continue
        hex_addr, hex_port = fields[1].split(':')
        out.append(BoundSocket(_address(hex_addr), int(hex_port, 16), int(fields[9])))
    return out


def socket_inodes(pid: int, proc: Path = PROC) -> set[int]:
    """Inodes of the sockets process ``pid`` holds open (empty when it is gone)."""
    inodes = set()
    try:
        entries = os.listdir(proc / str(pid) / 'fd')
    except OSError:
        return inodes
    for entry in entries:
        try:
            target = os.readlink(proc / str(pid) / 'fd' / entry)
        except OSError:
            continue
        if target.startswith('socket:['):
            inodes.add(int(target[8:-1]))
    return inodes


def descendants(pid: int, proc: Path = PROC) -> list[int]:
    """``pid`` and every process below it (from ``/proc/<pid>/task/*/children``)."""
    out, todo = [], [pid]
    while todo:
        current = todo.pop()
        out.append(current)
        try:
            tasks = os.listdir(proc / str(current) / 'task')
        except OSError:
            continue
        for task in tasks:
            try:
                text = (proc / str(current) / 'task' / task / 'children').read_text()
            except OSError:
                continue
            todo.extend(int(c) for c in text.split() if int(c) not in out)
    return out


def _tables(pid: int, proc: Path, cache: dict[int, list[BoundSocket]]) -> list[BoundSocket]:
    """The UDP sockets of ``pid``'s network namespace (read once per namespace)."""
    try:
        netns = os.stat(proc / str(pid) / 'ns' / 'net').st_ino
    except OSError:
        netns = -pid
    if netns not in cache:
        rows: list[BoundSocket] = []
        for table in ('udp', 'udp6'):
            try:
                rows += parse_proc_net_udp((proc / str(pid) / 'net' / table).read_text())
            except OSError:
                continue
        cache[netns] = rows
    return cache[netns]


def udp_sockets_of(pids: Iterable[int], proc: Path = PROC) -> dict[int, list[BoundSocket]]:
    """For each of ``pids``: every UDP socket it or one of its children has bound."""
    cache: dict[int, list[BoundSocket]] = {}
    out = {}
    for pid in pids:
        found: set[BoundSocket] = set()
        for member in descendants(pid, proc):
            inodes = socket_inodes(member, proc)
            if inodes:
                found.update(s for s in _tables(member, proc, cache) if s.inode in inodes)
        out[pid] = sorted(found)
    return out


def udp_sockets(pid: int, proc: Path = PROC) -> list[BoundSocket]:
    """Every UDP socket that process ``pid`` or one of its children has bound."""
    return udp_sockets_of([pid], proc)[pid]


def beyond(sockets: Iterable[BoundSocket], allowed: Callable[[str], bool]) -> list[BoundSocket]:
    """The sockets whose local address ``allowed`` refuses (0.0.0.0 and :: are refused by
    any scope that does not name them: they listen on every interface)."""
    out = []
    for sock in sockets:
        try:
            unspecified = ipaddress.ip_address(sock.address).is_unspecified
        except ValueError:
            unspecified = False
        if unspecified or not allowed(sock.address):
            out.append(sock)
    return out
