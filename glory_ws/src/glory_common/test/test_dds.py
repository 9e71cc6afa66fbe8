"""The Fast DDS profile every Glory process applies (glory_common/dds.py, fastdds.xml)."""

import os
from pathlib import Path
import subprocess
import sys
import time
import xml.etree.ElementTree as ET

from glory_common.dds import (
    DDS_PROFILE,
    DISABLE_ENV,
    ENV,
    INTERFACES_ENV,
    LOCALHOST_ONLY_ENV,
    PEERS_ENV,
    RANGE_ENV,
    SHM_ENV,
    DdsScope,
    DdsScopeError,
    apply_dds_profile,
    dds_scope,
    interface_addresses,
    is_glory_profile,
    render_profile,
    scope_from_env,
)
from glory_common.listening import BoundSocket, beyond, parse_proc_net_udp, udp_sockets
import pytest

NS = '{http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles}'
HOST = {'lo': '127.0.0.1', 'eth0': '192.0.2.7', 'glory-link': '10.231.5.1'}


def _allowlist(root: ET.Element) -> list[str]:
    return [i.get('name') for i in root.iter(f'{NS}interface')]


def _peers(root: ET.Element) -> list[str]:
    peers = root.find(f'{NS}participant/{NS}rtps/{NS}builtin/{NS}initialPeersList')
    return [a.text for a in peers.iter(f'{NS}address')]


def test_the_profile_sets_what_its_comment_says():
    root = ET.parse(DDS_PROFILE).getroot()
    shm = [t for t in root.iter(f'{NS}transport_descriptor') if t.findtext(f'{NS}type') == 'SHM']
    assert int(shm[0].findtext(f'{NS}segment_size')) == 8 * 1024 * 1024
    builtin = root.find(f'{NS}participant/{NS}rtps/{NS}builtin')
    disc = builtin.find(f'{NS}discovery_config')
    assert disc.findtext(f'{NS}leaseAnnouncement/{NS}nanosec') == '250000000'
    beat = root.find(f'{NS}data_writer/{NS}times/{NS}heartbeatPeriod')
    assert (beat.findtext(f'{NS}sec'), beat.findtext(f'{NS}nanosec')) == ('0', '100000000')
    # loopback only: the allowlist, unicast discovery to 127.0.0.1, no multicast locator
    assert _allowlist(root) == ['127.0.0.1']
    assert _peers(root) == ['127.0.0.1']
    assert builtin.find(f'{NS}metatrafficUnicastLocatorList/{NS}locator') is not None
    assert builtin.find(f'{NS}metatrafficMulticastLocatorList') is None
    udp = [t for t in root.iter(f'{NS}transport_descriptor') if t.findtext(f'{NS}type') == 'UDPv4']
    assert int(udp[0].findtext(f'{NS}maxInitialPeersRange')) == 32


def test_applied_only_when_nobody_chose_one():
    env = {}
    assert apply_dds_profile(env) == str(DDS_PROFILE) == env[ENV]
    env = {ENV: '/users/own.xml', RANGE_ENV: 'LOCALHOST'}
    assert apply_dds_profile(env) == '/users/own.xml'
    assert env[RANGE_ENV] == 'LOCALHOST'  # the user's profile, the user's discovery
    env = {DISABLE_ENV: '0'}
    assert apply_dds_profile(env) is None and ENV not in env
    env = {DISABLE_ENV: '0', ENV: str(DDS_PROFILE)}  # a child of a Glory process
    assert apply_dds_profile(env) is None and ENV not in env


