"""Registers the Glory test harness (testing/glory_testing, installed by `make setup`) for
every test in the repo, the rule that a test starting processes is marked slow, the run order
(the longest files first, for the 2 workers), and pytest's
own `pytester` (the rule's test runs a suite in a subprocess)."""

pytest_plugins = ['glory_testing', 'glory_testing.marks', 'glory_testing.order', 'pytester']
