"""The calibration's error: what is wrong and where, and the list of offenders."""

from __future__ import annotations

from collections.abc import Sequence


class CalibrationError(ValueError):
    """Calibration input that cannot give a trustworthy result; the message says what and where.

    ``problems`` lists the individual offenders (for example ``(file, reason)`` pairs).
    """

    def __init__(self, message: str, problems: Sequence[tuple[str, str]] = ()) -> None:
        super().__init__(message)
        self.problems = tuple(problems)


def format_problems(problems: Sequence[tuple[str, str]], limit: int = 12) -> str:
    """The (name, reason) pairs as indented lines, at most ``limit`` of them and a count."""
    lines = [f'  {name}: {reason}' for name, reason in problems[:limit]]
    if len(problems) > limit:
        lines.append(f'  ... and {len(problems) - limit} more')
    return '\n'.join(lines)