def test_the_range_is_handed_to_the_profile():
    # LOCALHOST would make rmw_fastrtps add a transport that binds every interface
    env = {RANGE_ENV: 'LOCALHOST', LOCALHOST_ONLY_ENV: '1'}
    apply_dds_profile(env)
    assert env[RANGE_ENV] == 'SYSTEM_DEFAULT' and LOCALHOST_ONLY_ENV not in env
    env = {RANGE_ENV: 'OFF'}
    apply_dds_profile(env)
    assert env[RANGE_ENV] == 'OFF'
    # applied again in a child (its environment names the Glory profile): the same
    env = {ENV: str(DDS_PROFILE), RANGE_ENV: 'LOCALHOST'}
    assert apply_dds_profile(env) == str(DDS_PROFILE) and env[RANGE_ENV] == 'SYSTEM_DEFAULT'


def test_scope_names_interfaces_by_name_or_address_and_drops_loopback():
    env = {INTERFACES_ENV: 'glory-link; lo', PEERS_ENV: '10.231.5.2;10.231.5.2'}
    scope = scope_from_env(env, HOST)
    assert scope == DdsScope((('glory-link', '10.231.5.1'),), ('10.231.5.2',))
    assert scope_from_env({INTERFACES_ENV: '10.231.5.1'}, HOST) == scope_from_env(
        {INTERFACES_ENV: 'glory-link'}, HOST
    )
    assert scope.addresses == ('127.0.0.1', '10.231.5.1')
    assert scope.allows('10.231.5.1') and scope.allows('127.0.0.53')
    assert not scope.allows('192.0.2.7') and not scope.allows('0.0.0.0')
    assert 'glory-link (10.231.5.1)' in scope.describe() and '10.231.5.2' in scope.describe()
    assert scope_from_env({}, HOST).describe().startswith('DDS listens on loopback only')


def test_a_missing_interface_or_peer_is_one_line_naming_it():
    with pytest.raises(DdsScopeError) as err:
        scope_from_env({INTERFACES_ENV: 'enp9s0'}, HOST)
    text = str(err.value)
    assert "'enp9s0'" in text and 'glory-link (10.231.5.1)' in text and '\n' not in text
    with pytest.raises(DdsScopeError, match='no-such-host.invalid'):
        scope_from_env({PEERS_ENV: 'no-such-host.invalid'}, HOST)


def test_rendered_profile_adds_the_link_and_the_peer():
    scope = DdsScope((('glory-link', '10.231.5.1'),), ('10.231.5.2',), shm=False)
    root = ET.fromstring(render_profile(scope).split('\n', 2)[2])
    assert _allowlist(root) == ['127.0.0.1', '10.231.5.1']
    assert _peers(root) == ['127.0.0.1', '10.231.5.2']
    used = [t.text for t in root.iter(f'{NS}transport_id') if t.text and t.text.strip()]
    assert used.count('glory_shm') == 1  # declared, no longer used by the participant
    # the rest of the file is the same profile
    beat = root.find(f'{NS}data_writer/{NS}times/{NS}heartbeatPeriod/{NS}nanosec')
    assert beat.text == '100000000'


def test_apply_writes_a_rendered_profile_for_another_scope(monkeypatch):
    monkeypatch.setattr('glory_common.dds.interface_addresses', lambda: HOST)
    env = {INTERFACES_ENV: 'glory-link', PEERS_ENV: '10.231.5.2', SHM_ENV: '0'}
    path = apply_dds_profile(env)
    assert path != str(DDS_PROFILE) and is_glory_profile(path)
    assert 'name="10.231.5.1"' in Path(path).read_text()
    assert apply_dds_profile(dict(env)) == path  # the same scope, the same file
    assert dds_scope(env) == scope_from_env(env, HOST)
    assert dds_scope({ENV: '/users/own.xml'}) is None


def test_interface_addresses_of_this_host():
    addresses = interface_addresses()
    assert addresses.get('lo') == '127.0.0.1'


