"""The controllers an episode can run, by name (:data:`CONTROLLERS`, :func:`make_controller`)."""

from __future__ import annotations

from typing import Any

from ..exceptions import ConfigurationError
from ..kinematics import RobotModel

__all__ = ["ALPHA_LAWS", "BLENDING", "CONTROLLERS", "NO_AGENT", "is_controller", "make_alpha", "make_controller",
           "parse_controller"]

CONTROLLERS = ("qp", "linear", "linear-angular", "linear-stop", "operator-cbf", "manual", "autonomy")
#: Controllers that never use the agent (the simulator does not run it for them).
NO_AGENT = ("manual", "operator-cbf")
#: Controllers whose blend takes an alpha law (``NAME:ALPHA``); the others have a fixed alpha.
BLENDING = ("qp", "linear", "linear-angular", "linear-stop")
#: Alpha laws by name; the first is the default (the paper's law, used for the paper replication).
ALPHA_LAWS = ("enes-book", "adaptive")


def make_alpha(name: str) -> Any:
    """A fresh alpha law by name: ``enes-book`` (paper Eq. 2, d0 = 15 m, Delta0 = 3) or ``adaptive``
    (:class:`~bsc_qp.authority.AdaptiveAlpha` around it).

    Raises:
        ConfigurationError: Unknown name (the message lists the valid ones).
    """
    from ..arbitration import EnesBookAlpha

    if name == "enes-book":
        return EnesBookAlpha()
    if name == "adaptive":
        from ..authority import AdaptiveAlpha

        return AdaptiveAlpha(EnesBookAlpha())
    raise ConfigurationError("alpha", name, f"choose one of {list(ALPHA_LAWS)}")


def parse_controller(spec: str) -> tuple[str, str]:
    """Split a controller spec ``NAME`` or ``NAME:ALPHA`` (e.g. ``"qp:adaptive"``) into (name, alpha law).

    Raises:
        ConfigurationError: Unknown controller or alpha law, or an alpha law on a controller without a blend.
    """
    if not isinstance(spec, str):
        raise ConfigurationError("controller", spec, f"choose one of {list(CONTROLLERS)}")
    name, sep, alpha = spec.partition(":")
    if name not in CONTROLLERS:
        raise ConfigurationError("controller", spec, f"choose one of {list(CONTROLLERS)} (optionally NAME:ALPHA)")
    if not sep:
        return name, ALPHA_LAWS[0]
    if alpha not in ALPHA_LAWS:
        raise ConfigurationError("alpha", alpha, f"choose one of {list(ALPHA_LAWS)}")
    if name not in BLENDING:
        raise ConfigurationError("controller", spec, f"only {list(BLENDING)} take an alpha law")
    return name, alpha


def is_controller(spec: Any) -> bool:
    """True when ``spec`` is a valid controller spec (see :func:`parse_controller`)."""
    try:
        parse_controller(spec)
    except ConfigurationError:
        return False
    return True


def make_controller(name: str, robot: RobotModel) -> Any:
    """The controller behind a spec ``NAME[:ALPHA]``, NAME in :data:`CONTROLLERS` (imported lazily).

    ``ALPHA`` (:data:`ALPHA_LAWS`, default ``enes-book``) replaces ``EnesBookAlpha()`` below for the
    blending controllers (:data:`BLENDING`).

    * ``qp``: ``BlendedQPController(robot, alpha=EnesBookAlpha())``; ``qp:adaptive`` also turns a
      blocked forward command toward the nearest free heading (``deflection=ObstacleDeflection()``)
    * ``linear``: ``LinearBlendController(robot, alpha=EnesBookAlpha())`` (paper: all task components)
    * ``linear-angular``: ``LinearBlendController(..., variant="angular")`` (published code: yaw only)
    * ``linear-stop``: ``CollisionMonitorBlend(robot, alpha=EnesBookAlpha())``: the linear blend behind
      a Nav2-style collision monitor (:mod:`bsc_qp.baselines`)
    * ``operator-cbf``: ``OperatorCBFFilter(robot)``: the operator alone through the QP's barrier and limits
    * ``manual``: operator straight through, clipped (``ConstantAlpha(0.0)``; brakes without input)
    * ``autonomy``: agent only (``ConstantAlpha(1.0)``)

    Raises:
        ConfigurationError: Unknown name (the message lists the valid ones).
    """
    from ..arbitration import ConstantAlpha

    name, alpha_name = parse_controller(name)
    alpha = make_alpha(alpha_name)
    if name == "qp":
        from ..blend_qp import BlendedQPController

        deflection = None
        if alpha_name == "adaptive":
            from ..deflection import ObstacleDeflection

            deflection = ObstacleDeflection()
        return BlendedQPController(robot, alpha=alpha, deflection=deflection)
    if name == "linear-stop":
        from ..baselines import CollisionMonitorBlend

        return CollisionMonitorBlend(robot, alpha=alpha)
    if name == "operator-cbf":
        from ..baselines import OperatorCBFFilter

        return OperatorCBFFilter(robot)
    from ..linear_blend import LinearBlendController

    if name == "linear":
        return LinearBlendController(robot, alpha=alpha)
    if name == "linear-angular":
        return LinearBlendController(robot, alpha=alpha, variant="angular")
    if name == "manual":
        return LinearBlendController(robot, alpha=ConstantAlpha(0.0), on_operator_loss="brake")
    if name == "autonomy":
        return LinearBlendController(robot, alpha=ConstantAlpha(1.0))
    raise ConfigurationError("controller", name, f"choose one of {list(CONTROLLERS)}")
