"""The argument checks every road module shares: one clear line naming the argument."""

from __future__ import annotations

import math

from qvsym.errors import InputError

__all__ = ["positive", "finite"]


def finite(value, what):
    """``value`` as a finite float, or InputError naming ``what``."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{what} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise InputError(f"{what} must be finite, got {value!r}")
    return v


def positive(value, what, unit=None):
    """``value`` as a finite float > 0, or InputError naming ``what`` (and its ``unit``, if given)."""
    given = "" if unit is None else f" ({unit})"
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{what} must be a number{given}, got {value!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise InputError(f"{what} must be a positive number{given}, got {value!r}")
    return v
