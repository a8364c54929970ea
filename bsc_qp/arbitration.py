r"""Alpha laws: how much authority the autonomous agent gets each tick.

Convention (bsc_qp default, after the paper's published code
piraka9011/jackal_bsc and its discussion section): **alpha is the agent's
authority**, so the blended primary reference is

.. math:: \dot p_p = (1 - \alpha)\,\dot p_u + \alpha\,\dot p_a

(alpha = 1: full autonomy). The paper's Eq. 1 prints the roles swapped
(:math:`\dot p_p = \alpha \dot p_u + (1-\alpha) \dot p_a`); pass
``literal_eq1=True`` to :class:`EnesBookAlpha` to weight the operator with the
Enes-Book value instead (the law then returns ``1 - a`` as the agent's share,
so ``ControlResult.alpha`` always stays "agent authority").

A law is any callable ``law(ctx: AlphaContext) -> float``; the controller
clips its value to [0, 1] and treats a non-finite value as a bad tick
(flagged braking fallback).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal, Protocol, cast

from ._checks import positive, real
from .exceptions import ConfigurationError
from .types import Twist

__all__ = [
    "AlphaContext",
    "AlphaLaw",
    "EnesBookAlpha",
    "ObstacleDistanceAlpha",
    "ConstantAlpha",
    "as_alpha_law",
    "clip_alpha",
]


@dataclass(frozen=True, slots=True)
class AlphaContext:
    """What an alpha law may look at on one tick.

    Attributes:
        distance_to_goal_m: Euclidean distance from the robot to the goal [m]
            (``inf`` when no goal is given).
        operator: Operator's body command.
        autonomy: Agent's body command.
        clearance_m: Distance from the footprint's edge to the nearest
            obstacle point [m] (``inf`` when none is seen).
        dt: Control period [s].
        operator_latency_s: Latency of the operator's command: time since it was *sent* [s]
            (0 when the caller does not know it; distinct from the watchdog age since arrival).
    """

    distance_to_goal_m: float
    operator: Twist
    autonomy: Twist
    clearance_m: float
    dt: float
    operator_latency_s: float = 0.0


class AlphaLaw(Protocol):
    """Shape of an alpha law: context in, agent authority out."""

    def __call__(self, ctx: AlphaContext) -> float: ...


def clip_alpha(value: float) -> float:
    """Clip a finite alpha into [0, 1] (non-finite values pass through unchanged)."""
    if value < 0.0:
        return 0.0
    if value > 1.0:
        return 1.0
    return value


def _check_positive(name: str, value: float) -> None:
    positive(name, value)


@dataclass(frozen=True)
class EnesBookAlpha:
    r"""Enes & Book (2010) blending law, the paper's Eq. 2.

    .. math:: a = \max(0, 1 - d/d_0)\cdot\max(0, 1 - (\Delta/\Delta_0)^2)

    with d the distance to the goal and :math:`\Delta` the difference between
    the operator's and the agent's command.

    Args:
        d0: Distance scale [m]; the paper uses 15.0 m (DESIGN.md, paper Sec. III).
        delta0: Command-difference scale; the paper uses 3.0 (in rad/s for
            ``difference="yaw"``).
        difference: ``"yaw"`` (default, the published code): Delta = operator yaw
            rate - agent yaw rate [rad/s]. ``"twist"``: Euclidean norm of the
            difference of (v, vy, w), mixing units [m/s, rad/s].
        literal_eq1: False (default): ``a`` is the agent's authority, as in the
            published code and the paper's discussion. True: ``a`` weights the
            operator as Eq. 1 is printed, so the agent's authority is ``1 - a``.
    """

    d0: float = 15.0
    delta0: float = 3.0
    difference: Literal["yaw", "twist"] = "yaw"
    literal_eq1: bool = False

    def __post_init__(self) -> None:
        _check_positive("d0", self.d0)
        _check_positive("delta0", self.delta0)
        if self.difference not in ("yaw", "twist"):
            raise ConfigurationError("difference", self.difference, "choose 'yaw' or 'twist'")

    def command_difference(self, operator: Twist, autonomy: Twist) -> float:
        """Delta of Eq. 2 for these two commands."""
        if self.difference == "yaw":
            return operator.w - autonomy.w
        return math.sqrt(
            (operator.v - autonomy.v) ** 2 + (operator.vy - autonomy.vy) ** 2 + (operator.w - autonomy.w) ** 2
        )

    def value(self, distance_to_goal_m: float, delta: float) -> float:
        """Eq. 2 itself: ``a(d, Delta)`` in [0, 1]."""
        goal_term = max(0.0, 1.0 - distance_to_goal_m / self.d0)
        agree_term = max(0.0, 1.0 - (delta / self.delta0) ** 2)
        return goal_term * agree_term

    def __call__(self, ctx: AlphaContext) -> float:
        a = self.value(ctx.distance_to_goal_m, self.command_difference(ctx.operator, ctx.autonomy))
        return 1.0 - a if self.literal_eq1 else a


@dataclass(frozen=True)
class ObstacleDistanceAlpha:
    r"""The paper's proposed alternative (Sec. VI discussion): alpha from the
    distance to the goal and the distance to the nearest obstacle only.

    .. math:: \alpha = \max\big(\alpha_{\min},\ \max(0, 1 - d/d_0),\ \max(0, 1 - c/c_0)\big)

    with c the clearance to the nearest obstacle. The agent gains authority
    near the goal and near obstacles (a potential-field-like assistant) and
    leaves the operator in charge in open space; the command difference does
    not enter, which removes the "resistance" the paper's users reported.

    Args:
        d0: Goal distance scale [m] (paper's value for Eq. 2: 15.0 m).
        c0: Clearance scale [m]: beyond it obstacles give the agent no authority.
        alpha_min: Floor of the agent's authority, in [0, 1].
    """

    d0: float = 15.0
    c0: float = 1.0
    alpha_min: float = 0.0

    def __post_init__(self) -> None:
        _check_positive("d0", self.d0)
        _check_positive("c0", self.c0)
        if not 0.0 <= real("alpha_min", self.alpha_min) <= 1.0:
            raise ConfigurationError("alpha_min", self.alpha_min, "must lie in [0, 1]")

    def __call__(self, ctx: AlphaContext) -> float:
        goal_term = max(0.0, 1.0 - ctx.distance_to_goal_m / self.d0)
        obstacle_term = max(0.0, 1.0 - ctx.clearance_m / self.c0) if math.isfinite(ctx.clearance_m) else 0.0
        return max(self.alpha_min, goal_term, obstacle_term)


@dataclass(frozen=True)
class ConstantAlpha:
    """A fixed agent authority (0 = pure teleoperation, 1 = pure autonomy).

    Args:
        value: Agent authority in [0, 1].
    """

    value: float = 0.5

    def __post_init__(self) -> None:
        if not 0.0 <= real("value", self.value) <= 1.0:
            raise ConfigurationError("value", self.value, "must lie in [0, 1]")

    def __call__(self, ctx: AlphaContext) -> float:
        return float(self.value)


def as_alpha_law(alpha: AlphaLaw | Callable[[AlphaContext], float] | float) -> AlphaLaw:
    """Accept a law object, a plain callable or a number (-> :class:`ConstantAlpha`)."""
    if isinstance(alpha, bool):
        raise ConfigurationError("alpha", alpha, "give an alpha law, a callable or a number in [0, 1]")
    if isinstance(alpha, (int, float)):
        return ConstantAlpha(float(alpha))
    if callable(alpha):
        return cast(AlphaLaw, alpha)
    raise ConfigurationError("alpha", alpha, "give an alpha law, a callable or a number in [0, 1]")
