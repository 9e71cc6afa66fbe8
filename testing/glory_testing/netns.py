"""Hosts on one machine: network namespaces on one link, each with its own /dev/shm (root only).

A :class:`NetLab` makes one network namespace per host (``glory-<N>-<host>``), joins them by a
veth pair (two hosts) or through a bridge in a switch namespace (three or more), gives each
host ``10.231.<N>.<i>/24`` on its interface ``g<N>-<host>`` and brings loopback up. No route
leaves a namespace, so traffic only ever goes between the lab's own addresses. Each host also
has a mount namespace of its own with a fresh tmpfs on ``/dev/shm`` (held by a sleeping
process), so that no shared-memory transport crosses the "network": two namespaces of one
machine would otherwise share ``/dev/shm`` and Fast DDS would carry traffic across a cut link.
Processes run in a host with ``lab.popen(host, argv)`` (``nsenter`` into both namespaces).
``N`` is an exclusive lease (a file lock, as the test domains), so labs of tests running at the
same time never collide; :meth:`NetLab.close` ends every process it started and removes the
namespaces (their veths go with them). Needs root, ``ip`` (iproute2) and ``unshare``/``nsenter``
(util-linux); :func:`unavailable` says what is missing, for a skip.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
import contextlib
from dataclasses import dataclass
import json
import os
from pathlib import Path
import shutil
import signal
import subprocess
import sys
import threading
import time
from typing import IO, Any

from .lease import FileLease

LEASE_DIR = Path(os.environ.get('GLORY_NETLAB_LOCK_DIR', '/tmp/glory_netlab_leases'))
LAB_RANGE = range(1, 255)  # the third octet of 10.231.N.0/24
SHM_SIZE = '512m'
NODES = Path(__file__).resolve().parents[1] / 'nodes'
PROBE = NODES / 'graph_probe.py'  # the test's eyes in a host (JSON lines)
INTRUDER = NODES / 'dds_intruder.py'  # a stranger's participant (stock rclpy)
# What a process of a host inherits from the test process only by accident: the test process
# applied the Glory profile to itself (glory_testing), a host's processes apply their own.
_OWN_DDS = (
    'FASTRTPS_DEFAULT_PROFILES_FILE',
    'GLORY_DDS_PROFILE',
    'GLORY_DDS_INTERFACES',
    'GLORY_DDS_SHM',
    'ROS_STATIC_PEERS',
    'ROS_LOCALHOST_ONLY',
)


def host_env(domain_id: int, home: Path, **extra: str) -> dict[str, str]:
    """The environment a user's shell on a host would give a Glory command: the test's
    environment without its DDS profile, ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` (as the
    README and the tests run the graph), the lab's domain, its own HOME; ``extra`` on top."""
    env = {k: v for k, v in os.environ.items() if k not in _OWN_DDS}
    env.update(
        ROS_DOMAIN_ID=str(domain_id),
        ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
        PYTHONUNBUFFERED='1',
        RCUTILS_COLORIZED_OUTPUT='0',
        HOME=str(home),
    )
    env.update(extra)
    return env


def unavailable() -> str | None:
    """Why a NetLab cannot be made on this machine (a skip reason), or None."""
    if os.geteuid() != 0:
        return 'needs root (network namespaces): run the tests as root, as CI does'
    for tool, package in (
        ('ip', 'iproute2'),
        ('unshare', 'util-linux'),
        ('nsenter', 'util-linux'),
    ):
        if shutil.which(tool) is None:
            return f'needs `{tool}`: apt-get install {package}'
    res = subprocess.run(['ip', 'netns', 'list'], capture_output=True, text=True)
    if res.returncode != 0:
        return f'`ip netns` does not work here: {res.stderr.strip()}'
    return None


def _ip(*args: str) -> None:
    res = subprocess.run(['ip', *args], capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(f'ip {" ".join(args)}: {res.stderr.strip()}')


@dataclass(frozen=True)
class LabHost:
    """One host of a lab: its namespace, interface on the link and address."""

    name: str
    netns: str
    iface: str
    address: str


class NetLab:
    """Hosts ``names`` on one link (see the module doc); a context manager."""

    def __init__(self, names: Sequence[str]) -> None:
        if len(names) < 2 or len(set(names)) != len(names):
            raise ValueError(f'a lab needs two or more distinct host names, got {names}')
        self._lease = FileLease(LEASE_DIR, LAB_RANGE, 'network lab number')
        n = self._lease.number
        self.subnet = f'10.231.{n}.0/24'
        self.hosts = {
            name: LabHost(name, f'glory-{n}-{name}', f'g{n}-{name}'[:15], f'10.231.{n}.{i + 1}')
            for i, name in enumerate(names)
        }
        self.switch = f'glory-{n}-sw' if len(names) > 2 else None
        self._holders: dict[str, subprocess.Popen] = {}
        self._procs: list[subprocess.Popen] = []
        try:
            self._remove_namespaces()  # leftovers of a run that died holding this number
            self._build()
        except BaseException:
            self.close()
            raise

    def _build(self) -> None:
        n = self._lease.number
        for host in self.hosts.values():
            _ip('netns', 'add', host.netns)
            _ip('-n', host.netns, 'link', 'set', 'lo', 'up')
        hosts = list(self.hosts.values())
        if self.switch is None:
            a, b = hosts
            veth = ['type', 'veth', 'peer', 'name', b.iface, 'netns', b.netns]
            _ip('link', 'add', a.iface, 'netns', a.netns, *veth)
        else:
            _ip('netns', 'add', self.switch)
            bridge = f'gbr{n}'
            _ip('-n', self.switch, 'link', 'add', bridge, 'type', 'bridge')
            _ip('-n', self.switch, 'link', 'set', bridge, 'up')
            for host in hosts:
                port = f's{n}-{host.name}'[:15]
                veth = ['type', 'veth', 'peer', 'name', port, 'netns', self.switch]
                _ip('link', 'add', host.iface, 'netns', host.netns, *veth)
                _ip('-n', self.switch, 'link', 'set', port, 'master', bridge, 'up')
        for host in hosts:
            _ip('-n', host.netns, 'addr', 'add', f'{host.address}/24', 'dev', host.iface)
            _ip('-n', host.netns, 'link', 'set', host.iface, 'up')
            self._holders[host.name] = self._start_holder(host)

    def _start_holder(self, host: LabHost) -> subprocess.Popen:
        """A process that holds the host's mount namespace, with a fresh tmpfs on /dev/shm."""
        script = (
            f'mount -t tmpfs -o size={SHM_SIZE},mode=1777 glory-shm /dev/shm '
            '&& echo ready && exec sleep infinity'
        )
        enter = ['ip', 'netns', 'exec', host.netns, 'unshare', '--mount']
        holder = subprocess.Popen(
            [*enter, '--propagation', 'private', '--', 'sh', '-c', script],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            start_new_session=True,
        )
        line = holder.stdout.readline().strip()
        if line != 'ready':
            holder.kill()
            raise RuntimeError(f'host {host.name}: no mount namespace: {holder.stderr.read()}')
        return holder

    def __enter__(self) -> NetLab:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def host(self, name: str) -> LabHost:
        return self.hosts[name]

    def enter_argv(self, host: str, argv: Sequence[str]) -> list[str]:
        """``argv`` run inside ``host``'s network and mount namespaces."""
        holder = self._holders[host]
        return ['nsenter', '-t', str(holder.pid), '-n', '-m', '--', *argv]

    def popen(self, host: str, argv: Sequence[str], **kwargs: Any) -> subprocess.Popen:
        """Start ``argv`` in ``host`` (its own session; ended at :meth:`close`)."""
        kwargs.setdefault('stdin', subprocess.DEVNULL)
        kwargs.setdefault('start_new_session', True)
        proc = subprocess.Popen(self.enter_argv(host, argv), **kwargs)
        self._procs.append(proc)
        return proc

    def run(
        self, host: str, argv: Sequence[str], env: Mapping[str, str] | None = None, **kw: Any
    ) -> subprocess.CompletedProcess:
        """Run ``argv`` in ``host`` to its end (text output captured)."""
        kw.setdefault('timeout', 60)
        return subprocess.run(
            self.enter_argv(host, argv), capture_output=True, text=True, env=env, **kw
        )

    def listening_udp(self, host: str) -> list[tuple[str, str]]:
        """``ss -Hlunp`` in ``host``: (local address:port, process) of every UDP socket."""
        out = self.run(host, ['ss', '-H', '-l', '-u', '-n', '-p']).stdout
        rows = []
        for line in out.splitlines():
            fields = line.split()
            if len(fields) >= 5:
                rows.append((fields[3], ' '.join(fields[5:])))
        return rows

    def cut(self, host: str) -> None:
        """Take ``host``'s interface on the link down (``ip link set ... down``)."""
        h = self.hosts[host]
        _ip('-n', h.netns, 'link', 'set', h.iface, 'down')

    def restore(self, host: str) -> None:
        """Bring ``host``'s interface on the link up again."""
        h = self.hosts[host]
        _ip('-n', h.netns, 'link', 'set', h.iface, 'up')

    def stop(self, proc: subprocess.Popen, timeout: float = 10.0) -> int | None:
        """SIGINT, wait ``timeout`` s, then SIGKILL the process's group; its exit code."""
        if proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGINT)
            with contextlib.suppress(subprocess.TimeoutExpired):
                proc.wait(timeout)
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(proc.pid, signal.SIGKILL)
        with contextlib.suppress(subprocess.TimeoutExpired):
            proc.wait(5.0)
        return proc.returncode

    def _remove_namespaces(self) -> None:
        names = [h.netns for h in self.hosts.values()]
        if self.switch:
            names.append(self.switch)
        existing = subprocess.run(['ip', 'netns', 'list'], capture_output=True, text=True).stdout
        present = {line.split()[0] for line in existing.splitlines() if line.strip()}
        for name in names:
            if name in present:
                subprocess.run(['ip', 'netns', 'del', name], capture_output=True)

    def close(self) -> None:
        """End every process started here, remove the namespaces, release the lab number."""
        for proc in reversed(self._procs):
            self.stop(proc, 3.0)
        self._procs.clear()
        for holder in self._holders.values():
            with contextlib.suppress(ProcessLookupError):
                os.killpg(holder.pid, signal.SIGKILL)
            with contextlib.suppress(subprocess.TimeoutExpired):
                holder.wait(5.0)
        self._holders.clear()
        with contextlib.suppress(Exception):
            self._remove_namespaces()
        self._lease.release()


class JsonLines:
    """A process's stdout read as JSON lines in a thread (e.g. :data:`PROBE`'s records)."""

    def __init__(self, stream: IO[bytes] | IO[str]) -> None:
        self._lock = threading.Lock()
        self._records: list[dict[str, Any]] = []
        self.other: list[str] = []  # lines that are not JSON (warnings, tracebacks)
        self._thread = threading.Thread(target=self._read, args=(stream,), daemon=True)
        self._thread.start()

    def _read(self, stream: IO[bytes] | IO[str]) -> None:
        for raw in iter(stream.readline, b'' if 'b' in getattr(stream, 'mode', 'rb') else ''):
            line = raw.decode(errors='replace') if isinstance(raw, bytes) else raw
            try:
                record = json.loads(line)
            except ValueError:
                self.other.append(line.rstrip())
                continue
            record['wall'] = time.monotonic()
            with self._lock:
                self._records.append(record)

    def records(self, kind: str | None = None, since: float = 0.0) -> list[dict[str, Any]]:
        """The records so far (of ``kind``; received at monotonic time ``since`` or later)."""
        with self._lock:
            return [
                r
                for r in self._records
                if (kind is None or r.get('k') == kind) and r['wall'] >= since
            ]

    def last(self, kind: str) -> dict[str, Any] | None:
        found = self.records(kind)
        return found[-1] if found else None

    def wait(self, predicate: Callable[[], Any], timeout: float, what: str) -> Any:
        """Poll ``predicate`` until it is truthy; TimeoutError naming ``what`` otherwise."""
        deadline = time.monotonic() + timeout
        while True:
            value = predicate()
            if value:
                return value
            if time.monotonic() > deadline:
                tail = '\n'.join(self.other[-20:])
                raise TimeoutError(f'{what}: not within {timeout} s\n{tail}')
            time.sleep(0.05)


def python_argv(script: Path | str, *args: str) -> list[str]:
    """``script`` run by this interpreter (the venv's: its ROS wheels and Glory packages)."""
    return [sys.executable, str(script), *args]
