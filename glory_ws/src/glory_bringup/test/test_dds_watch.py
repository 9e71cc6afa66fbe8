"""What the runner says about DDS (dds_watch), the two-host link (host_split), the enclaves."""

from __future__ import annotations

from pathlib import Path
import signal
import subprocess
import sys

from glory_bringup.command_lines import Command
from glory_bringup.dds_watch import ListenWatch, NodeScope, graph_scope_line, node_scope
from glory_bringup.enclaves import OVERRIDE_ENV, enclave_names, missing_files, with_enclaves
from glory_bringup.host_split import HostLink, link_env, parse_link
from glory_bringup.profiles import ProfileError, load_profiles
from glory_common.dds import DdsScope
from glory_common.listening import BoundSocket
from glory_testing import wait_for
import pytest
import yaml

BRINGUP = Path(__file__).parents[1] / 'scripts' / 'bringup.py'
LINK = DdsScope((('g1-base', '10.231.1.1'),), ('10.231.1.2',))


def test_a_socket_beyond_the_scope_is_warned_about_once():
    table = {
        1: [BoundSocket('127.0.0.1', 8910, 1), BoundSocket('0.0.0.0', 40001, 2)],
        2: [BoundSocket('10.231.1.1', 8912, 3), BoundSocket('127.0.0.1', 8913, 4)],
        3: [BoundSocket('192.0.2.9', 8914, 5)],
    }
    told = []
    scopes = {'tracker': NodeScope(DdsScope()), 'planner': NodeScope(LINK)}
    scopes['rogue'] = NodeScope(None, '/home/me/own.xml')
    watch = ListenWatch(scopes, told.append, sockets=lambda pids: {p: table[p] for p in pids})
    new = watch.check([('tracker', 1), ('planner', 2), ('rogue', 3)])
    assert len(new) == 2 and told == new
    assert new[0].startswith('warning: tracker (pid 1) listens on 0.0.0.0:40001/udp')
    assert 'loopback only' in new[0]
    assert 'rogue (pid 3) listens on 192.0.2.9:8914/udp' in new[1] and 'own.xml' in new[1]
    assert watch.check([('tracker', 1), ('planner', 2), ('rogue', 3)]) == []  # once


def test_the_log_line_names_the_scope_and_the_odd_node_out():
    assert graph_scope_line({'a': NodeScope(DdsScope()), 'b': NodeScope(DdsScope())}) == (
        DdsScope().describe()
    )
    line = graph_scope_line({'a': NodeScope(DdsScope()), 'b': NodeScope(None, '/x.xml')})
    assert line.startswith('a: DDS listens on loopback only') and 'b: it does not run' in line
    assert node_scope({'GLORY_DDS_PROFILE': '0'}).scope is None


def test_link_of_a_host_profile():
    link = parse_link({'host': 'camera', 'interface': '${link}', 'peers': ['${peer}']}, 'p')
    assert link == HostLink('camera', '${link}', ('${peer}',))
    env = link_env(link, {'link': 'g1-camera', 'peer': '10.231.1.1'}, 'camera-host')
    assert env == {'GLORY_DDS_INTERFACES': 'g1-camera', 'ROS_STATIC_PEERS': '10.231.1.1'}
    with pytest.raises(ProfileError, match='--set link=INTERFACE'):
        link_env(link, {'link': '', 'peer': ''}, 'camera-host')
    for bad in ({'interface': 'x'}, {'interface': '', 'peers': ['a']}, {'peers': ['a'], 'x': 1}):
        with pytest.raises(ProfileError, match='link'):
            parse_link(bad, 'p')
    assert link_env(None, {}, 'sim') == {}


def test_every_node_has_an_enclave_when_security_is_on(tmp_path: Path):
    commands = [Command('planner', ('py', 'p.py'), {}, 'fail'), Command('x', ('py',), {}, 'fail')]
    commands.append(Command('own', ('py',), {OVERRIDE_ENV: '/mine'}, 'fail'))
    assert with_enclaves(commands, {}) == commands
    secured = with_enclaves(commands, {'ROS_SECURITY_ENABLE': 'true'})
    assert [c.env[OVERRIDE_ENV] for c in secured] == ['/glory/planner', '/glory/x', '/mine']
    names = enclave_names(load_profiles().values())
    assert {'/glory/sim', '/glory/radio_bridge', '/glory/tools'} <= set(names)
    assert missing_files(tmp_path, ['/glory/sim'])[0] == '/glory/sim/identity_ca.cert.pem'


@pytest.mark.slow
def test_bringup_warns_about_a_node_that_listens_beyond_the_graph(tmp_path: Path, ros_env):
    """Two markers nodes; one runs Fast DDS's defaults (GLORY_DDS_PROFILE=0 in its env): the
    runner says the graph listens on loopback only and names the other one, with 0.0.0.0."""
    profiles = tmp_path / 'profiles.yaml'
    node = {'package': 'glory_bringup', 'script': 'markers_node.py'}
    profiles.write_text(
        yaml.safe_dump(
            {
                'profiles': {
                    'two': {
                        'nodes': [
                            {'name': 'good', **node},
                            {'name': 'rogue', **node, 'env': {'GLORY_DDS_PROFILE': '0'}},
                        ]
                    }
                }
            }
        )
    )
    log = tmp_path / 'bringup.log'
    with open(log, 'wb') as out:
        proc = subprocess.Popen(
            [sys.executable, str(BRINGUP), 'two', '--profiles', str(profiles)],
            env=ros_env,
            stdout=out,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
    try:
        wait_for(lambda: 'warning: rogue' in log.read_text() or proc.poll() is not None, 60)
        text = log.read_text()
        assert 'good: DDS listens on loopback only (127.0.0.1)' in text, text
        assert 'rogue: it does not run the graph' in text, text
        warning = next(ln for ln in text.splitlines() if 'warning: rogue' in ln)
        assert 'listens on 0.0.0.0:' in warning, warning
        assert 'warning: good' not in text
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(30)
    assert proc.returncode == 0, log.read_text()
