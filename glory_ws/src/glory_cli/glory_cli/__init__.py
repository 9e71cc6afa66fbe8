"""A ros2cli-compatible ``ros2`` command line for Glory's pip-wheel install."""
