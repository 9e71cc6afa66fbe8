"""The .venv/bin/ros2 launcher: ours on the pip install, never in the way of a real ros2cli."""

from __future__ import annotations

import ast
import os
from pathlib import Path
import subprocess
import sys

import pytest

PKG = Path(__file__).resolve().parents[1]
TEMPLATE = PKG / 'launcher' / 'ros2.in'
LAUNCHER = Path(sys.executable).parent / 'ros2'


@pytest.fixture
def launcher(tmp_path: Path) -> Path:
    """A copy of the template in a bin dir of its own with a `python` of this venv."""
    bindir = tmp_path / 'venv_bin'
    bindir.mkdir()
    _fake(bindir, 'python', f'exec {sys.executable} "$@"')
    path = bindir / 'ros2'
    path.write_text(TEMPLATE.read_text())
    path.chmod(0o755)
    return path


def _fake(dirpath: Path, name: str, body: str) -> Path:
    dirpath.mkdir(exist_ok=True)
    path = dirpath / name
    path.write_text('#!/bin/sh\n' + body + '\n')
    path.chmod(0o755)
    return path


def _run(launcher: Path, path: list[Path], *args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, PATH=os.pathsep.join(str(p) for p in path))
    return subprocess.run(
        [str(launcher), *args], env=env, capture_output=True, text=True, timeout=120
    )


def test_make_setup_installed_the_launcher_from_the_template():
    assert LAUNCHER.is_file(), 'run `make setup`'
    assert LAUNCHER.read_text() == TEMPLATE.read_text()
    assert os.access(LAUNCHER, os.X_OK)


@pytest.mark.slow
def test_without_a_real_ros2cli_it_runs_ours(launcher: Path):
    res = _run(
        launcher,
        [launcher.parent, Path('/usr/bin'), Path('/bin')],
        'interface',
        'show',
        'std_msgs/msg/String',
    )
    assert res.returncode == 0, res.stderr
    assert 'string data' in res.stdout


@pytest.mark.slow
def test_a_real_ros2_on_path_gets_the_command(launcher: Path, tmp_path: Path):
    real = tmp_path / 'opt_ros_bin'
    _fake(real, 'ros2', 'echo "real ros2: $*"')
    res = _run(
        launcher, [launcher.parent, real, Path('/usr/bin'), Path('/bin')], 'topic', 'list', '-t'
    )
    assert res.returncode == 0, res.stderr
    assert res.stdout == 'real ros2: topic list -t\n'


@pytest.mark.slow
def test_another_glory_launcher_on_path_is_not_taken_for_ros2cli(launcher: Path, tmp_path: Path):
    other = tmp_path / 'other_venv_bin'
    _fake(other, 'ros2', '# glory-ros2-launcher\necho "wrong: another glory launcher"')
    res = _run(
        launcher,
        [launcher.parent, other, Path('/usr/bin'), Path('/bin')],
        'interface',
        'show',
        'std_msgs/msg/Bool',
    )
    assert res.returncode == 0, res.stderr
    assert res.stdout.endswith('\nbool data\n')


@pytest.mark.slow
def test_a_python_with_ros2cli_outside_the_venv_gets_the_command(launcher: Path, tmp_path: Path):
    system = tmp_path / 'system_bin'
    _fake(
        system,
        'python3',
        'case "$2" in\n'
        '  "import ros2cli.cli") exit 0 ;;\n'
        '  *) shift 2; echo "ros2cli main: $*" ;;\n'
        'esac',
    )
    env_dir = Path('/usr/bin')
    res = _run(launcher, [launcher.parent, system, env_dir, Path('/bin')], 'node', 'list')
    assert res.returncode == 0, res.stderr
    assert res.stdout == 'ros2cli main: node list\n'


def test_colcon_installs_no_ros2_and_no_console_script():
    tree = ast.parse((PKG / 'setup.py').read_text())
    calls = [
        n
        for n in ast.walk(tree)
        if isinstance(n, ast.Call) and getattr(n.func, 'id', '') == 'setup'
    ]
    assert len(calls) == 1
    assert 'entry_points' not in {k.arg for k in calls[0].keywords}
    assert not (PKG / 'scripts').exists()  # nothing for colcon to put in lib/glory_cli or bin
