"""Shared checks of construction-time parameters (raise ConfigurationError naming the parameter)."""

from __future__ import annotations

import math
from typing import Any

from .exceptions import ConfigurationError

__all__ = ["real", "positive", "nonnegative"]


def real(name: str, value: Any) -> float:
    """``value`` as a finite float, or ConfigurationError naming ``name`` (bools are rejected)."""
    if isinstance(value, bool):
        raise ConfigurationError(name, value, "must be a real number, not a bool")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ConfigurationError(name, value, "must be a real number") from None
    if not math.isfinite(v):
        raise ConfigurationError(name, value, "must be finite")
    return v


def positive(name: str, value: Any) -> float:
    """``value`` as a finite float > 0, or ConfigurationError naming ``name``."""
    v = real(name, value)
    if v <= 0.0:
        raise ConfigurationError(name, value, "must be a finite number > 0")
    return v


def nonnegative(name: str, value: Any) -> float:
    """``value`` as a finite float >= 0, or ConfigurationError naming ``name``."""
    v = real(name, value)
    if v < 0.0:
        raise ConfigurationError(name, value, "must be a finite number >= 0")
    return v
