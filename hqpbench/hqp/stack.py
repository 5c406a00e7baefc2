"""Validation of a whole stack and the shape key under which it is compiled."""

from __future__ import annotations

from collections.abc import Sequence

from ..exceptions import InvalidStackError
from .level import Level

#: (n, ((m_eq, m_in), ...)): everything a compiled cascade depends on except the numbers.
StackShape = tuple[int, tuple[tuple[int, int], ...]]


def validate_stack(levels: Sequence[Level], n: int | None = None) -> list[Level]:
    """Check that levels form a stack over one set of n variables.

    Args:
        levels: Levels by decreasing priority.
        n: Number of variables; inferred from the levels when omitted.

    Returns:
        The levels, each with empty parts widened to n columns.
    """
    levels = list(levels)
    if not levels:
        raise InvalidStackError("the stack is empty: give at least one level")
    for i, level in enumerate(levels):
        if not isinstance(level, Level):
            raise InvalidStackError(f"stack entry {i} is a {type(level).__name__}, not a Level")
    widths = {lv.n for lv in levels if lv.m_eq + lv.m_in > 0}
    if n is None:
        if not widths:
            raise InvalidStackError("no level has any row, so the number of variables is unknown")
        if len(widths) > 1:
            detail = ", ".join(f"{lv.name!r}: {lv.n}" for lv in levels if lv.m_eq + lv.m_in)
            raise InvalidStackError(f"levels act on different numbers of variables ({detail})")
        n = widths.pop()
    if n <= 0:
        raise InvalidStackError(f"the number of variables must be positive, got n={n}")
    for lv in levels:
        if lv.m_eq + lv.m_in > 0 and lv.n != n:
            raise InvalidStackError(f"level {lv.name!r} has {lv.n} columns, the stack has n={n}")
    return [lv.widened(n) for lv in levels]


def stack_shape(levels: Sequence[Level]) -> StackShape:
    """The key a compiled cascade is cached under."""
    return (levels[0].n, tuple((lv.m_eq, lv.m_in) for lv in levels))
