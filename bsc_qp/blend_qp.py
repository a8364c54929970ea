r"""BlendedQPController: the blend of operator and agent as the primary task of a per-tick QP.

Each tick (see :mod:`bsc_qp.tasks` and :mod:`bsc_qp.constraints` for the pieces):

1. check the inputs (one frozen :class:`~bsc_qp.inputs.TickInputs`);
2. the alpha law gives the agent's authority :math:`\alpha`, and the blended
   reference :math:`u_{ref} = (1-\alpha) u_{op} + \alpha u_{ag}`
   (:math:`\xi_{ref} = J(\theta) u_{ref}`) becomes the primary task;
3. build: the :class:`~bsc_qp.assembly.QPAssembly` writes the objective and
   calls every constraint's fill (nonholonomic equality, speed / wheel-speed /
   acceleration rows, obstacle barrier rows, the user's constraints) into one
   fixed-shape QP over :math:`x = (\dot x, \dot y, \dot\theta, s)`;
4. solve (and the lexicographic stage 2, :mod:`bsc_qp.lexicographic`, when the
   primary leaves components free);
5. post-check: the answer is mapped to actuator rates :math:`u = K(\theta)\xi`,
   checked against every row and limit, and returned as a body
   :class:`~bsc_qp.types.Twist` with the active rows' labels.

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
from typing import Any, Literal

import numpy as np

from .alpha import AlphaLaw, clip_alpha
from .assembly import QPAssembly, QPProblem
from .backends import QPBackend, make_backend
from .constraints import AccelerationLimits, Constraint, NonholonomicConstraint, ObstacleBarrier, VelocityLimits
from .context import TickContext
from .controller import ControlResult, SharedController, braking_result
from .deflection import ObstacleDeflection
from .exceptions import ConfigurationError, InvalidInput, SolverFailure
from .inputs import TickInputs, _check_inputs, check_real
from .kinematics import DifferentialDrive, RobotModel
from .lexicographic import LexicographicStage
from .state import unchanged
from .tasks import BlendedPrimaryTask, OperatorFidelityTask, SmoothnessTask, Task
from .types import Pose2D, Twist

__all__ = ["BlendedQPController", "QPProblem"]

_ACTIVE_TOL = 1e-7  # a row is reported active when h - G x <= this
_ROW_TOL = 1e-6  # an answer that breaks a row by more than this is a solver failure
_FLOAT64 = np.dtype(np.float64)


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
        constraints: More constraints (e.g. :class:`~bsc_qp.constraints.LinearConstraint`),
            added to the defaults (nonholonomic, velocity and acceleration limits, barrier).
        backend: ``"daqp"`` (default), ``"osqp"``, ``"qpsolvers:NAME"``, or a
            :class:`~bsc_qp.backends.QPBackend` instance.
        backend_options: Keyword settings passed to the backend's constructor.
        deflection: Reference shaping that turns a blocked forward command toward the nearest
            free heading (:class:`~bsc_qp.deflection.ObstacleDeflection`), or None (default: the
            blend is tracked as it is, the paper's behaviour). Its report is ``extras["deflection"]``.
        **kwargs: ``strict``, ``operator_timeout_s``, ``autonomy_timeout_s``,
            ``on_operator_loss`` (see :class:`~bsc_qp.controller.SharedController`).

    Attributes:
        constraints: Every constraint of the QP, in row order.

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
        constraints: Sequence[Constraint] = (),
        backend: str | QPBackend = "daqp",
        backend_options: dict[str, Any] | None = None,
        deflection: ObstacleDeflection | None = None,
        **kwargs: Any,
    ) -> None:
        super().__init__(robot, alpha, **kwargs)
        if deflection is not None and not isinstance(deflection, ObstacleDeflection):
            raise ConfigurationError("deflection", deflection, "expected an ObstacleDeflection or None")
        self.deflection = deflection
        if priority not in ("strict", "weighted"):
            raise ConfigurationError("priority", priority, "choose 'strict' or 'weighted'")
        self.priority = priority
        self.primary = primary if primary is not None else BlendedPrimaryTask()
        if not isinstance(self.primary, BlendedPrimaryTask):
            raise ConfigurationError("primary", primary, "expected a BlendedPrimaryTask")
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
        if isinstance(constraints, Constraint) or not isinstance(constraints, (list, tuple)):
            raise ConfigurationError("constraints", constraints, "expected a list of Constraint instances")
        defaults: list[Constraint] = [NonholonomicConstraint(), VelocityLimits(), AccelerationLimits()]
        if obstacle_barrier is not None:
            defaults.append(obstacle_barrier)
        self.backend_name = backend if isinstance(backend, str) else backend.name
        self._backend = make_backend(backend, **(backend_options or {}))
        weighted = self.secondary if priority == "weighted" else ()
        self._qp = QPAssembly(robot, self.primary, weighted, [*defaults, *constraints], obstacle_barrier)
        self.constraints = self._qp.constraints
        free = self.primary.weights == 0.0
        self._stage2: LexicographicStage | None = None
        if priority == "strict" and bool(np.any(free)) and self.secondary:
            # stage 2 has its own shape, so it gets its own (persistent) backend instance
            opts = backend_options or {}
            be2 = make_backend(backend, **opts) if isinstance(backend, str) else copy.deepcopy(backend)
            self._stage2 = LexicographicStage(free, self.secondary, be2)
        self._diff_drive = isinstance(robot, DifferentialDrive)
        #: barrier row label -> index of its point in the barrier's report (``extras["obstacles"]``)
        self._barrier_rows = ({} if obstacle_barrier is None else
                              {lab: k for k, lab in enumerate(obstacle_barrier.labels(robot)[:-1])})

    # ------------------------------------------------------------------ QP
    def _build(self, inputs: TickInputs, operator: Twist, autonomy: Twist, alpha: float,
               reference: Twist) -> tuple[TickContext, dict[str, Any], dict[str, Any] | None]:
        """The tick's context, and the QP written into the assembly's buffers (with the fills' reports),
        and the deflection's report (None without one; with one the context's reference is shaped)."""
        deflected = None
        if self.deflection is not None:
            reference, deflected = self.deflection.shape(reference, inputs.obstacles_in_robot, self.robot.radius,
                                                         self.robot.max_angular, inputs.dt)
        ctx = TickContext(self.robot, inputs, operator, autonomy, alpha, reference, self._u_prev)
        return ctx, self._qp.fill(ctx), deflected

    def build_qp(
        self,
        pose: Pose2D,
        operator: Twist,
        autonomy: Twist,
        goal: tuple[float, float] | np.ndarray | None,
        obstacles: np.ndarray | None,
        dt: float,
        alpha: float | None = None,
        obstacle_velocities: np.ndarray | None = None,
    ) -> QPProblem:
        """The stage-1 QP this controller would solve for these inputs (copies; state unchanged: every
        :class:`~bsc_qp.state.Stateful` piece - a stateful alpha law, the deflection - is put back).

        Args:
            pose, operator, autonomy, goal, obstacles, dt, obstacle_velocities: As for :meth:`step`.
            alpha: Agent authority to use; by default the alpha law's value.

        Returns:
            The :class:`QPProblem` (with its :class:`~bsc_qp.context.TickContext` and the fills' reports).

        Raises:
            InvalidInput: On malformed input (``build_qp`` never falls back).
        """
        inp = _check_inputs(self._kernels, pose, operator, autonomy, goal, obstacles, dt, 0.0, 0.0,
                            obstacle_velocities, None, self._holonomic)
        op, ag = inp.operator, inp.autonomy
        if op is None or ag is None:
            raise InvalidInput("operator" if op is None else "autonomy", None, "build_qp needs both commands")
        with unchanged(self._stateful_parts()):  # the law and the deflection run, then are put back
            a = self._alpha(inp, op, ag) if alpha is None else self._alpha_value(alpha)
            ctx, reports, _ = self._build(inp, op, ag, a, self._blend(op, ag, a))
        return self._qp.problem(ctx, reports)

    def _stateful_parts(self) -> list[Any]:
        """Every piece that may remember something between ticks (see :mod:`bsc_qp.state`)."""
        return [self.alpha_law, self.deflection, self.primary, *self.secondary, *self.constraints]

    def reset(self, command: Twist | None = None) -> None:
        """As :meth:`SharedController.reset`, and forget the deflection's state."""
        super().reset(command)
        if self.deflection is not None:
            self.deflection.reset()

    @staticmethod
    def _alpha_value(alpha: Any) -> float:
        return clip_alpha(check_real("alpha", alpha, 1.0e9))

    def solve_problem(self, problem: QPProblem, raise_on_failure: bool = False) -> tuple[np.ndarray | None, str]:
        """Solve a :class:`QPProblem` with this controller's backend (stage 1 only).

        Raises:
            SolverFailure: When ``raise_on_failure`` and the backend gives no answer.
        """
        x, status, _ = self._backend.solve(problem.P, problem.q, problem.G, problem.h, problem.A, problem.b)
        if x is None and raise_on_failure:
            raise SolverFailure(status, problem)
        return x, status

    # ----------------------------------------------------------------- tick
    def _brake_result(
        self, ctx: TickContext, status: str, reason: str, t_solve: float, stages: int
    ) -> ControlResult:
        """The flagged braking fallback of a failed solve (:func:`~bsc_qp.controller.braking_result`)."""
        return braking_result(self.robot, self._u_prev, ctx.dt, status, reason, alpha=ctx.alpha,
                              reference=ctx.reference, solve_time_s=t_solve, stage=stages)[1]

    def _solve(self) -> tuple[np.ndarray | None, str, float]:
        qp = self._qp
        try:
            return self._backend.solve_stacked(qp.P, qp.q, qp.M, qp.upper, qp.lower, qp.n_eq,
                                               P_changed=not qp.constant_P)
        except Exception as exc:  # a backend bug must not stop the robot loop
            return None, f"backend raised {exc!r}", 0.0

    def _to_actuators(self, ctx: TickContext, x: np.ndarray, xl: list[float]) -> tuple[np.ndarray | None,
                                                                                         tuple[float, float], float]:
        """u = K(theta) xi and the largest equality residual of the answer (``xl``: x as a list): (u, (v, w),
        residual) with u None and (v, w) [m/s, rad/s] in scalars for a differential drive (cheaper than numpy for
        two actuators), else (u, (nan, nan), residual)."""
        if self._diff_drive:
            x0, x1, x2, _ = xl
            c, s = ctx.cos, ctx.sin
            return None, (c * x0 + s * x1, x2), abs(-s * x0 + c * x1)
        qp = self._qp
        res = float(np.abs(qp.A @ x - qp.b).max()) if qp.n_eq else 0.0
        return ctx.K @ x[:3], (math.nan, math.nan), res

    def _row_checks(self, x: np.ndarray) -> tuple[bool, Sequence[int]]:
        """The post-check's row decisions on the answer x: (some row broken by more than the tolerance, the
        indices of the active rows but the slack's sign row). The compiled kernel decides where no gap lies near
        a threshold (its docstring has the bound); otherwise numpy's gaps h - G x decide."""
        qp = self._qp
        if self._kernels is not None and x.dtype is _FLOAT64:
            try:
                decided = self._kernels.row_checks(qp.G, qp.h, x, qp.slack_row, _ACTIVE_TOL, -_ROW_TOL)
            except ValueError:  # an answer that is not 4 contiguous float64 (a user's backend): numpy's way
                decided = None
            if decided is not None:
                return decided
        gap = (qp.h - qp.G @ x).tolist()  # short: a Python loop beats more numpy calls
        sr = qp.slack_row
        return min(gap, default=0.0) < -_ROW_TOL, [i for i, g in enumerate(gap) if g <= _ACTIVE_TOL and i != sr]

    def _compute(
        self, inputs: TickInputs, operator: Twist, autonomy: Twist, alpha: float, reference: Twist
    ) -> ControlResult:
        robot, qp = self.robot, self._qp
        ctx, reports, deflected = self._build(inputs, operator, autonomy, alpha, reference)
        reference = ctx.reference
        x, status, t_solve = self._solve()
        stages = 1
        if x is not None and self._stage2 is not None:
            x, status2, t2 = self._stage2.solve(ctx, qp, x)
            t_solve += t2
            stages = 2
            if status2 != "optimal":
                status = f"{status}; {status2}"
        xl = x.tolist() if x is not None else []
        if x is None or not all(map(math.isfinite, xl)):
            return self._brake_result(ctx, "solver_failed", f"QP backend {self.backend_name!r}: {status}",
                                      t_solve, stages)
        u, (v, w), eq_residual = self._to_actuators(ctx, x, xl)
        broken, rows_active = self._row_checks(x)
        u_prev, dt = self._u_prev, ctx.dt
        if eq_residual > _ROW_TOL or broken:
            why = f"QP backend {self.backend_name!r} answer breaks a row ({status})"
            return self._brake_result(ctx, "solver_inaccurate", why, t_solve, stages)
        if u is None:  # a differential drive: the common case in scalars, the same test as is_within_limits
            pv, pw = u_prev.tolist()
            if isinstance(robot, DifferentialDrive) and robot.within_limits_vw(v, w, pv, pw, ctx.accel_step, 1e-12):
                command = Twist(v, w, 0.0)  # = robot.u_to_twist(np.array([v, w]))
            else:
                u = np.array([v, w])
        if u is not None:
            if not robot.is_within_limits(u, u_prev, dt, tol=1e-12):
                if not robot.is_within_limits(u, u_prev, dt, tol=_ROW_TOL):
                    why = f"QP backend {self.backend_name!r} answer breaks the limits ({status})"
                    return self._brake_result(ctx, "solver_inaccurate", why, t_solve, stages)
                # a solver tolerance beyond the limits: the smallest move that removes it
                nudged = robot.nudge_into_limits(u, u_prev, dt)
                u = nudged if nudged is not None else robot.saturate(u, u_prev, dt)
            command = robot.u_to_twist(u)
        labels = qp.ineq_labels
        active = tuple([labels[i] for i in rows_active])
        slack = max(xl[3], 0.0)
        reason: str | None = "obstacle barrier relaxed (slack > 0)" if slack > 1e-9 else None
        for rep in reports.values():
            if rep.note is not None:
                reason = rep.note if reason is None else f"{reason}; {rep.note}"
        extras: dict[str, Any] = {"x": x, "reports": reports}
        if deflected is not None:
            extras["deflection"] = deflected
        if active and self.obstacle_barrier is not None:
            rows = self._obstacle_rows(active, reports)
            if rows:
                extras["obstacles"] = rows
        return ControlResult(
            command=command,
            alpha=alpha,
            fallback=False,
            status=status,
            reason=reason,
            active=active,
            reference=reference,
            solve_time_s=t_solve,
            slack=slack,
            stage=stages,
            extras=extras,
        )

    def _obstacle_rows(self, active: tuple[str, ...], reports: dict[str, Any]) -> dict[str, dict[str, Any]]:
        """Each active barrier row's point: ``{label: {"point_in_robot_m": (x, y), "bearing_rad": b,
        "distance_m": d}}`` (bearing counter-clockwise from the robot's heading)."""
        barrier = self.obstacle_barrier
        rep = reports.get(barrier.name) if barrier is not None else None
        if rep is None or rep.points is None:
            return {}
        index = self._barrier_rows
        rows = {}
        for label in active:
            k = index.get(label)
            if k is not None and k < rep.rows_used:
                x, y = rep.points[k].tolist()
                rows[label] = {"point_in_robot_m": (x, y), "bearing_rad": math.atan2(y, x),
                               "distance_m": math.hypot(x, y)}
        return rows
