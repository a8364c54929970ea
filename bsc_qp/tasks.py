r"""Tasks of the per-tick QP: quadratic costs over the task twist, one uniform shape.

The decision variable is :math:`x = (\xi, s)` with :math:`\xi = (\dot x,
\dot y, \dot\theta)` the world-frame task twist and :math:`s \ge 0` the slack
of the obstacle barrier rows. A **task** has ``compute_error(ctx, xi)`` and
``compute_qp_objective(ctx) -> (H, c)`` over :math:`\xi` (3 x 3 and 3), i.e.
the cost :math:`\tfrac12 \xi^T H \xi + c^T \xi` (up to a constant) of
:math:`\tfrac12 \|W^{1/2}(\xi - \xi_{ref})\|^2`. Weights are in
[cost] / [m/s]^2 for the linear components and [cost] / [rad/s]^2 for the yaw rate.

The constraints live in :mod:`bsc_qp.constraints` (one per file); their names
are re-exported here for code written against earlier versions.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ._checks import nonnegative, positive
from .constraints import (
    N_X,
    AccelerationLimits,
    NonholonomicConstraint,
    ObstacleBarrier,
    VelocityLimits,
)
from .constraints import Constraint as InequalityConstraint
from .context import TickContext
from .exceptions import ConfigurationError
from .kinematics import DifferentialDrive, RobotModel
from .types import wrap_angle

__all__ = [
    "TickContext",
    "Task",
    "BlendedPrimaryTask",
    "OperatorFidelityTask",
    "SmoothnessTask",
    "HeadingTask",
    "NonholonomicConstraint",
    "VelocityLimits",
    "InequalityConstraint",
    "AccelerationLimits",
    "ObstacleBarrier",
    "N_X",
]


def _weights3(name: str, weights: tuple[float, float, float] | float) -> np.ndarray:
    w = np.broadcast_to(np.asarray(weights, dtype=float), (3,)).copy()
    if not np.all(np.isfinite(w)) or np.any(w < 0.0):
        raise ConfigurationError(name, weights, "weights must be finite and >= 0")
    return w


class Task:
    """Base of the quadratic tasks: cost 1/2 ||W^(1/2) (xi - xi_ref)||^2.

    Attributes:
        weights: W's diagonal (3,).
        constant_hessian: True when H does not change from tick to tick (the
            controller then builds it once).
    """

    weights: np.ndarray
    constant_hessian: bool = True

    def reference(self, ctx: TickContext) -> np.ndarray:
        """The task-space reference xi_ref of this tick."""
        raise NotImplementedError

    def compute_error(self, ctx: TickContext, xi: np.ndarray) -> np.ndarray:
        """Residual xi - xi_ref (3,) [m/s, m/s, rad/s]."""
        return np.asarray(xi, dtype=float)[:3] - self.reference(ctx)

    def compute_cost(self, ctx: TickContext, xi: np.ndarray) -> float:
        """1/2 e^T W e for the residual e of ``xi``."""
        e = self.compute_error(ctx, xi)
        return 0.5 * float(e @ (self.weights * e))

    def compute_qp_objective(self, ctx: TickContext) -> tuple[np.ndarray, np.ndarray]:
        """(H, c) over xi with 1/2 xi^T H xi + c^T xi = cost + const."""
        ref = self.reference(ctx)
        return np.diag(self.weights), -self.weights * ref

    def add_qp_objective(self, ctx: TickContext, P: np.ndarray, q: np.ndarray) -> None:
        """Add this task's (H, c) to the top-left 3 x 3 block of ``P`` and to ``q[:3]`` in place."""
        H, c = self.compute_qp_objective(ctx)
        P[:3, :3] += H
        q[:3] += c

    def hessian(self, ctx: TickContext | None) -> np.ndarray:
        """H (3 x 3); ``ctx`` may be None when :attr:`constant_hessian`."""
        return np.diag(self.weights)


