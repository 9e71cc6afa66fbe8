"""The verbs of each ros2 command, one module per command."""
