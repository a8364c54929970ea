r"""BlendedQPController: the blend of operator and agent as the primary task of a per-tick QP.

Each tick (see :mod:`bsc_qp.tasks` for the pieces):

1. the alpha law gives the agent's authority :math:`\alpha`;
2. the blended reference :math:`\xi_{ref} = (1-\alpha) J u_{op} + \alpha J u_{ag}`
   becomes the primary task;
3. primary task, secondary tasks, nonholonomic equality, speed / wheel-speed /
   acceleration rows and obstacle barrier rows form one QP over
   :math:`x = (\dot x, \dot y, \dot\theta, s)`;
4. the backend solves it; the answer is mapped to actuator rates
   :math:`u = K(\theta)\xi` and returned as a body :class:`~bsc_qp.types.Twist`.

Priority between primary and secondary tasks:

* ``priority="strict"`` (**default**): lexicographic. Stage 1 solves the
  primary task (and the slack) alone; stage 2 optimises the secondary tasks
  only inside the primary's optimal set, by parametrising
  :math:`\xi = \xi^* + N z` with N the null space of the primary's weighted
  rows and the equality rows. With a full-rank primary (all three weights
  > 0) the optimal set is a single point and stage 2 is skipped. Default
  because a weighted sum silently trades the blended command against the
  secondaries ("priorities" that are not), and because with DAQP the extra
  stage costs only a few microseconds.
* ``priority="weighted"``: one QP with the sum of all task costs; the
  secondaries' weights then set the trade-off directly (default secondary
  weights are 1e-2 of the primary's, i.e. a ratio of 100).

Failure policy: a backend failure, an infeasible QP or an answer that breaks
the limits gives the braking command (within the acceleration limits), flagged
with ``fallback=True`` and the backend's status. Never NaN, never beyond limits.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from .arbitration import AlphaLaw
from .backends import QPBackend, make_backend
from .controller import ControlResult, SharedController, _BadInput
from .exceptions import ConfigurationError, InvalidInput, SolverFailure
from .kinematics import DifferentialDrive, RobotModel
from .tasks import (
    N_X,
    AccelerationLimits,
    BlendedPrimaryTask,
    ObstacleBarrier,
    OperatorFidelityTask,
    SmoothnessTask,
    Task,
    TickContext,
    VelocityLimits,
)
from .types import Pose2D, Twist

__all__ = ["BlendedQPController", "QPProblem"]

_REG = 1e-9  # Tikhonov term on the QP's Hessian so it is positive definite [cost]/[m/s]^2
_ACTIVE_TOL = 1e-7  # a row is reported active when h - G x <= this


@dataclass
class QPProblem:
    """One tick's QP: min 1/2 x'Px + q'x s.t. G x <= h, A x = b, x = (x_dot, y_dot, theta_dot, slack).

    Attributes:
        P, q, G, h, A, b: The QP data (dense numpy arrays).
        ineq_labels: Name of each row of G.
        eq_labels: Name of each row of A.
        context: The tick's :class:`~bsc_qp.tasks.TickContext`.
    """

    P: np.ndarray
    q: np.ndarray
    G: np.ndarray
    h: np.ndarray
    A: np.ndarray
    b: np.ndarray
    ineq_labels: tuple[str, ...]
    eq_labels: tuple[str, ...]
    context: TickContext | None = field(default=None, repr=False)

    def to_qpsolvers(self) -> Any:
        """The same problem as a ``qpsolvers.Problem`` (e.g. to ``.save()`` or solve elsewhere)."""
        import qpsolvers

        return qpsolvers.Problem(self.P, self.q, self.G, self.h, self.A, self.b)

    def save(self, path: str | Path) -> None:
        """Write the QP data to a ``.npz`` file (labels included)."""
        np.savez(
            path,
            P=self.P,
            q=self.q,
            G=self.G,
            h=self.h,
            A=self.A,
            b=self.b,
            ineq_labels=np.array(self.ineq_labels),
            eq_labels=np.array(self.eq_labels),
        )

    @classmethod
    def load(cls, path: str | Path) -> QPProblem:
        """Read a problem written by :meth:`save`."""
        with np.load(path) as d:
            return cls(
                d["P"], d["q"], d["G"], d["h"], d["A"], d["b"], tuple(d["ineq_labels"]), tuple(d["eq_labels"])
            )

    def max_violation(self, x: np.ndarray) -> float:
        """Largest violation of any row at ``x`` (0 when feasible)."""
        v = float(np.max(self.G @ x - self.h, initial=0.0))
        if self.A.shape[0]:
            v = max(v, float(np.max(np.abs(self.A @ x - self.b))))
        return max(v, 0.0)

    def objective(self, x: np.ndarray) -> float:
        """1/2 x'Px + q'x."""
        return 0.5 * float(x @ self.P @ x) + float(self.q @ x)


class BlendedQPController(SharedController):
    """Blended shared control as a per-tick QP.

    Args:
        robot: Kinematic model with limits (e.g. ``DifferentialDrive.turtlebot2()``).
        alpha: Alpha law (agent authority), callable or constant; default
            ``EnesBookAlpha()`` with the paper's constants.
        primary: The primary task (default :class:`~bsc_qp.tasks.BlendedPrimaryTask`).
        secondary: Secondary tasks (default operator fidelity and smoothness,
            each at 1e-2 of the primary's weights).
        priority: ``"strict"`` (default, lexicographic) or ``"weighted"``.
        obstacle_barrier: Barrier rows (default ``ObstacleBarrier()``), or None to ignore obstacles.
        backend: ``"daqp"`` (default), ``"osqp"``, ``"qpsolvers:NAME"``, or a
            :class:`~bsc_qp.backends.QPBackend` instance.
        backend_options: Keyword settings passed to the backend's constructor.
        **kwargs: ``strict``, ``operator_timeout_s``, ``autonomy_timeout_s``,
            ``on_operator_loss`` (see :class:`~bsc_qp.controller.SharedController`).

    Raises:
        ConfigurationError: A bad parameter; :class:`~bsc_qp.exceptions.UnknownBackend`
            for a backend that is unknown or not installed.
    """

    def __init__(
        self,
        robot: RobotModel,
        alpha: AlphaLaw | float | None = None,
        *,
        primary: BlendedPrimaryTask | None = None,
        secondary: Sequence[Task] | None = None,
        priority: Literal["strict", "weighted"] = "strict",
        obstacle_barrier: ObstacleBarrier | None | Literal["default"] = "default",
        backend: str | QPBackend = "daqp",
        backend_options: dict[str, Any] | None = None,
        **kwargs: Any,
    ) -> None:
        super().__init__(robot, alpha, **kwargs)
        if priority not in ("strict", "weighted"):
            raise ConfigurationError("priority", priority, "choose 'strict' or 'weighted'")
        self.priority = priority
        self.primary = primary if primary is not None else BlendedPrimaryTask()
        if secondary is None:
            secondary = (OperatorFidelityTask((1e-2, 1e-2, 5e-3)), SmoothnessTask(1e-2))
        self.secondary = tuple(secondary)
        for t in self.secondary:
            if not isinstance(t, Task):
                raise ConfigurationError("secondary", t, "expected Task instances")
        if isinstance(obstacle_barrier, str) and obstacle_barrier == "default":
            obstacle_barrier = ObstacleBarrier()
        if obstacle_barrier is not None and not isinstance(obstacle_barrier, ObstacleBarrier):
            raise ConfigurationError("obstacle_barrier", obstacle_barrier, "expected an ObstacleBarrier or None")
        self.obstacle_barrier = obstacle_barrier
        self.backend_name = backend if isinstance(backend, str) else backend.name
        self._backend = make_backend(backend, **(backend_options or {}))
        # stage 2 has its own shape, so it gets its own (persistent) backend instance
        self._backend2 = (
            make_backend(backend, **(backend_options or {})) if isinstance(backend, str) else copy.deepcopy(backend)
        )
        # equality rows: the robot model's nonholonomic rows (tasks.NonholonomicConstraint)
        self._inequalities: tuple[Any, ...] = (VelocityLimits(), AccelerationLimits())
        if obstacle_barrier is not None:
            self._inequalities += (obstacle_barrier,)
        self._diff_drive = isinstance(robot, DifferentialDrive)
        self._free = self.primary.weights == 0.0
        self._needs_stage2 = priority == "strict" and bool(np.any(self._free)) and len(self.secondary) > 0
        # one fixed-shape buffer set, reused every tick
        me = robot.equality_rows(0.0)[0].shape[0]
        self._row_slices: list[tuple[Any, slice]] = []
        labels: list[str] = []
        mi = 0
        for con in self._inequalities:
            k = con.n_rows(robot)
            self._row_slices.append((con, slice(mi, mi + k)))
            labels.extend(con.labels(robot))
            mi += k
        self._P = np.zeros((N_X, N_X))
        self._q = np.zeros(N_X)
        # equality rows first, then the inequality rows, in one stacked buffer (DAQP's layout,
        # so the default backend reads them without a copy); A, b, G, h are views into it
        self._M = np.zeros((me + mi, N_X))
        self._upper = np.zeros(me + mi)
        self._lower = np.full(me + mi, -1e30)
        self._A, self._G = self._M[:me], self._M[me:]
        self._b, self._h = self._upper[:me], self._upper[me:]
        # fast path for the default limit rows: one product G_u K for speed, wheel and acceleration rows
        self._fast_limits = (
            len(self._inequalities) >= 2
            and type(self._inequalities[0]) is VelocityLimits
            and type(self._inequalities[1]) is AccelerationLimits
        )
        Gu_vel, hu_vel, _ = robot.velocity_rows()
        n_u = robot.n_u
        self._n_vel = Gu_vel.shape[0]
        self._Gu_limits = np.vstack((Gu_vel, np.eye(n_u), -np.eye(n_u)))
        if self._fast_limits:
            self._h[: self._n_vel] = hu_vel  # constant
        self._ineq_labels: tuple[str, ...] = tuple(labels)
        self._eq_labels: tuple[str, ...] = tuple(f"nonholonomic_{i}" for i in range(me))
        self._slack_row = labels.index("slack_nonneg") if "slack_nonneg" in labels else -1
        self.fail_next_solve = False  # test hook: the next solve reports a backend failure
        # Fast path for the default configuration (differential drive, default primary and limit rows,
        # nothing for the secondaries to do): the same rows as _assemble, written with scalars and
        # two vector products; tests check both paths give the same answer.
        barrier_ok = obstacle_barrier is None or type(obstacle_barrier) is ObstacleBarrier
        self.use_fast_path = (
            self._diff_drive
            and self._fast_limits
            and type(self.primary) is BlendedPrimaryTask
            and not self._needs_stage2
            and (priority == "strict" or not self.secondary)
            and barrier_ok
            and len(self._inequalities) == (2 if obstacle_barrier is None else 3)
        )
        if self.use_fast_path:
            n_lim = self._n_vel + 2 * robot.n_u
            self._Gu_col0 = self._Gu_limits[:, 0].copy()
            self._G[:n_lim, 2] = self._Gu_limits[:, 1]  # constant column (yaw rate)
            self._G[:n_lim, 3] = 0.0
            self._G_col0 = self._G[:n_lim, 0]
            self._G_col1 = self._G[:n_lim, 1]
            self._w_primary = tuple(float(w) for w in self.primary.weights)
            self._P_fast = np.diag([*(w + _REG for w in self._w_primary), 0.0])
            self._P_fast[3, 3] = obstacle_barrier.slack_quadratic if obstacle_barrier is not None else 1.0
            self._q[3] = obstacle_barrier.slack_linear if obstacle_barrier is not None else 0.0
            self._barrier_rows = self._row_slices[2][1] if obstacle_barrier is not None else None

    # ------------------------------------------------------------------ QP
    def _context(
        self,
        pose: Pose2D,
        operator: Twist,
        autonomy: Twist,
        goal: np.ndarray | None,
        obstacles_in_robot: np.ndarray,
        dt: float,
        alpha: float,
    ) -> TickContext:
        robot = self.robot
        J = robot.jacobian(pose.theta)
        u_op = robot.twist_to_u(operator)
        u_ag = robot.twist_to_u(autonomy)
        xi_op = J @ u_op
        xi_ag = J @ u_ag
        return TickContext(
            robot=robot,
            pose=pose,
            K=robot.actuator_map(pose.theta),
            u_op=u_op,
            u_ag=u_ag,
            u_prev=self._u_prev,  # always within the speed limits: reset() clamps, step() stores limited commands
            xi_op=xi_op,
            xi_ag=xi_ag,
            xi_ref=(1.0 - alpha) * xi_op + alpha * xi_ag,
            alpha=alpha,
            dt=dt,
            goal=goal,
            obstacles_in_robot=obstacles_in_robot,
        )

    def _assemble(self, ctx: TickContext) -> None:
        """Fill the preallocated P, q, G, h, A, b of stage 1 in place."""
        P, q = self._P, self._q
        P.fill(0.0)
        q.fill(0.0)
        self.primary.add_qp_objective(ctx, P, q)
        if self.priority == "weighted":
            for task in self.secondary:
                task.add_qp_objective(ctx, P, q)
        P[0, 0] += _REG
        P[1, 1] += _REG
        P[2, 2] += _REG
        barrier = self.obstacle_barrier
        P[3, 3] = barrier.slack_quadratic if barrier is not None else 1.0
        q[3] = barrier.slack_linear if barrier is not None else 0.0
        G, h = self._G, self._h
        slices = self._row_slices
        if self._fast_limits:
            nv, n_u = self._n_vel, self.robot.n_u
            end = nv + 2 * n_u
            np.matmul(self._Gu_limits, ctx.K, out=G[:end, :3])
            step = self.robot.accel_bounds() * ctx.dt
            np.add(ctx.u_prev, step, out=h[nv : nv + n_u])
            np.subtract(step, ctx.u_prev, out=h[nv + n_u : end])
            slices = slices[2:]
        for con, rows in slices:
            con.fill_qp_inequalities(ctx, G[rows], h[rows])
        if self._A.shape[0]:
            A3, b = self.robot.equality_rows(ctx.pose.theta)
            self._A[:, :3] = A3
            self._b[:] = b
            self._lower[: b.shape[0]] = b

    def build_qp(
        self,
        pose: Pose2D,
        operator: Twist,
        autonomy: Twist,
        goal: tuple[float, float] | np.ndarray | None,
        obstacles: np.ndarray | None,
        dt: float,
        alpha: float | None = None,
    ) -> QPProblem:
        """The stage-1 QP this controller would solve for these inputs (copies; state unchanged).

        Args:
            pose, operator, autonomy, goal, obstacles, dt: As for :meth:`step`.
            alpha: Agent authority to use; by default the alpha law's value.

        Returns:
            The :class:`QPProblem` (with its :class:`~bsc_qp.tasks.TickContext`).

        Raises:
            InvalidInput: On malformed input (``build_qp`` never falls back).
        """
        try:
            pose, op, ag, g, obs, dtf, _, _ = self._check(pose, operator, autonomy, goal, obstacles, dt, 0.0, 0.0)
        except _BadInput as bad:
            raise InvalidInput(bad.field, bad.value, bad.problem) from None
        if op is None or ag is None:
            raise InvalidInput("operator" if op is None else "autonomy", None, "build_qp needs both commands")
        if alpha is None:
            from .arbitration import AlphaContext, clip_alpha

            d = math.hypot(g[0] - pose.x, g[1] - pose.y) if g is not None else math.inf
            alpha = clip_alpha(float(self.alpha_law(AlphaContext(d, op, ag, self._clearance(obs), dtf))))
        ctx = self._context(pose, op, ag, g, obs, dtf, float(alpha))
        self._assemble(ctx)
        return QPProblem(
            self._P.copy(),
            self._q.copy(),
            self._G.copy(),
            self._h.copy(),
            self._A.copy(),
            self._b.copy(),
            self._ineq_labels,
            self._eq_labels,
            ctx,
        )

    def solve_problem(self, problem: QPProblem, raise_on_failure: bool = False) -> tuple[np.ndarray | None, str]:
        """Solve a :class:`QPProblem` with this controller's backend (stage 1 only).

        Raises:
            SolverFailure: When ``raise_on_failure`` and the backend gives no answer.
        """
        x, status, _ = self._backend.solve(problem.P, problem.q, problem.G, problem.h, problem.A, problem.b)
        if x is None and raise_on_failure:
            raise SolverFailure(status, problem)
        return x, status

    def _stage2(self, ctx: TickContext, x1: np.ndarray) -> tuple[np.ndarray, str, float]:
        """Secondary tasks inside the primary's optimal set: xi = xi* + N z, slack fixed."""
        rows = [np.eye(3)[i] for i in range(3) if not self._free[i]]
        if self._A.shape[0]:
            rows.extend(self._A[:, :3])
        F = np.array(rows)
        _, sv, vt = np.linalg.svd(F)
        rank = int(np.sum(sv > 1e-9))
        N = vt[rank:].T  # (3, k) null space
        k = N.shape[1]
        if k == 0:
            return x1, "stage2_skipped", 0.0
        xi_star = x1[:3]
        P = np.zeros((k, k))
        q = np.zeros(k)
        for task in self.secondary:
            H, c = task.compute_qp_objective(ctx)
            P += N.T @ H @ N
            q += N.T @ (H @ xi_star + c)
        P += _REG * np.eye(k)
        G3 = self._G[:, :3]
        G = G3 @ N
        h = self._h - G3 @ xi_star - self._G[:, 3] * x1[3]
        h = np.maximum(h, 0.0)  # z = 0 (the stage-1 answer) is feasible by construction
        try:
            z, status, t = self._backend2.solve(P, q, G, h, np.zeros((0, k)), np.zeros(0))
        except Exception as exc:  # keep the stage-1 answer
            z, status, t = None, f"raised {exc!r}", 0.0
        if z is None:
            return x1, f"stage2_{status}", t
        x = x1.copy()
        x[:3] = xi_star + N @ z
        return x, status, t

    def _assemble_fast(
        self,
        pose: Pose2D,
        operator: Twist,
        autonomy: Twist,
        obstacles_in_robot: np.ndarray,
        dt: float,
        alpha: float,
        obstacle_dist: np.ndarray | None,
    ) -> tuple[np.ndarray, None, bool, Twist]:
        """Fill q, G, h, A of the default configuration in place (same rows as :meth:`_assemble`)."""
        robot = self.robot
        c, s = math.cos(pose.theta), math.sin(pose.theta)
        a1 = 1.0 - alpha
        v_ref = a1 * operator.v + alpha * autonomy.v
        w_ref = a1 * operator.w + alpha * autonomy.w
        wx, wy, wt = self._w_primary
        q = self._q
        q[0] = -wx * c * v_ref
        q[1] = -wy * s * v_ref
        q[2] = -wt * w_ref
        np.multiply(self._Gu_col0, c, out=self._G_col0)
        np.multiply(self._Gu_col0, s, out=self._G_col1)
        pv, pw = self._u_prev.tolist()
        av, aw = robot.max_linear_accel * dt, robot.max_angular_accel * dt
        h, nv = self._h, self._n_vel
        h[nv] = pv + av
        h[nv + 1] = pw + aw
        h[nv + 2] = av - pv
        h[nv + 3] = aw - pw
        dropped = False
        if self._barrier_rows is not None:
            assert self.obstacle_barrier is not None
            rows = self._barrier_rows
            _, dropped = self.obstacle_barrier.fill_rows(
                self._G[rows], h[rows], obstacles_in_robot, obstacle_dist, pose.theta, dt, robot
            )
        A = self._A
        A[0, 0] = -s
        A[0, 1] = c
        return self._P_fast, None, dropped, Twist(v_ref, w_ref)

    def _brake_result(
        self, dt: float, alpha: float, status: str, reason: str, ref: Twist, t_solve: float, stages: int
    ) -> ControlResult:
        """The flagged braking fallback of a failed solve."""
        u = self.robot.brake(self._u_prev, dt)
        return ControlResult(
            command=self.robot.u_to_twist(u),
            alpha=alpha,
            fallback=True,
            status=status,
            reason=reason,
            reference=ref,
            solve_time_s=t_solve,
            stage=stages,
        )

    def _compute(
        self,
        pose: Pose2D,
        operator: Twist,
        autonomy: Twist,
        goal: np.ndarray | None,
        obstacles_in_robot: np.ndarray,
        dt: float,
        alpha: float,
        obstacle_dist: np.ndarray | None = None,
    ) -> ControlResult:
        robot = self.robot
        if self.use_fast_path:
            P, ctx, centre_dropped, ref = self._assemble_fast(pose, operator, autonomy, obstacles_in_robot, dt, alpha,
                                                              obstacle_dist)
        else:
            ctx = self._context(pose, operator, autonomy, goal, obstacles_in_robot, dt, alpha)
            ctx.obstacle_dist = obstacle_dist
            self._assemble(ctx)
            P, centre_dropped = self._P, ctx.centre_point_dropped
            ref = robot.u_to_twist((1.0 - alpha) * ctx.u_op + alpha * ctx.u_ag)
        u_prev = self._u_prev
        if self.fail_next_solve:
            self.fail_next_solve = False
            x, status, t_solve = None, "injected_failure", 0.0
        else:
            try:
                x, status, t_solve = self._backend.solve_stacked(
                    P, self._q, self._M, self._upper, self._lower, self._A.shape[0]
                )
            except Exception as exc:  # a backend bug must not stop the robot loop
                x, status, t_solve = None, f"backend raised {exc!r}", 0.0
        stages = 1
        if x is not None and self._needs_stage2:
            assert ctx is not None
            x, status2, t2 = self._stage2(ctx, x)
            t_solve += t2
            stages = 2
            if status2 not in ("optimal",):
                status = f"{status}; {status2}"
        if x is None or not all(map(math.isfinite, x.tolist())):
            return self._brake_result(
                dt, alpha, "solver_failed", f"QP backend {self.backend_name!r}: {status}", ref, t_solve, stages
            )
        xl = x.tolist()
        if self._diff_drive:
            # u = K(theta) xi and the nonholonomic residual, in scalars (cheaper than numpy here)
            c, s = math.cos(pose.theta), math.sin(pose.theta)
            u = np.array([c * xl[0] + s * xl[1], xl[2]])
            eq_residual = abs(-s * xl[0] + c * xl[1])
        else:
            assert ctx is not None
            u = ctx.K @ x[:3]
            eq_residual = float(np.abs(self._A @ x - self._b).max()) if self._A.shape[0] else 0.0
        if eq_residual > 1e-6 or not robot.is_within_limits(u, u_prev, dt, tol=1e-12):
            if eq_residual > 1e-6 or not robot.is_within_limits(u, u_prev, dt, tol=1e-6):
                why = f"QP backend {self.backend_name!r} answer breaks the limits ({status})"
                return self._brake_result(dt, alpha, "solver_inaccurate", why, ref, t_solve, stages)
            u = robot.saturate(u, u_prev, dt)  # remove round-off beyond the limits
        labels = self._ineq_labels
        gap = self._h - self._G @ x
        sr = self._slack_row
        active = tuple([labels[i] for i in np.flatnonzero(gap <= _ACTIVE_TOL).tolist() if i != sr])
        slack = max(xl[3], 0.0)
        reason: str | None = "obstacle barrier relaxed (slack > 0)" if slack > 1e-9 else None
        if centre_dropped:
            note = "obstacle point at the robot's centre ignored (no direction to keep away from)"
            reason = note if reason is None else f"{reason}; {note}"
        return ControlResult(
            command=robot.u_to_twist(u),
            alpha=alpha,
            fallback=False,
            status=status,
            reason=reason,
            active=active,
            reference=ref,
            solve_time_s=t_solve,
            slack=slack,
            stage=stages,
            extras={"x": x},
        )
