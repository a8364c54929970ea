r"""Tasks and constraints of the per-tick QP, each contributing pieces of one uniform shape.

The decision variable is :math:`x = (\xi, s)` with :math:`\xi = (\dot x,
\dot y, \dot\theta)` the world-frame task twist and :math:`s \ge 0` the slack
of the obstacle barrier rows. The QP of one tick is

.. math::
    \min_x \tfrac12 x^T P x + q^T x \quad \text{s.t.}\quad G x \le h,\ A x = b.

* A **task** has ``compute_error(ctx, xi)`` and ``compute_qp_objective(ctx) ->
  (H, c)`` over :math:`\xi` (3 x 3 and 3), i.e. the cost
  :math:`\tfrac12 \xi^T H \xi + c^T \xi` (up to a constant) of
  :math:`\tfrac12 \|W^{1/2}(\xi - \xi_{ref})\|^2`. Weights are in
  [cost] / [m/s]^2 for the linear components and [cost] / [rad/s]^2 for the yaw rate.
* A **constraint** has ``compute_qp_inequalities(ctx) -> (G, h, labels)`` or
  ``compute_qp_equalities(ctx) -> (A, b, labels)`` over :math:`x` (4 columns).
  Only finite rows are ever emitted; a constraint with nothing to say emits
  rows ``0 x <= 1`` so that the QP keeps a fixed shape (no re-allocation).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._checks import nonnegative, positive
from .exceptions import ConfigurationError
from .kinematics import RobotModel
from .types import Pose2D, wrap_angle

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

#: number of QP variables: (x_dot, y_dot, theta_dot, slack)
N_X = 4


@dataclass(slots=True)
class TickContext:
    """Everything the tasks and constraints of one tick may read.

    Attributes:
        robot: The robot model.
        pose: Pose estimate (odometry frame).
        K: Actuator map K(theta), u = K xi, shape (n_u, 3).
        u_op: Operator command as an actuator vector.
        u_ag: Agent command as an actuator vector.
        u_prev: Previous command (actuator vector), clamped into the speed limits.
        xi_op: Operator command as a world task twist.
        xi_ag: Agent command as a world task twist.
        xi_ref: Blended primary reference (1 - alpha) xi_op + alpha xi_ag.
        alpha: Agent authority in [0, 1].
        dt: Control period [s].
        goal: Goal (x, y) [m] in the pose's frame, or None.
        obstacles_in_robot: Obstacle points (N, 2) [m] in the robot frame.
        obstacle_dist: Their distances from the robot's centre [m] (computed if None).
        barrier_points: Set by :class:`ObstacleBarrier`: the points that got a row.
        centre_point_dropped: Set by :class:`ObstacleBarrier` when a point at the
            robot's centre (no direction to keep away from) got no row.
    """

    robot: RobotModel
    pose: Pose2D
    K: np.ndarray
    u_op: np.ndarray
    u_ag: np.ndarray
    u_prev: np.ndarray
    xi_op: np.ndarray
    xi_ag: np.ndarray
    xi_ref: np.ndarray
    alpha: float
    dt: float
    goal: np.ndarray | None
    obstacles_in_robot: np.ndarray
    obstacle_dist: np.ndarray | None = None
    barrier_points: np.ndarray | None = None
    centre_point_dropped: bool = False


def _weights3(name: str, weights: tuple[float, float, float] | float) -> np.ndarray:
    w = np.broadcast_to(np.asarray(weights, dtype=float), (3,)).copy()
    if not np.all(np.isfinite(w)) or np.any(w < 0.0):
        raise ConfigurationError(name, weights, "weights must be finite and >= 0")
    return w


class Task:
    """Base of the quadratic tasks: cost 1/2 ||W^(1/2) (xi - xi_ref)||^2."""

    weights: np.ndarray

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

    def add_qp_objective(self, ctx: TickContext, P: np.ndarray, q: np.ndarray) -> None:
        w, ref = self.weights, ctx.xi_ref
        P[0, 0] += w[0]
        P[1, 1] += w[1]
        P[2, 2] += w[2]
        q[:3] -= w * ref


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

    def __init__(self, weight: float = 1.0) -> None:
        self.weight = nonnegative("weight", weight)
        self.weights = np.full(3, self.weight)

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


# ----------------------------------------------------------------- constraints
class InequalityConstraint:
    """Base of the inequality constraints: a fixed number of rows ``G x <= h`` per tick."""

    def n_rows(self, robot: RobotModel) -> int:
        """Rows this constraint emits for ``robot`` (the same every tick)."""
        raise NotImplementedError

    def labels(self, robot: RobotModel) -> tuple[str, ...]:
        """Name of each row."""
        raise NotImplementedError

    def fill_qp_inequalities(self, ctx: TickContext, G: np.ndarray, h: np.ndarray) -> None:
        """Write the rows into ``G`` (n_rows x 4, all zero on entry... or holding last tick's rows) and ``h``."""
        raise NotImplementedError

    def compute_qp_inequalities(self, ctx: TickContext) -> tuple[np.ndarray, np.ndarray, tuple[str, ...]]:
        """(G, h, labels) of this tick as new arrays."""
        m = self.n_rows(ctx.robot)
        G, h = np.zeros((m, N_X)), np.zeros(m)
        self.fill_qp_inequalities(ctx, G, h)
        return G, h, self.labels(ctx.robot)


class NonholonomicConstraint:
    """Equality rows A(theta) xi = 0 of the robot model (none for a holonomic base)."""

    def compute_qp_equalities(self, ctx: TickContext) -> tuple[np.ndarray, np.ndarray, tuple[str, ...]]:
        A3, b = ctx.robot.equality_rows(ctx.pose.theta)
        A = np.zeros((A3.shape[0], N_X))
        A[:, :3] = A3
        return A, b, tuple(f"nonholonomic_{i}" for i in range(A3.shape[0]))


class VelocityLimits(InequalityConstraint):
    """Speed and wheel-speed rows of the model, G_u K(theta) xi <= h_u."""

    def n_rows(self, robot: RobotModel) -> int:
        return robot.velocity_rows()[0].shape[0]

    def labels(self, robot: RobotModel) -> tuple[str, ...]:
        return robot.velocity_rows()[2]

    def fill_qp_inequalities(self, ctx: TickContext, G: np.ndarray, h: np.ndarray) -> None:
        Gu, hu, _ = ctx.robot.velocity_rows()
        np.matmul(Gu, ctx.K, out=G[:, :3])
        G[:, 3] = 0.0
        h[:] = hu


class AccelerationLimits(InequalityConstraint):
    """Rows |K(theta) xi - u_prev| <= a_max dt."""

    def n_rows(self, robot: RobotModel) -> int:
        return 2 * robot.n_u

    def labels(self, robot: RobotModel) -> tuple[str, ...]:
        return robot.acceleration_rows(np.zeros(robot.n_u), 1.0)[2]

    def fill_qp_inequalities(self, ctx: TickContext, G: np.ndarray, h: np.ndarray) -> None:
        n = ctx.robot.n_u
        K = ctx.K
        G[:n, :3] = K
        np.negative(K, out=G[n:, :3])
        G[:, 3] = 0.0
        step = ctx.robot.accel_bounds() * ctx.dt
        np.add(ctx.u_prev, step, out=h[:n])
        np.subtract(step, ctx.u_prev, out=h[n:])


class _Flag:
    __slots__ = ("centre_point_dropped",)

    def __init__(self) -> None:
        self.centre_point_dropped = False


class ObstacleBarrier(InequalityConstraint):
    r"""Discrete-time control-barrier half-planes from obstacle points in the robot frame.

    For an obstacle point :math:`p_i` (robot frame) the barrier is the gap
    :math:`h_i = \|p_i\| - r - \delta` between the footprint (radius r) plus
    the safety distance :math:`\delta` and the point. Asking
    :math:`h_i(k+1) \ge (1-\gamma) h_i(k)` with the one-tick straight-line
    motion :math:`\Delta = dt\, v_b` of the footprint's centre, and using
    :math:`\|p - \Delta\| \ge n^T (p - \Delta)` (:math:`n = p/\|p\|`, which
    makes the row conservative), gives the linear row

    .. math:: (R(\theta) n_i)^T (\dot x, \dot y) - s \le \gamma\, h_i / dt,

    with :math:`\gamma = \min(1, \lambda\, dt)` for the decay rate
    :math:`\lambda` and one shared slack :math:`s \ge 0`, penalised by
    ``slack_linear`` s + 1/2 ``slack_quadratic`` s^2, so a tight scene still has
    a defined answer (the exact-penalty linear term keeps :math:`s = 0`
    whenever the rows can hold together with the hard limits).

    Rotation does not move a circular footprint centred on the rotation axis,
    so the yaw rate does not enter. To keep a fixed QP shape, at most
    ``max_points`` rows are emitted: the nearest point in each of
    ``max_points`` equal angular sectors, among points whose gap is below
    ``influence_m`` (all of them, in input order, when there are no more than
    ``max_points``); unused rows are ``0 x <= 1``.

    Args:
        safety_distance_m: delta [m], kept between footprint and obstacles.
        decay_rate_per_s: lambda [1/s]; larger lets the robot approach faster.
            None (default) picks ``0.9 * max_linear_accel / max_linear`` of the
            robot: along the barrier's profile v = lambda h the needed
            deceleration is lambda v, so this is the fastest rate that the
            acceleration limit can follow from top speed (10 % margin). A larger
            rate makes the hard acceleration rows win over the barrier and the
            slack absorb the difference.
        max_points: Number of barrier rows (sectors).
        influence_m: Points whose gap exceeds this [m] emit no row.
        slack_linear: Linear slack penalty [cost]/[m/s].
        slack_quadratic: Quadratic slack penalty [cost]/[m/s]^2.
    """

    def __init__(
        self,
        safety_distance_m: float = 0.05,
        decay_rate_per_s: float | None = None,
        max_points: int = 16,
        influence_m: float = 1.5,
        slack_linear: float = 1.0e3,
        slack_quadratic: float = 1.0e2,
    ) -> None:
        if isinstance(max_points, bool) or not isinstance(max_points, (int, np.integer)) or max_points < 1:
            raise ConfigurationError("max_points", max_points, "must be an int >= 1")
        self.safety_distance_m = nonnegative("safety_distance_m", safety_distance_m)
        self.influence_m = nonnegative("influence_m", influence_m)
        self.decay_rate_per_s = None if decay_rate_per_s is None else positive("decay_rate_per_s", decay_rate_per_s)
        self.slack_linear = positive("slack_linear", slack_linear)
        self.slack_quadratic = positive("slack_quadratic", slack_quadratic)
        self.max_points = int(max_points)
        self._labels = tuple(f"obstacle_{k}" for k in range(max_points)) + ("slack_nonneg",)

    def decay_rate(self, robot: RobotModel) -> float:
        """lambda [1/s] used with this robot."""
        if self.decay_rate_per_s is not None:
            return self.decay_rate_per_s
        return 0.9 * robot.max_linear_accel / robot.max_linear

    def n_rows(self, robot: RobotModel | None = None) -> int:
        """Rows emitted per tick (barrier rows plus the slack's sign row)."""
        return self.max_points + 1

    def labels(self, robot: RobotModel | None = None) -> tuple[str, ...]:
        return self._labels

    def select_points(self, obstacles_in_robot: np.ndarray, radius: float) -> np.ndarray:
        """Points that get a row: nearest per angular sector within the influence range, (M, 2)."""
        return self._select(obstacles_in_robot, radius)[0]

    def _select(
        self, pts: np.ndarray, radius: float, dist: np.ndarray | None = None, flag: _Flag | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        if pts.shape[0] == 0:
            return pts, np.zeros(0)
        if dist is None:
            dist = np.sqrt(pts[:, 0] * pts[:, 0] + pts[:, 1] * pts[:, 1])
        reach = radius + self.safety_distance_m + self.influence_m
        dmin = float(dist.min())
        if not (dmin > 1e-9 and dist.max() <= reach):
            if dmin <= 1e-9 and flag is not None:
                flag.centre_point_dropped = True
            keep = (dist > 1e-9) & (dist <= reach)
            pts, dist = pts[keep], dist[keep]
        if pts.shape[0] <= self.max_points:
            return pts, dist
        ang = np.arctan2(pts[:, 1], pts[:, 0])
        scale = self.max_points / (2.0 * math.pi)
        sector = np.minimum(((ang + math.pi) * scale).astype(np.int64), self.max_points - 1)
        # sort by (sector, distance) with one float key; distances are below the
        # influence range, so sector * (range + 1) + distance keeps sectors apart
        span = radius + self.safety_distance_m + self.influence_m + 1.0
        order = np.argsort(sector * span + dist, kind="stable")
        ss = sector[order]
        first = np.empty(ss.shape[0], dtype=bool)
        first[0] = True
        np.not_equal(ss[1:], ss[:-1], out=first[1:])
        chosen = order[first]
        return pts[chosen], dist[chosen]

    def fill_qp_inequalities(self, ctx: TickContext, G: np.ndarray, h: np.ndarray) -> None:
        pts, dropped = self.fill_rows(
            G, h, ctx.obstacles_in_robot, ctx.obstacle_dist, ctx.pose.theta, ctx.dt, ctx.robot
        )
        ctx.barrier_points = pts
        ctx.centre_point_dropped = dropped

    def fill_rows(
        self,
        G: np.ndarray,
        h: np.ndarray,
        obstacles_in_robot: np.ndarray,
        obstacle_dist: np.ndarray | None,
        theta: float,
        dt: float,
        robot: RobotModel,
    ) -> tuple[np.ndarray, bool]:
        """Write the rows into ``G`` (n_rows x 4) and ``h``; return the points used and
        whether a point at the robot's centre had to be dropped."""
        m = self.max_points
        G.fill(0.0)
        h.fill(1.0)
        flag = _Flag()
        pts, dist = self._select(obstacles_in_robot, robot.radius, obstacle_dist, flag)
        k = pts.shape[0]
        if k:
            c, s = math.cos(theta), math.sin(theta)
            # unit normals rotated into the world frame: R(theta) p / |p|
            inv = 1.0 / dist
            np.matmul(pts * inv[:, None], np.array([[c, s], [-s, c]]), out=G[:k, :2])
            G[:k, 3] = -1.0
            gamma = min(1.0, self.decay_rate(robot) * dt)
            np.multiply(dist - (robot.radius + self.safety_distance_m), gamma / dt, out=h[:k])
        G[m, 3] = -1.0
        h[m] = 0.0
        return pts, flag.centre_point_dropped
