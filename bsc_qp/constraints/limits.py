"""Speed and wheel-speed limits of the robot model as QP rows."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..context import TickContext
from ..kinematics import RobotModel
from .base import ActuatorRows

__all__ = ["VelocityLimits"]


class VelocityLimits(ActuatorRows):
    """The model's speed and wheel-speed rows, G_u K(theta) xi <= h_u (constant h_u).

    Rows and labels come from :meth:`~bsc_qp.kinematics.RobotModel.velocity_rows`
    (e.g. ``v_max``, ``w_min``, ``wheel_r_max`` for a differential drive).
    """

    name = "velocity_limits"

    def labels(self, robot: RobotModel) -> tuple[str, ...]:
        return robot.velocity_rows()[2]

    def actuator_rows(self, robot: RobotModel) -> np.ndarray:
        return robot.velocity_rows()[0]

    def write_bounds(self, ctx: TickContext, h: np.ndarray) -> None:
        h[:] = ctx.robot.velocity_rows()[1]

    def bind_bounds(self, robot: RobotModel, h: np.ndarray) -> Callable[[TickContext], None] | None:
        h[:] = robot.velocity_rows()[1]  # constant: written once
        return None
