"""Errors raised by bsc_qp.

Every error derives from :class:`BscQPError`, so ``except BscQPError`` catches
anything the library raises on purpose. Subclasses carry the evidence a caller
needs to understand what went wrong.
"""

from __future__ import annotations

from typing import Any

__all__ = [
    "BscQPError",
    "ConfigurationError",
    "InvalidInput",
    "UnknownBackend",
    "SolverFailure",
    "TickFailure",
]


def _short_repr(value: Any, limit: int = 200) -> str:
    """repr of ``value``, cut to ``limit`` characters (a 10**400 int or a large array stays readable)."""
    try:
        text = repr(value)
    except Exception as exc:  # an object whose __repr__ raises
        text = f"<{type(value).__name__}: repr raised {type(exc).__name__}>"
    return text if len(text) <= limit else text[: limit - 3] + "..."


class BscQPError(Exception):
    """Root of every error bsc_qp raises on purpose."""


class ConfigurationError(BscQPError, ValueError):
    """A parameter given at construction is out of range (e.g. a negative limit).

    Attributes:
        name: The parameter's name.
        value: The offending value.
    """

    def __init__(self, name: str, value: Any, requirement: str) -> None:
        self.name = name
        self.value = value
        super().__init__(f"{name}={value!r} is invalid: {requirement}")


class UnknownBackend(ConfigurationError):
    """The QP backend named at construction is not known or not installed.

    Attributes:
        available: Names that would have been accepted.
    """

    def __init__(self, name: str, available: list[str]) -> None:
        self.available = available
        super().__init__("backend", name, f"choose one of {available}")


class InvalidInput(BscQPError, ValueError):
    """A per-tick input is malformed (NaN/inf, wrong shape) in ``strict`` mode.

    Attributes:
        field: Name of the offending argument of ``step`` (e.g. ``"obstacles"``).
        value: The offending value.
        problem: What is wrong with it.
    """

    def __init__(self, field: str, value: Any, problem: str) -> None:
        self.field = field
        self.value = value
        self.problem = problem
        super().__init__(f"invalid {field}: {problem} (got {_short_repr(value)})")


class SolverFailure(BscQPError):
    """The QP backend did not return an optimal answer.

    Normally turned into a flagged braking fallback; raised only where a caller
    asked for the raw solve (``BlendedQPController.solve_problem(..., raise_on_failure=True)``).

    Attributes:
        status: The backend's status text.
        problem: The QP that failed (a :class:`bsc_qp.blend_qp.QPProblem`).
    """

    def __init__(self, status: str, problem: Any = None) -> None:
        self.status = status
        self.problem = problem
        super().__init__(f"QP solver failed: {status}")


class TickFailure(BscQPError):
    """A part of the tick raised: a user's task or constraint, or a backend (``strict=True`` only).

    Without ``strict`` the same event gives the flagged braking fallback (``status="tick_failed"``).
    The original exception is the ``__cause__``.
    """
