"""Acceleration limits as QP rows: |u - u_prev| <= a_max dt."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..context import TickContext
from ..kinematics import DifferentialDrive, RobotModel
from .base import ActuatorRows

__all__ = ["AccelerationLimits"]


class AccelerationLimits(ActuatorRows):
    """Rows u - u_prev <= a_max dt and u_prev - u <= a_max dt, u = K(theta) xi.

    a_max dt is the tick's ``ctx.accel_step`` (computed once per tick). Labels
    ``accel_max_v``, ..., ``accel_min_w``.
    """

    name = "acceleration_limits"

    def labels(self, robot: RobotModel) -> tuple[str, ...]:
        return robot.acceleration_rows(np.zeros(robot.n_u), 1.0)[2]

    def actuator_rows(self, robot: RobotModel) -> np.ndarray:
        n = robot.n_u
        return np.vstack((np.eye(n), -np.eye(n)))

    def write_bounds(self, ctx: TickContext, h: np.ndarray) -> None:
        n = ctx.robot.n_u
        step = np.asarray(ctx.accel_step)
        np.add(ctx.u_prev, step, out=h[:n])
        np.subtract(step, ctx.u_prev, out=h[n:])

    def bind_bounds(self, robot: RobotModel, h: np.ndarray) -> Callable[[TickContext], None] | None:
        if not isinstance(robot, DifferentialDrive):
            return super().bind_bounds(robot, h)

        def bounds_differential_drive(ctx: TickContext) -> None:
            pv, pw = ctx.u_prev.tolist()
            av, aw = ctx.accel_step
            h[0] = pv + av
            h[1] = pw + aw
            h[2] = av - pv
            h[3] = aw - pw

        return bounds_differential_drive
