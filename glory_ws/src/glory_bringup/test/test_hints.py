"""A node's hint names the way the user started it (issue 27 §3): ``-p port:=N`` for a node
started alone, ``--param viewer.port:=N`` under bringup.py, which names each node it starts in
``GLORY_RUNNER_NODE`` (command_lines.py)."""

from __future__ import annotations

from pathlib import Path
import socket
import subprocess
import sys

from glory_bringup.command_lines import LaunchOptions, build_commands
from glory_bringup.profiles import load_profiles
from glory_common.params import RUNNER_NODE_ENV
import pytest

VIEWER = Path(__file__).parents[1] / 'scripts' / 'viewer_node.py'


def test_the_runner_names_each_node_it_starts():
    profile = load_profiles()['sim']
    commands = build_commands(profile, LaunchOptions())
    assert {c.name for c in commands} >= {'sim', 'tracker', 'planner', 'markers'}
    for c in commands:
        assert c.env[RUNNER_NODE_ENV] == c.name


@pytest.mark.slow
@pytest.mark.parametrize(
    ('runner_node', 'hint'), [(None, '-p port:=N'), ('viewer', '--param viewer.port:=N')]
)
def test_the_viewers_port_hint_is_in_the_syntax_it_was_started_with(ros_env, runner_node, hint):
    with socket.socket() as busy:
        busy.bind(('127.0.0.1', 0))
        busy.listen()
        port = busy.getsockname()[1]
        env = dict(ros_env)
        env.pop(RUNNER_NODE_ENV, None)
        if runner_node:
            env[RUNNER_NODE_ENV] = runner_node
        res = subprocess.run(
            [sys.executable, str(VIEWER), '--ros-args', '-p', f'port:={port}'],
            env=env,
            capture_output=True,
            text=True,
            timeout=120,
        )
    assert res.returncode == 2, (res.stdout, res.stderr)
    line = [ln for ln in res.stderr.splitlines() if 'cannot serve' in ln]
    assert len(line) == 1 and line[0].endswith(f'choose another with {hint}'), res.stderr
    assert 'Traceback' not in res.stderr
