"""The controllers an episode can run, by name (:data:`CONTROLLERS`, :func:`make_controller`)."""

from __future__ import annotations

from typing import Any

from ..exceptions import ConfigurationError
from ..kinematics import RobotModel

__all__ = ["CONTROLLERS", "NO_AGENT", "make_controller"]

CONTROLLERS = ("qp", "linear", "linear-angular", "linear-stop", "operator-cbf", "manual", "autonomy")
#: Controllers that never use the agent (the simulator does not run it for them).
NO_AGENT = ("manual", "operator-cbf")


def make_controller(name: str, robot: RobotModel) -> Any:
    """The controller behind a name in :data:`CONTROLLERS` (imported lazily).

    * ``qp``: ``BlendedQPController(robot, alpha=EnesBookAlpha())``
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
    from ..arbitration import ConstantAlpha, EnesBookAlpha

    if name == "qp":
        from ..blend_qp import BlendedQPController

        return BlendedQPController(robot, alpha=EnesBookAlpha())
    if name == "linear-stop":
        from ..baselines import CollisionMonitorBlend

        return CollisionMonitorBlend(robot, alpha=EnesBookAlpha())
    if name == "operator-cbf":
        from ..baselines import OperatorCBFFilter

        return OperatorCBFFilter(robot)
    from ..linear_blend import LinearBlendController

    if name == "linear":
        return LinearBlendController(robot, alpha=EnesBookAlpha())
    if name == "linear-angular":
        return LinearBlendController(robot, alpha=EnesBookAlpha(), variant="angular")
    if name == "manual":
        return LinearBlendController(robot, alpha=ConstantAlpha(0.0), on_operator_loss="brake")
    if name == "autonomy":
        return LinearBlendController(robot, alpha=ConstantAlpha(1.0))
    raise ConfigurationError("controller", name, f"choose one of {list(CONTROLLERS)}")
