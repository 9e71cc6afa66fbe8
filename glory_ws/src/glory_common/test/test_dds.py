"""The Fast DDS profile every Glory process applies (glory_common/dds.py, fastdds.xml)."""

import os
from pathlib import Path
import subprocess
import sys
import xml.etree.ElementTree as ET

from glory_common.dds import DDS_PROFILE, DISABLE_ENV, ENV, apply_dds_profile
import pytest

NS = '{http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles}'


def test_the_profile_sets_what_its_comment_says():
    root = ET.parse(DDS_PROFILE).getroot()
    shm = [t for t in root.iter(f'{NS}transport_descriptor') if t.findtext(f'{NS}type') == 'SHM']
    assert int(shm[0].findtext(f'{NS}segment_size')) == 8 * 1024 * 1024
    disc = root.find(f'{NS}participant/{NS}rtps/{NS}builtin/{NS}discovery_config')
    assert disc.findtext(f'{NS}leaseAnnouncement/{NS}nanosec') == '250000000'
    beat = root.find(f'{NS}data_writer/{NS}times/{NS}heartbeatPeriod')
    assert (beat.findtext(f'{NS}sec'), beat.findtext(f'{NS}nanosec')) == ('0', '100000000')


def test_applied_only_when_nobody_chose_one():
    env = {}
    assert apply_dds_profile(env) == str(DDS_PROFILE) == env[ENV]
    env = {ENV: '/users/own.xml'}
    assert apply_dds_profile(env) == '/users/own.xml'
    env = {DISABLE_ENV: '0'}
    assert apply_dds_profile(env) is None and ENV not in env


@pytest.mark.slow
def test_a_node_started_alone_runs_with_it(tmp_path: Path):
    # run_node applies it before rclpy.init: the environment a node's participant is built in
    code = (
        'import os, sys\n'
        'import glory_common.node as n\n'
        'n.handle_help = lambda *a: None\n'
        'class Boom(Exception): pass\n'
        'def make():\n'
        f'    print(os.environ.get({ENV!r}), flush=True); raise Boom("stop")\n'
        'sys.exit(n.run_node(make, "probe", [], [], errors=(Boom,)))\n'
    )
    env = {k: v for k, v in os.environ.items() if k not in (ENV, DISABLE_ENV)}
    env['HOME'] = str(tmp_path)
    res = subprocess.run(
        [sys.executable, '-c', code], env=env, capture_output=True, text=True, timeout=60
    )
    assert res.returncode == 2, res.stderr
    assert res.stdout.strip() == str(DDS_PROFILE)
