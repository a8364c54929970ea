"""The simulator's one parameter checker: fields of a settings object, each named in the error.

Every settings dataclass of the simulator (:class:`~bsc_qp.sim.agent.DWAConfig`,
:class:`~bsc_qp.sim.operators.OperatorParams`, :class:`~bsc_qp.sim.disturbances.Disturbance`)
and the episode's rates check their numbers here, so a bad value always reads
``name=value is invalid: requirement`` (a :class:`~bsc_qp.exceptions.ConfigurationError`).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

from ..exceptions import ConfigurationError

__all__ = ["problem", "number", "check_fields", "integer"]


def problem(value: Any, *, minimum: float | None = None, strict: bool = False, maximum: float | None = None,
            unit: str = "") -> str | None:
    """What is wrong with ``value`` as a finite number within bounds, or None when nothing is.

    Args:
        value: The value (an int or float; bools are rejected).
        minimum: Lower bound (None: none).
        strict: The lower bound is exclusive (``> minimum``).
        maximum: Upper bound, inclusive (None: none).
        unit: Unit appended to the requirement, e.g. ``"s"``.
    """
    suffix = f" [{unit}]" if unit else ""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return f"must be a finite number{suffix}"
    try:
        finite = math.isfinite(value)
    except OverflowError:  # an int too large for a float
        finite = False
    if not finite:
        return f"must be a finite number{suffix}"
    if minimum is not None and (value < minimum or (strict and value == minimum)):
        return f"must be {'>' if strict else '>='} {minimum:g}{suffix}"
    if maximum is not None and value > maximum:
        return f"must be <= {maximum:g}{suffix}"
    return None


def number(name: str, value: Any, *, minimum: float | None = None, strict: bool = False,
           maximum: float | None = None, unit: str = "") -> float:
    """``value`` as a finite float within bounds (see :func:`problem`), or ConfigurationError naming ``name``."""
    why = problem(value, minimum=minimum, strict=strict, maximum=maximum, unit=unit)
    if why is not None:
        raise ConfigurationError(name, value, why)
    return float(value)


def integer(name: str, value: Any, minimum: int) -> int:
    """``value`` as an int >= ``minimum`` (bools rejected), or ConfigurationError naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ConfigurationError(name, value, f"must be an integer >= {minimum}")
    return value


def check_fields(obj: Any, *, positive: Iterable[str] = (), nonnegative: Iterable[str] = (),
                 real: Iterable[str] = (), fractions: Iterable[str] = ()) -> None:
    """Check named numeric fields of ``obj``: finite, and > 0 / >= 0 / any; ``fractions`` also <= 1."""
    frac = set(fractions)
    for names, lo, strict in ((positive, 0.0, True), (nonnegative, 0.0, False), (real, None, False)):
        for name in names:
            number(name, getattr(obj, name), minimum=lo, strict=strict, maximum=1.0 if name in frac else None)
