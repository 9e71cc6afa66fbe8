"""The `slow` rule (glory_testing.marks) catches what it must, and only that: a small suite in
a fresh pytest process, with the harness plugins, as `make test-fast` would run it."""

import pytest

pytestmark = pytest.mark.slow

SUITE = """
import multiprocessing
import os
import subprocess
import sys

import pytest


def test_pure():
    assert sum(range(10)) == 45


def test_runs_a_process_unmarked():
    subprocess.run([sys.executable, '-c', 'pass'], check=True)


@pytest.mark.slow
def test_runs_a_process_marked():
    subprocess.run([sys.executable, '-c', 'pass'], check=True)


def test_forks_through_multiprocessing_unmarked():
    ctx = multiprocessing.get_context('fork')
    p = ctx.Process(target=int)
    p.start()
    p.join()


def test_os_system_unmarked():
    os.system('true')


def test_asks_for_start_node_unmarked(start_node):
    raise AssertionError('never reached: refused at setup')


@pytest.fixture(scope='module')
def graph():
    return subprocess.Popen([sys.executable, '-c', 'pass']).wait()


def test_uses_a_module_fixture_that_starts_a_process(graph):
    assert graph == 0


def test_after_the_module_fixture(graph):
    assert graph == 0
"""


def run_suite(pytester: pytest.Pytester, *args: str) -> pytest.RunResult:
    pytester.makepyfile(test_suite=SUITE)
    pytester.makeini('[pytest]\nmarkers =\n    slow: starts processes\n')
    return pytester.runpytest_subprocess(
        '-p', 'glory_testing', '-p', 'glory_testing.marks', '-p', 'no:cacheprovider', *args
    )


def test_unmarked_tests_that_start_processes_fail_and_the_rest_pass(pytester):
    result = run_suite(pytester, '-rA')
    out = result.stdout.str()
    outcomes = result.parseoutcomes()
    # every call but the refused one passes; the four unmarked process starters then error at
    # teardown, the start_node user at setup
    assert outcomes.get('passed') == 7 and outcomes.get('errors') == 5, out
    assert 'PASSED test_suite.py::test_after_the_module_fixture' in out
    for name in (
        'test_runs_a_process_unmarked',
        'test_forks_through_multiprocessing_unmarked',
        'test_os_system_unmarked',
        'test_uses_a_module_fixture_that_starts_a_process',
    ):
        assert f'ERROR at teardown of {name}' in out, out
        assert f'test_suite.py::{name}: started a process (' in out, out
    assert 'started a process (subprocess.Popen ' in out
    assert 'started a process (os.fork' in out and 'started a process (os.system true)' in out
    assert 'ERROR at setup of test_asks_for_start_node_unmarked' in out
    assert 'unmarked: uses the start_node fixture but is not marked slow' in out
    assert 'test_after_the_module_fixture: started' not in out
    assert 'never reached' not in out


def test_the_fast_selection_runs_none_of_the_process_starters_marked_slow(pytester):
    result = run_suite(pytester, '-m', 'not slow', '-rA')
    outcomes = result.parseoutcomes()
    assert outcomes.get('deselected') == 1, result.stdout.str()
