"""glory_common.resources on both layouts: a source tree, and an installed prefix (share/).

Each layout is laid out for real in a temporary directory (a package.xml and config file in
a source tree; share/<pkg>/... and the ament resource index in a prefix on
AMENT_PREFIX_PATH), then the lookups must find the right file, prefer the source tree, fall
back to the prefix, and say what they looked for and where when neither has it.
"""

from pathlib import Path
import sys

from glory_common import resources
from glory_common.resources import (
    MissingResourceError,
    installed_prefix,
    interface_dir,
    package_file,
    source_dir,
)
import pytest

PKG = 'glory_layout_probe'  # no such Python package: only the files laid out here


def source_tree(root: Path, with_config: bool = True) -> Path:
    pkg = root / 'src' / PKG
    (pkg / 'config').mkdir(parents=True)
    (pkg / 'package.xml').write_text(f'<package format="3"><name>{PKG}</name></package>\n')
    if with_config:
        (pkg / 'config' / 'probe.yaml').write_text('layout: source\n')
    (pkg / 'msg').mkdir()
    (pkg / 'msg' / 'Probe.msg').write_text('int32 source\n')
    return root / 'src'


def installed(root: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    prefix = root / 'install'
    share = prefix / 'share' / PKG
    (share / 'config').mkdir(parents=True)
    (share / 'config' / 'probe.yaml').write_text('layout: installed\n')
    (share / 'msg').mkdir()
    (share / 'msg' / 'Probe.msg').write_text('int32 installed\n')
    index = prefix / 'share' / 'ament_index' / 'resource_index' / 'packages'
    index.mkdir(parents=True)
    (index / PKG).write_text('')
    monkeypatch.setenv('AMENT_PREFIX_PATH', str(prefix))
    return prefix


@pytest.fixture
def no_prefix(monkeypatch, tmp_path):
    """Nothing installed anywhere: no AMENT_PREFIX_PATH, no venv, an empty sys.prefix."""
    monkeypatch.delenv('AMENT_PREFIX_PATH', raising=False)
    monkeypatch.delenv('VIRTUAL_ENV', raising=False)
    monkeypatch.setattr(sys, 'prefix', str(tmp_path / 'empty_prefix'))


def test_the_source_tree_is_found_first(tmp_path, monkeypatch):
    src = source_tree(tmp_path)
    installed(tmp_path, monkeypatch)
    path = package_file(PKG, 'config/probe.yaml', what='probe config', src_root=src)
    assert path == src / PKG / 'config' / 'probe.yaml'
    assert path.read_text() == 'layout: source\n'
    assert source_dir(PKG, src) == src / PKG


def test_an_installed_share_dir_when_there_is_no_source_tree(tmp_path, monkeypatch):
    prefix = installed(tmp_path, monkeypatch)
    empty_src = tmp_path / 'elsewhere'
    empty_src.mkdir()
    path = package_file(PKG, 'config/probe.yaml', what='probe config', src_root=empty_src)
    assert path == prefix / 'share' / PKG / 'config' / 'probe.yaml'
    assert path.read_text() == 'layout: installed\n'
    assert installed_prefix(PKG) == prefix
    assert source_dir(PKG, empty_src) is None
    # a source tree that lacks the file: the installed one
    src = source_tree(tmp_path / 'partial', with_config=False)
    assert package_file(PKG, 'config/probe.yaml', what='x', src_root=src).read_text() == (
        'layout: installed\n'
    )


def test_missing_everywhere_is_one_line_naming_what_and_where(tmp_path, monkeypatch, no_prefix):
    prefix = installed(tmp_path, monkeypatch)
    src = source_tree(tmp_path)
    with pytest.raises(MissingResourceError) as err:
        package_file(PKG, 'config/nothing.yaml', what='probe defaults', src_root=src)
    text = str(err.value)
    assert isinstance(err.value, FileNotFoundError)  # callers that catch that keep working
    assert text.startswith('probe defaults not found: ')
    assert 'config/nothing.yaml' in text and PKG in text
    assert str(src / PKG / 'config' / 'nothing.yaml') in text
    assert str(prefix / 'share' / PKG / 'config' / 'nothing.yaml') in text
    assert '\n' not in text and 'make setup' in text
    assert installed_prefix('glory_no_such_package') is None


def test_interface_definitions_installed_first_then_the_source_tree(
    tmp_path, monkeypatch, no_prefix
):
    src = source_tree(tmp_path)
    monkeypatch.setattr(resources, 'source_root', lambda: src)  # the checkout's glory_ws/src
    assert interface_dir(PKG) == src / PKG / 'msg'  # not installed: the source tree
    prefix = installed(tmp_path, monkeypatch)
    assert interface_dir(PKG) == prefix / 'share' / PKG / 'msg'
    assert (interface_dir(PKG) / 'Probe.msg').read_text() == 'int32 installed\n'
    with pytest.raises(MissingResourceError, match=r'srv definitions not found .*looked in'):
        interface_dir(PKG, 'srv')


def test_the_real_packages_of_this_checkout():
    """The editable install of make setup: configs from the source tree, glory_msgs installed."""
    camera = package_file('glory_vision', 'config/camera.yaml', what='camera calibration')
    assert camera == Path(resources.__file__).resolve().parents[2] / 'glory_vision' / 'config' / (
        'camera.yaml'
    )
    msg = interface_dir('glory_msgs')
    assert (msg / 'MotorCommand.msg').is_file() and (msg / 'PlannerStatus.msg').is_file()
    assert 'share' in msg.parts  # the installed definitions, not the source tree's
