"""`ros2 bag ...` -> glory_bag's verbs: the Namespace each verb hands over (the contract).

The verbs are ``glory_bag.<verb>.<verb>`` (tested end to end in test_graph_verbs). This test
puts a recording module under each of those names in sys.modules, runs the real parser and
dispatch in-process, and checks what each verb receives.
"""

import sys
import types

from glory_cli import bag_backend
from glory_cli.cli import main
import pytest


@pytest.fixture
def bagtool(monkeypatch):
    calls = []
    for verb in ('record', 'play', 'info', 'reindex'):
        tool = types.ModuleType(f'{bag_backend.BACKEND}.{verb}')
        setattr(tool, verb, lambda args, verb=verb: calls.append((verb, args)) or 0)
        monkeypatch.setitem(sys.modules, f'{bag_backend.BACKEND}.{verb}', tool)
    return calls


def test_record_options(bagtool, tmp_path):
    out = tmp_path / 'new_bag'
    assert (
        main(['bag', 'record', '-o', str(out), '/a', '/b', '-s', 'sqlite3', '--images', 'jpeg'])
        == 0
    )
    ((verb, args),) = bagtool
    assert verb == 'record'
    assert (args.output, args.topics, args.all_topics, args.storage, args.images) == (
        str(out),
        ['/a', '/b'],
        False,
        'sqlite3',
        'jpeg',
    )


def test_record_all_with_a_default_name(bagtool, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(['bag', 'record', '-a']) == 0
    ((_, args),) = bagtool
    assert args.all_topics and args.topics == [] and args.storage is None and args.images is None
    assert args.output.startswith('rosbag2_')


def test_play_options(bagtool, tmp_path):
    assert (
        main(['bag', 'play', str(tmp_path), '-r', '2.5', '--clock', '-l', '--topics', '/x', '/y'])
        == 0
    )
    assert main(['bag', 'play', str(tmp_path), '--clock', '100']) == 0
    assert main(['bag', 'play', str(tmp_path)]) == 0
    (_, a), (_, b), (_, c) = bagtool
    assert (a.bag_path, a.rate, a.clock, a.loop, a.topics) == (
        str(tmp_path),
        2.5,
        40.0,
        True,
        ['/x', '/y'],
    )
    assert b.clock == 100.0 and c.clock == 0.0 and c.rate == 1.0 and c.topics is None


def test_info_and_reindex(bagtool, tmp_path):
    assert main(['bag', 'info', str(tmp_path)]) == 0
    assert main(['bag', 'reindex', str(tmp_path), '-s', 'mcap']) == 0
    (v1, a1), (v2, a2) = bagtool
    assert (v1, a1.bag_path) == ('info', str(tmp_path))
    assert (v2, a2.bag_path, a2.storage) == ('reindex', str(tmp_path), 'mcap')


def test_the_exit_code_is_the_implementations(monkeypatch, tmp_path):
    tool = types.ModuleType(f'{bag_backend.BACKEND}.info')
    tool.info = lambda args: 3
    monkeypatch.setitem(sys.modules, f'{bag_backend.BACKEND}.info', tool)
    assert main(['bag', 'info', str(tmp_path)]) == 3
