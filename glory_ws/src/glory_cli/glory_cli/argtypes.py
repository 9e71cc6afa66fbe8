"""argparse types of the ``ros2`` verbs, with ros2cli's own error texts (one home for them)."""

from __future__ import annotations

import argparse
import math


def positive_float(text: str) -> float:
    """A number > 0 and finite (``-r/--rate``, ``--timeout``, ``--clock``)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError('Expects a floating point number') from None
    if not value > 0.0 or math.isinf(value):
        raise argparse.ArgumentTypeError('Value must be positive')
    return value


def nonnegative_int(text: str) -> int:
    """An integer >= 0 (``-t/--times``, ``-w``, ``--truncate-length``)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid int value: '{text}'") from None
    if value < 0:
        raise argparse.ArgumentTypeError('Value must be positive or zero')
    return value


def positive_int(text: str) -> int:
    """An integer > 0 (``hz --window``)."""
    value = nonnegative_int(text)
    if value == 0:
        raise argparse.ArgumentTypeError('value must be a positive integer')
    return value
