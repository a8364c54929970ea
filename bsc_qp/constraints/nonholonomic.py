"""The nonholonomic constraint of the robot model as QP equality rows."""

from __future__ import annotations

import numpy as np

from ..context import TickContext
from ..kinematics import DifferentialDrive, RobotModel
from .base import Constraint, FillReport, RowFiller

__all__ = ["NonholonomicConstraint"]


class NonholonomicConstraint(Constraint):
    """Equality rows A(theta) xi = b of the robot model (none for a holonomic base).

    A differential drive has one row, ``-sin(theta) x_dot + cos(theta) y_dot = 0``
    (no sideways motion); see :meth:`~bsc_qp.kinematics.RobotModel.equality_rows`.
    """

    equality = True
    name = "nonholonomic"

    def labels(self, robot: RobotModel) -> tuple[str, ...]:
        return tuple(f"nonholonomic_{i}" for i in range(robot.equality_rows(0.0)[0].shape[0]))

    def fill(self, ctx: TickContext, G: np.ndarray, h: np.ndarray) -> FillReport | None:
        A3, b = ctx.robot.equality_rows(ctx.pose.theta)
        G[:, :3] = A3
        G[:, 3] = 0.0
        h[:] = b
        return None

    def bind(self, robot: RobotModel, G: np.ndarray, h: np.ndarray) -> RowFiller:
        if not isinstance(robot, DifferentialDrive):
            return super().bind(robot, G, h)
        G[0, 2:] = 0.0
        h[0] = 0.0
        row = G[0]

        def fill_differential_drive(ctx: TickContext) -> FillReport | None:
            row[0] = -ctx.sin
            row[1] = ctx.cos
            return None

        return fill_differential_drive
