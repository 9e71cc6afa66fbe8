"""Registers the Glory test harness (testing/glory_testing, installed by `make setup`) for
every test in the repo, the rule that a test starting processes is marked slow, and pytest's
own `pytester` (the rule's test runs a suite in a subprocess)."""

pytest_plugins = ['glory_testing', 'glory_testing.marks', 'pytester']
