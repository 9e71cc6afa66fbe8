"""The hosts-on-one-machine helper (glory_testing.netns): link, own /dev/shm, cut, cleanup."""

from __future__ import annotations

import subprocess
import sys

from glory_testing.netns import NetLab, unavailable
import pytest

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(unavailable() is not None, reason=str(unavailable())),
]

ECHO = (
    'import socket, sys\n'
    's = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)\n'
    's.bind((sys.argv[1], 47999)); print("bound", flush=True)\n'
    'data, peer = s.recvfrom(100); s.sendto(data.upper(), peer)\n'
)
ASK = (
    'import socket, sys\n'
    's = socket.socket(socket.AF_INET, socket.SOCK_DGRAM); s.settimeout(float(sys.argv[2]))\n'
    's.sendto(b"ping", (sys.argv[1], 47999))\n'
    'try: print(s.recvfrom(100)[0].decode())\n'
    'except OSError as e: print(type(e).__name__)\n'
)


def _namespaces() -> set[str]:
    out = subprocess.run(['ip', 'netns', 'list'], capture_output=True, text=True).stdout
    return {line.split()[0] for line in out.splitlines() if line.strip()}


def _ask(lab: NetLab, host: str, address: str, timeout: float = 2.0) -> str:
    return lab.run(host, [sys.executable, '-c', ASK, address, str(timeout)]).stdout.strip()


@pytest.mark.parametrize('names', [('a', 'b'), ('a', 'b', 'c')])
def test_hosts_talk_over_their_link_only_and_keep_their_own_shm(names):
    with NetLab(names) as lab:
        made = {h.netns for h in lab.hosts.values()}
        assert made <= _namespaces()
        a, b = lab.host('a'), lab.host('b')
        echo = lab.popen('b', [sys.executable, '-c', ECHO, b.address], stdout=subprocess.PIPE)
        assert echo.stdout.readline().strip() == b'bound'
        assert _ask(lab, 'a', b.address) == 'PING'
        # nothing leaves the lab: no route to anywhere else from a host
        route = lab.run('a', ['ip', 'route', 'get', '192.0.2.1'])
        assert route.returncode != 0 and 'unreachable' in route.stderr
        # /dev/shm of a host is its own: a file made in a is not in b nor on the machine
        lab.run('a', ['sh', '-c', 'echo x > /dev/shm/glory-netlab-probe'])
        assert lab.run('a', ['cat', '/dev/shm/glory-netlab-probe']).stdout == 'x\n'
        assert lab.run('b', ['ls', '/dev/shm']).stdout == ''
        assert not subprocess.run(['test', '-e', '/dev/shm/glory-netlab-probe']).returncode == 0
        # a cut link carries nothing; restored, it does again
        echo = lab.popen('b', [sys.executable, '-c', ECHO, b.address], stdout=subprocess.PIPE)
        assert echo.stdout.readline().strip() == b'bound'
        lab.cut('a')
        assert _ask(lab, 'a', b.address, 0.5) != 'PING'
        lab.restore('a')
        assert _ask(lab, 'a', b.address) == 'PING'
        assert a.address != b.address and a.address.startswith('10.231.')
    assert not made & _namespaces()
