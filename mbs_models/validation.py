"""Checks on parameters, shared by every package of gearsig.

Every refusal is a :class:`ParameterError` that names the parameter (its path in
the configuration, e.g. ``gearbox.sun.base_radius``), the value it was given and
the rule it breaks, so that a user can fix the input without reading a
traceback from inside Exudyn.
"""
from __future__ import annotations

import math
from typing import Any


class ParameterError(ValueError):
    """A parameter breaks a rule.

    Attributes
    ----------
    path : str
        Where the parameter sits (``generator.stator_resistance``).
    value : object
        The value that was refused.
    rule : str
        The rule it breaks, in words.
    """

    def __init__(self, path: str, value: Any, rule: str):
        self.path = path
        self.value = value
        self.rule = rule
        super().__init__(f"{path} = {value!r}: {rule}")


def require_finite(path: str, value: float) -> float:
    """Return ``value`` as float; refuse NaN, infinities and non-numbers."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(path, value, "must be a number")
    if not math.isfinite(value):
        raise ParameterError(path, value, "must be finite")
    return float(value)


def require_positive(path: str, value: float) -> float:
    """Return ``value`` as float; refuse values that are not > 0."""
    value = require_finite(path, value)
    if value <= 0.0:
        raise ParameterError(path, value, "must be > 0")
    return value


def require_non_negative(path: str, value: float) -> float:
    """Return ``value`` as float; refuse values that are < 0."""
    value = require_finite(path, value)
    if value < 0.0:
        raise ParameterError(path, value, "must be >= 0")
    return value


def require_positive_int(path: str, value: int) -> int:
    """Return ``value``; refuse anything but an integer >= 1."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise ParameterError(path, value, "must be an integer")
    if value < 1:
        raise ParameterError(path, value, "must be >= 1")
    return value


def require_choice(path: str, value: str, choices: tuple[str, ...]) -> str:
    """Return ``value``; refuse a name that is not one of ``choices`` (listed in the error)."""
    if value not in choices:
        raise ParameterError(path, value, "must be one of " + ", ".join(repr(c) for c in choices))
    return value
