"""Checks of the environments' keyword arguments, by type and value, before anything is built.

Each check returns the value in its canonical type or raises ``TypeError`` (wrong type:
a string where numbers are asked, a list where a bool is) or ``ValueError`` (right type,
invalid value), naming the argument, the value given and what is valid. Numbers are real
numbers or numpy scalars, never strings or bools (``True`` is not a distance).
"""

from __future__ import annotations

import math
import numbers

import numpy as np

__all__ = [
    "check_bool",
    "check_number",
    "check_int",
    "check_vector",
    "check_range",
    "check_choice",
]


def _is_number(value) -> bool:
    return isinstance(value, (numbers.Real, np.floating, np.integer)) and not isinstance(
        value, (bool, np.bool_)
    )


def check_bool(name: str, value) -> bool:
    """A bool (or numpy bool); strings such as "no" are refused, not read as True."""
    if not isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def check_number(
    name: str,
    value,
    minimum: float | None = None,
    maximum: float | None = None,
    exclusive_minimum: bool = False,
) -> float:
    """A finite real number in ``[minimum, maximum]`` (``(minimum, …`` when exclusive)."""
    if not _is_number(value):
        raise TypeError(f"{name} must be a number, got {value!r}")
    x = float(value)
    if not math.isfinite(x):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if minimum is not None and (x < minimum or (exclusive_minimum and x == minimum)):
        bound = ">" if exclusive_minimum else ">="
        raise ValueError(f"{name} must be {bound} {minimum}, got {value!r}")
    if maximum is not None and x > maximum:
        raise ValueError(f"{name} must be <= {maximum}, got {value!r}")
    return x


def check_int(name: str, value, minimum: int | None = None, maximum: int | None = None) -> int:
    """An integer (a float with an integer value is accepted) in ``[minimum, maximum]``."""
    x = check_number(name, value)
    if x != int(x):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    if (minimum is not None and x < minimum) or (maximum is not None and x > maximum):
        raise ValueError(f"{name} must be an integer in [{minimum}, {maximum}], got {value!r}")
    return int(x)


def check_vector(name: str, value, length: int, what: str = "") -> tuple[float, ...]:
    """A sequence of ``length`` finite numbers (not a string, not a scalar)."""
    meaning = f" {what}" if what else ""
    if isinstance(value, (str, bytes)) or np.ndim(value) != 1:
        raise TypeError(f"{name} must be {length} numbers{meaning}, got {value!r}")
    items = list(value)
    if len(items) != length or not all(_is_number(v) for v in items):
        raise TypeError(f"{name} must be {length} numbers{meaning}, got {value!r}")
    out = tuple(float(v) for v in items)
    if not all(math.isfinite(v) for v in out):
        raise ValueError(f"{name} must be finite{meaning}, got {value!r}")
    return out


def check_range(
    name: str,
    value,
    minimum: float | None = None,
    exclusive_minimum: bool = False,
    maximum: float | None = None,
) -> tuple[float, float]:
    """A finite ``(min, max)`` with ``min <= max``, ``min`` above ``minimum`` and ``max`` at
    most ``maximum``."""
    lo, hi = check_vector(name, value, 2, "(min, max)")
    if lo > hi:
        raise ValueError(f"{name} must have min <= max, got {value!r}")
    if minimum is not None and (lo < minimum or (exclusive_minimum and lo == minimum)):
        bound = ">" if exclusive_minimum else ">="
        raise ValueError(f"{name} must have min {bound} {minimum}, got {value!r}")
    if maximum is not None and hi > maximum:
        raise ValueError(f"{name} must have max <= {maximum:g}, got {value!r}")
    return lo, hi


def check_choice(name: str, value, choices) -> str:
    """One of ``choices`` (strings): ``TypeError`` for a value that is no string (the wrong
    type), ``ValueError`` for a name that is none of them."""
    if not isinstance(value, str):
        raise TypeError(
            f"{name} must be a name, one of {sorted(choices)}; got {value!r} "
            f"({type(value).__name__})"
        )
    if value not in choices:
        raise ValueError(f"unknown {name} {value!r}; valid: {sorted(choices)}")
    return value
