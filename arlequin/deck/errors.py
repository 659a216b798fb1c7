"""Errors raised while reading a deck.

Every problem found in a deck is one :class:`Issue` (key path, line, offending value, rule);
:class:`DeckError` carries all of them at once so that a user fixes a deck in one pass.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable
from dataclasses import dataclass

__all__ = [
    "DeckError",
    "ExpressionError",
    "FROM_DECK",
    "FROM_OVERRIDE",
    "Issue",
    "NO_VALUE",
    "UnitError",
    "format_value",
]

FROM_DECK = "deck"
FROM_OVERRIDE = "--set"


class _NoValue:
    """Sentinel: the issue has no offending value to show (a missing or unknown key)."""

    _instance = None

    def __new__(cls):
        if cls._instance is None:
            cls._instance = super().__new__(cls)
        return cls._instance

    def __repr__(self) -> str:
        return "NO_VALUE"

    def __reduce__(self):
        return (_NoValue, ())


NO_VALUE = _NoValue()

_MAX_SHOWN = 80
_MAX_INT_BITS = 256


def format_value(value: object) -> str:
    """The value as the user would write it in YAML: strings quoted, ``null``, ``true``.

    Never raises: an integer too long to print in full (Python refuses more than 4300 decimal
    digits) is shown by its size, anything else unprintable by its type.
    """
    try:
        return _format(value)
    except (TypeError, ValueError, OverflowError, RecursionError):
        return f"a {type(value).__name__}"


def _format(value: object) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isnan(value):
            return ".nan"
        if math.isinf(value):
            return ".inf" if value > 0 else "-.inf"
        return repr(value)
    if isinstance(value, int):
        if value.bit_length() > _MAX_INT_BITS:
            return f"an integer of {value.bit_length()} bits"
        return str(value)
    if isinstance(value, str):
        text = json.dumps(value[: 4 * _MAX_SHOWN], ensure_ascii=False)
    else:
        try:
            text = json.dumps(value, ensure_ascii=False, default=str)
        except (TypeError, ValueError, OverflowError, RecursionError):
            text = f"a {type(value).__name__}"
    if len(text) > _MAX_SHOWN:
        text = text[: _MAX_SHOWN - 3] + "..."
    return text


@dataclass(frozen=True)
class Issue:
    """One problem in a deck.

    Attributes
    ----------
    path : str
        Dotted key path, list items by index (``couplings.0.weights.bar_sph``); ``""`` is the
        whole deck.
    line : int or None
        1-based line of the key in the deck file, None when unknown or from an override.
    value : object
        The offending value (after unit conversion, SI), or :data:`NO_VALUE`.
    rule : str
        What the value must satisfy (``must be > 0``).
    origin : str
        :data:`FROM_DECK` or :data:`FROM_OVERRIDE` (the value came from ``--set``).
    column : int or None
        1-based column, where it is known (YAML syntax and encoding errors).
    """

    path: str
    line: int | None
    value: object
    rule: str
    origin: str = FROM_DECK
    column: int | None = None

    def __str__(self) -> str:
        where = self.path or "deck"
        if self.origin == FROM_OVERRIDE:
            where += " (--set)"
        elif self.line is not None and self.column is not None:
            where += f" (line {self.line}, column {self.column})"
        elif self.line is not None:
            where += f" (line {self.line})"
        text = f"{where}: {self.rule}"
        if self.value is not NO_VALUE:
            text += f", got {format_value(self.value)}"
        return text


class DeckError(Exception):
    """A deck that cannot be run; ``issues`` lists every problem found, ``str`` one per line."""

    def __init__(self, issues: Iterable[Issue]):
        self.issues: list[Issue] = list(issues)
        super().__init__("\n".join(str(issue) for issue in self.issues))

    def __str__(self) -> str:
        return "\n".join(str(issue) for issue in self.issues)

    def __reduce__(self):
        return (DeckError, (self.issues,))


class ExpressionError(ValueError):
    """An expression that the restricted evaluator refuses (syntax, name, function, construct)."""


class UnitError(ValueError):
    """A value that is not a number or a quantity of the expected dimension.

    ``rule`` is the sentence for the :class:`Issue`, ``value`` the offending input.
    """

    def __init__(self, rule: str, value: object):
        super().__init__(f"{rule}, got {format_value(value)}")
        self.rule = rule
        self.value = value