def test_proc_net_udp_is_parsed():
    text = (
        '  sl  local_address rem_address   st tx_queue rx_queue tr tm->when retrnsmt   uid  '
        'timeout inode ref pointer drops\n'
        '  1: 0100007F:22CE 00000000:0000 07 00000000:00000000 00:00000000 00000000     0    '
        '    0 4242 2 0000000000000000 0\n'
        '  2: 00000000:1B58 00000000:0000 07 00000000:00000000 00:00000000 00000000     0    '
        '    0 4243 2 0000000000000000 0\n'
    )
    got = parse_proc_net_udp(text)
    assert got == [BoundSocket('127.0.0.1', 8910, 4242), BoundSocket('0.0.0.0', 7000, 4243)]
    v6 = '  sl  local_address ...\n   0: 00000000000000000000000001000000:1B58 x 07 0 0 0 0 0 99\n'
    assert parse_proc_net_udp(v6) == [BoundSocket('::1', 7000, 99)]
    scope = DdsScope()
    assert beyond(got, scope.allows) == [BoundSocket('0.0.0.0', 7000, 4243)]


@pytest.mark.slow
def test_a_node_binds_loopback_only_whatever_the_range(ros_env: dict[str, str]):
    """A real participant with the profile applied under LOCALHOST: every UDP socket it binds
    is on 127.0.0.1 (without the profile, rmw_fastrtps binds 0.0.0.0: the control)."""
    code = (
        'import sys, time\n'
        'from glory_common.dds import apply_dds_profile\n'
        'if sys.argv[1] == "1": apply_dds_profile()\n'
        'import rclpy\n'
        'rclpy.init(); n = rclpy.create_node("glory_probe")\n'
        'print("up", flush=True); time.sleep(30)\n'
    )
    base = {k: v for k, v in ros_env.items() if k not in (ENV, DISABLE_ENV, INTERFACES_ENV)}
    base[RANGE_ENV] = 'LOCALHOST'
    found = {}
    for applied in ('1', '0'):
        proc = subprocess.Popen(
            [sys.executable, '-c', code, applied], env=base, stdout=subprocess.PIPE, text=True
        )
        try:
            assert proc.stdout.readline().strip() == 'up'
            deadline = time.monotonic() + 10
            while len(udp_sockets(proc.pid)) < 3 and time.monotonic() < deadline:
                time.sleep(0.05)
            time.sleep(0.5)  # the output sockets of the first announcements
            found[applied] = udp_sockets(proc.pid)
        finally:
            proc.kill()
            proc.wait()
    assert found['1'] and not beyond(found['1'], DdsScope().allows), found['1']
    assert beyond(found['0'], DdsScope().allows), found['0']


@pytest.mark.slow
def test_a_node_started_alone_runs_with_it(tmp_path: Path):
    # run_node applies it before rclpy.init: the environment a node's participant is built in
    code = (
        'import os, sys\n'
        'import glory_common.node as n\n'
        'n.handle_help = lambda *a: None\n'
        'class Boom(Exception): pass\n'
        'def make():\n'
        f'    print(os.environ.get({ENV!r}), os.environ.get({RANGE_ENV!r}), flush=True)\n'
        '    raise Boom("stop")\n'
        'sys.exit(n.run_node(make, "probe", [], [], errors=(Boom,)))\n'
    )
    env = {k: v for k, v in os.environ.items() if k not in (ENV, DISABLE_ENV)}
    env.update(HOME=str(tmp_path), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    res = subprocess.run(
        [sys.executable, '-c', code], env=env, capture_output=True, text=True, timeout=60
    )
    assert res.returncode == 2, res.stderr
    assert res.stdout.split() == [str(DDS_PROFILE), 'SYSTEM_DEFAULT']
    # a link that is not there: one line, exit 2, before rclpy starts
    env[INTERFACES_ENV] = 'glory-nolink9'
    res = subprocess.run(
        [sys.executable, '-c', code], env=env, capture_output=True, text=True, timeout=60
    )
    assert res.returncode == 2 and res.stdout == ''
    assert res.stderr.count('\n') == 1 and "'glory-nolink9'" in res.stderr
