"""What the ``ros2 topic`` verbs share: a topic's types, full names, message classes."""

from __future__ import annotations

from typing import Any

from ...cli import CliError
from ...interfaces import get_message
from ...rosnode import CliNode


def message_class(name: str) -> type:
    """The class of a message type named by the user (CliError in ros2cli's words if bad)."""
    try:
        return get_message(name)
    except LookupError as exc:
        raise CliError(f'The passed message type is invalid: {exc}') from None


def topic_types(node: Any, topic: str) -> list[str] | None:
    """The types published on ``topic`` (None: not in the graph)."""
    for name, types in node.get_topic_names_and_types():
        if name == topic:
            return list(types)
    return None


def expand_topic(node: Any, topic: str) -> str:
    """``topic`` as a full name in the node's namespace (CliError when it is not valid)."""
    from rclpy.expand_topic_name import expand_topic_name
    from rclpy.validate_full_topic_name import validate_full_topic_name

    try:
        name = expand_topic_name(topic, node.get_name(), node.get_namespace())
        validate_full_topic_name(name)
    except Exception as exc:  # rclpy raises ValueError / InvalidTopicNameException
        raise CliError(f"Invalid topic name '{topic}': {exc}") from None
    return name


def wait_topic_class(cli: CliNode, topic: str, timeout: float | None = None) -> type | None:
    """The message class of a published topic; waits (with ros2cli's warning) until it is.

    None when ``timeout`` [s] passed first (None: wait for ever).
    """
    types = topic_types(cli.node, topic)
    if types is None:
        print(f'WARNING: topic [{topic}] does not appear to be published yet')
        if not cli.spin_until(lambda: topic_types(cli.node, topic) is not None, timeout):
            return None
        types = topic_types(cli.node, topic) or []
    if len(types) > 1:
        raise CliError(
            f"Cannot echo topic '{topic}', as it contains more than one type: [{', '.join(types)}]"
        )
    try:
        return get_message(types[0])
    except LookupError:
        raise CliError(f"The message type '{types[0]}' is invalid") from None
