"""Registers the Glory test harness (testing/glory_testing, installed by `make setup`) for
every test in the repo."""

pytest_plugins = ['glory_testing']