class BlendedPrimaryTask(Task):
    r"""Primary task: track the blended reference :math:`(1-\alpha)\dot p_u + \alpha \dot p_a`.

    Args:
        weights: (w_x, w_y, w_theta) in [cost]/[m/s]^2 and [cost]/[rad/s]^2.
            A zero weight leaves that component free (redundant) for the
            secondary tasks: ``(1, 1, 0)`` is a 2-D position-rate task that
            leaves the heading to a :class:`HeadingTask`.
    """

    def __init__(self, weights: tuple[float, float, float] | float = (1.0, 1.0, 0.5)) -> None:
        self.weights = _weights3("weights", weights)
        if not np.any(self.weights > 0):
            raise ConfigurationError("weights", weights, "the primary task needs at least one weight > 0")

    def reference(self, ctx: TickContext) -> np.ndarray:
        return ctx.xi_ref

    def write_gradient(self, ctx: TickContext, q: np.ndarray) -> None:
        """Generic: write c = -W xi_ref into ``q[:3]`` (the primary is the first task of the objective)."""
        np.multiply(-self.weights, ctx.xi_ref, out=q[:3])

    def bind_gradient(self, robot: RobotModel, q: np.ndarray) -> Callable[[TickContext], None]:
        """The gradient writer called every tick; for a differential drive xi_ref = (c v, s v, w)
        is written with scalars (the same numbers as :meth:`write_gradient`, tested)."""
        if not isinstance(robot, DifferentialDrive):
            return lambda ctx: self.write_gradient(ctx, q)
        wx, wy, wt = (float(w) for w in self.weights)

        def gradient_differential_drive(ctx: TickContext) -> None:
            ref = ctx.reference
            v = ref.v
            q[0] = -wx * ctx.cos * v
            q[1] = -wy * ctx.sin * v
            q[2] = -wt * ref.w

        return gradient_differential_drive


class OperatorFidelityTask(Task):
    """Secondary task: stay close to the operator's own command.

    Args:
        weights: (w_x, w_y, w_theta) [cost]/[m/s]^2, [cost]/[rad/s]^2.
    """

    def __init__(self, weights: tuple[float, float, float] | float = (1.0, 1.0, 0.5)) -> None:
        self.weights = _weights3("weights", weights)

    def reference(self, ctx: TickContext) -> np.ndarray:
        return ctx.xi_op


class SmoothnessTask(Task):
    """Secondary task: small change from the previous command, in actuator space.

    Cost 1/2 sum_k w_k (u_k - u_prev_k)^2 with u = K(theta) xi.

    Args:
        weight: w_k for every actuator component [cost]/[m/s]^2 or [cost]/[rad/s]^2.
    """

    constant_hessian = False

    def __init__(self, weight: float = 1.0) -> None:
        self.weight = nonnegative("weight", weight)
        self.weights = np.full(3, self.weight)

    def hessian(self, ctx: TickContext | None) -> np.ndarray:
        if ctx is None:
            raise ValueError("SmoothnessTask's Hessian depends on the heading: it needs the tick's context")
        K = ctx.K
        return self.weight * (K.T @ K)

    def reference(self, ctx: TickContext) -> np.ndarray:
        return ctx.robot.jacobian(ctx.pose.theta) @ ctx.u_prev

    def compute_cost(self, ctx: TickContext, xi: np.ndarray) -> float:
        du = ctx.K @ np.asarray(xi, dtype=float)[:3] - ctx.u_prev
        return 0.5 * self.weight * float(du @ du)

    def compute_qp_objective(self, ctx: TickContext) -> tuple[np.ndarray, np.ndarray]:
        K = ctx.K
        return self.weight * (K.T @ K), -self.weight * (K.T @ ctx.u_prev)


class HeadingTask(Task):
    """Secondary task: turn toward a desired heading.

    theta_dot_ref = gain * wrap(theta_des - theta), with theta_des the
    direction of travel of the blended reference (``mode="travel"``; no turn
    when it is slower than 1 mm/s) or the bearing of the goal (``mode="goal"``).
    This is what a redundant (:class:`~bsc_qp.kinematics.Omnidirectional`)
    base does with its free heading under a 2-D primary task.

    Args:
        mode: ``"travel"`` or ``"goal"``.
        gain: Proportional gain [1/s].
        weight: [cost]/[rad/s]^2.
    """

    def __init__(self, mode: str = "travel", gain: float = 2.0, weight: float = 1.0) -> None:
        if mode not in ("travel", "goal"):
            raise ConfigurationError("mode", mode, "choose 'travel' or 'goal'")
        self.mode = mode
        self.gain = positive("gain", gain)
        self.weights = np.array([0.0, 0.0, nonnegative("weight", weight)])

    def desired_heading(self, ctx: TickContext) -> float:
        """theta_des [rad] for this tick."""
        th = ctx.pose.theta
        if self.mode == "goal":
            if ctx.goal is None:
                return th
            dx, dy = ctx.goal[0] - ctx.pose.x, ctx.goal[1] - ctx.pose.y
            return th if math.hypot(dx, dy) < 1e-6 else math.atan2(dy, dx)
        vx, vy = ctx.xi_ref[0], ctx.xi_ref[1]
        return th if math.hypot(vx, vy) < 1e-3 else math.atan2(vy, vx)

    def reference(self, ctx: TickContext) -> np.ndarray:
        ref = ctx.xi_ref.copy()
        ref[2] = self.gain * wrap_angle(self.desired_heading(ctx) - ctx.pose.theta)
        return ref
