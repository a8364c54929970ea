"""What every bsc_qp controller shares: the ``step`` call, input checks,
stale-input handling, the alpha law, the blend, the braking fallback and the result type.

One tick: check the inputs (:func:`~bsc_qp.inputs.check_inputs`, one frozen
:class:`~bsc_qp.inputs.TickInputs`) -> decide who is fresh and the alpha ->
blend the reference once -> the controller's ``_compute`` (the QP's build,
solve and post-check, or the linear blend's clip) -> the result.

Per-tick input policy
---------------------
* **Bad input** (see :mod:`bsc_qp.inputs` for the table: anything that is not a
  finite real number of sane size, a wrong shape, a bool, a string, ...): by
  default the controller returns the braking fallback (decelerate toward zero
  within the acceleration limits of *this* tick's ``dt``, or of
  :data:`~bsc_qp.inputs.SAFE_DT_S` when ``dt`` itself is bad), ``fallback=True``
  and ``reason`` naming the field. With ``strict=True`` it raises
  :class:`~bsc_qp.exceptions.InvalidInput`; ``strict=True`` raises nothing but
  :class:`~bsc_qp.exceptions.BscQPError` subclasses.
* **Stale or absent commands** (``None``, or an age above the timeout; the
  age is the time since the latest message *arrived*, i.e. a watchdog, not
  the link latency; an age of ``None`` means never received):

  ========================  ==========================================================
  operator / agent          what the controller does
  ========================  ==========================================================
  fresh / fresh             normal blend, alpha from the law
  stale / fresh             ``on_operator_loss="autonomy"`` (default): agent alone,
                            alpha = 1, inside every constraint;
                            ``"brake"``: braking fallback
  fresh / stale             operator alone, alpha = 0, inside every constraint
  stale / stale             braking fallback
  ========================  ==========================================================

  ``reason`` names what was stale in every case.
* **A failing part** (a user's alpha law, task or constraint that raises, a
  backend that raises): flagged braking fallback; with ``strict=True`` an
  :class:`~bsc_qp.exceptions.InvalidInput` (alpha) or
  :class:`~bsc_qp.exceptions.TickFailure`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from . import _compiled
from .alpha import AlphaContext, AlphaLaw, EnesBookAlpha, as_alpha_law, clip_alpha
from .exceptions import BscQPError, ConfigurationError, InvalidInput, TickFailure
from .inputs import EMPTY_OBSTACLES, TickInputs, _check_inputs, check_twist, fallback_dt
from .kinematics import RobotModel
from .types import Pose2D, Twist

__all__ = ["ControlResult", "SharedController", "EMPTY_OBSTACLES", "braking_result"]


@dataclass(slots=True)
class ControlResult:
    """What one control tick produced.

    Attributes:
        command: Body command to send [m/s, rad/s]; always finite and within
            the robot's speed, wheel and acceleration limits.
        alpha: Agent's authority used this tick, in [0, 1].
        fallback: True when the braking fallback replaced the normal answer.
        status: Short machine-readable outcome (``"optimal"``, ``"clipped"``,
            ``"invalid_input"``, ``"solver_failed"``, ``"stale_inputs"``, ...).
        reason: Human-readable explanation when something was not normal.
        active: Labels of the constraints active at the answer.
        reference: Blended primary reference as a body twist (before limits).
        solve_time_s: Time spent inside the QP backend [s].
        step_time_s: Time spent in the whole ``step`` call [s].
        slack: Obstacle-constraint slack used (0 when every barrier row held).
        stage: Number of QPs solved this tick (0 for no solve).
    """

    command: Twist
    alpha: float
    fallback: bool
    status: str
    reason: str | None = None
    active: tuple[str, ...] = ()
    reference: Twist | None = None
    solve_time_s: float = 0.0
    step_time_s: float = 0.0
    slack: float = 0.0
    stage: int = 0
    extras: dict[str, Any] = field(default_factory=dict)


def braking_result(robot: RobotModel, u_from: np.ndarray, dt: float, status: str, reason: str, *,
                   alpha: float = 0.0, reference: Twist | None = None, solve_time_s: float = 0.0, stage: int = 0,
                   t0: float | None = None) -> tuple[np.ndarray, ControlResult]:
    """The flagged braking fallback, the one way every controller brakes.

    Decelerates from the actuator command ``u_from`` toward zero within the acceleration limits of
    ``dt`` [s] (:meth:`~bsc_qp.kinematics.RobotModel.brake`).

    Returns:
        (the braking actuator command, its :class:`ControlResult` with ``fallback=True``); ``step_time_s``
        counts from the ``perf_counter`` stamp ``t0`` when given.
    """
    u = robot.brake(u_from, dt)
    res = ControlResult(command=robot.u_to_twist(u), alpha=alpha, fallback=True, status=status, reason=reason,
                        reference=reference, solve_time_s=solve_time_s, stage=stage,
                        step_time_s=0.0 if t0 is None else time.perf_counter() - t0)
    return u, res


class _Brake(Exception):
    """Internal: this tick ends in the braking fallback (status, reason)."""

    def __init__(self, status: str, reason: str) -> None:
        super().__init__(reason)
        self.status = status
        self.reason = reason


class SharedController:
    """Base of :class:`~bsc_qp.blend_qp.BlendedQPController` and
    :class:`~bsc_qp.linear_blend.LinearBlendController`.

    Args:
        robot: Kinematic model with limits.
        alpha: Alpha law, callable or constant (agent authority).
        strict: Raise on bad per-tick input (:class:`InvalidInput`) instead of braking.
        operator_timeout_s: Operator command older than this [s] counts as absent.
        autonomy_timeout_s: Agent command older than this [s] counts as absent.
        on_operator_loss: ``"autonomy"`` (agent alone) or ``"brake"``.
    """

    def __init__(
        self,
        robot: RobotModel,
        alpha: AlphaLaw | float | None = None,
        *,
        strict: bool = False,
        operator_timeout_s: float = 0.5,
        autonomy_timeout_s: float = 0.5,
        on_operator_loss: Literal["autonomy", "brake"] = "autonomy",
    ) -> None:
        if not isinstance(robot, RobotModel):
            raise ConfigurationError("robot", robot, "expected a RobotModel such as DifferentialDrive.turtlebot2()")
        self.robot = robot
        self.alpha_law: AlphaLaw = as_alpha_law(EnesBookAlpha() if alpha is None else alpha)
        timeouts = {}
        for name, val in (("operator_timeout_s", operator_timeout_s), ("autonomy_timeout_s", autonomy_timeout_s)):
            if isinstance(val, bool) or not isinstance(val, (int, float)) or not (0 < val <= 1e9):
                raise ConfigurationError(name, val, "must be a number > 0 [s]")
            timeouts[name] = float(val)
        if on_operator_loss not in ("autonomy", "brake"):
            raise ConfigurationError("on_operator_loss", on_operator_loss, "choose 'autonomy' or 'brake'")
        self.strict = bool(strict)
        self.operator_timeout_s = timeouts["operator_timeout_s"]
        self.autonomy_timeout_s = timeouts["autonomy_timeout_s"]
        self.on_operator_loss = on_operator_loss
        self._holonomic = robot.n_u == 3
        self._u_prev = np.zeros(robot.n_u)
        #: the compiled core kernels when selected and built at construction (:mod:`bsc_qp._compiled`), else None
        self._kernels = _compiled.compiled()

    # ------------------------------------------------------------------ state
    @property
    def last_command(self) -> Twist:
        """The command returned by the previous ``step`` (zero after ``reset``)."""
        return self.robot.u_to_twist(self._u_prev)

    def reset(self, command: Twist | None = None) -> None:
        """Forget the previous command (the acceleration limits start from ``command``, default zero)
        and the history of a stateful alpha law (one with a ``reset()``, e.g.
        :class:`~bsc_qp.alpha.AdaptiveAlpha`; see :mod:`bsc_qp.state`).

        Raises:
            InvalidInput: ``command`` is not a Twist of finite reals of sane size.
        """
        tw = check_twist("command", command, self._holonomic)
        if tw is None:
            self._u_prev = np.zeros(self.robot.n_u)
        else:
            self._u_prev = self.robot.clamp_to_velocity_limits(self.robot.twist_to_u(tw))
        reset_law = getattr(self.alpha_law, "reset", None)
        if callable(reset_law):
            reset_law()

    # ----------------------------------------------------------------- step
    def step(
        self,
        pose: Pose2D,
        operator: Twist | None,
        autonomy: Twist | None,
        goal: tuple[float, float] | np.ndarray | None,
        obstacles: np.ndarray | None,
        dt: float,
        operator_age_s: float | None = 0.0,
        autonomy_age_s: float | None = 0.0,
        obstacle_velocities: np.ndarray | None = None,
        operator_latency_s: float | None = None,
    ) -> ControlResult:
        """Run one control tick (advanced use: :class:`~bsc_qp.loop.ControlLoop` is the recommended way in).

        ``step()`` has no clock. The ages default to 0.0, which means "arrived just now": a caller who leaves them
        out has **no watchdog** (a command that stopped coming stays in force). The tick loop measures the ages
        from each input's arrival and the latency from its sent stamp, and passes both.

        Args:
            pose: Pose estimate (odometry) in the same frame as ``goal``.
            operator: Operator's body command [m/s, rad/s], or None when absent.
            autonomy: Agent's body command, or None when absent.
            goal: Goal position (x, y) [m] in the pose's frame, or None.
            obstacles: Obstacle points in the robot frame, shape (N, 2) [m]; None or empty: none.
            dt: Control period [s].
            operator_age_s: Time since the latest operator command arrived [s]; None: never received;
                default 0.0: fresh (no watchdog).
            autonomy_age_s: Time since the latest agent command arrived [s]; None: never received;
                default 0.0: fresh (no watchdog).
            obstacle_velocities: Velocity of each obstacle point over ground [m/s], shape (N, 2),
                in robot-frame axes (e.g. from a people tracker); None: every point is static.
            operator_latency_s: Latency of the operator's command: time since it was *sent* [s], e.g.
                from its header stamp (distinct from ``operator_age_s``, the time since it arrived);
                given to the alpha law (``AlphaContext.operator_latency_s``); None: unknown (0).

        Returns:
            A :class:`ControlResult`; its command is always finite and within limits.

        Raises:
            BscQPError: Only with ``strict=True``: :class:`InvalidInput` on malformed input or a
                failing alpha law, :class:`TickFailure` when a task, constraint or backend raises.
        """
        t0 = time.perf_counter()
        try:
            inp = _check_inputs(
                self._kernels, pose, operator, autonomy, goal, obstacles, dt, operator_age_s, autonomy_age_s,
                obstacle_velocities, operator_latency_s, self._holonomic,
            )
        except InvalidInput as bad:
            if self.strict:
                raise
            return self._fallback(fallback_dt(dt), "invalid_input", f"{bad.field}: {bad.problem}", t0)
        try:
            op, ag, alpha, note = self._arbitrate(inp)
            result = self._compute(inp, op, ag, alpha, self._blend(op, ag, alpha))
        except _Brake as brake:
            return self._fallback(inp.dt, brake.status, brake.reason, t0)
        except BscQPError as exc:
            if self.strict:
                raise
            return self._fallback(inp.dt, "tick_failed", str(exc), t0)
        except Exception as exc:  # a user's task or constraint raised: the robot loop must not stop
            if self.strict:
                raise TickFailure(f"{type(self).__name__}.step: {exc!r}") from exc
            return self._fallback(inp.dt, "tick_failed", f"a task, constraint or backend raised {exc!r}", t0)
        if note is not None:
            result.reason = note if result.reason is None else f"{note}; {result.reason}"
        self._u_prev = self.robot.twist_to_u(result.command)
        result.step_time_s = time.perf_counter() - t0
        return result

    def _arbitrate(self, inp: TickInputs) -> tuple[Twist, Twist, float, str | None]:
        """Who is fresh, and the alpha: (operator, autonomy, alpha, note); raises _Brake for the fallback."""
        op = inp.operator if inp.operator is not None and inp.operator_age_s <= self.operator_timeout_s else None
        ag = inp.autonomy if inp.autonomy is not None and inp.autonomy_age_s <= self.autonomy_timeout_s else None
        if op is not None and ag is not None:
            return op, ag, self._alpha(inp, op, ag), None
        if ag is not None:
            text = self._stale_text(inp.operator, inp.operator_age_s, "operator")
            if self.on_operator_loss == "brake":
                raise _Brake("stale_inputs", text)
            return ag, ag, 1.0, text + "; agent alone"
        if op is not None:
            return op, op, 0.0, self._stale_text(inp.autonomy, inp.autonomy_age_s, "autonomy") + "; operator alone"
        text = self._stale_text(inp.operator, inp.operator_age_s, "operator") + "; "
        raise _Brake("stale_inputs", text + self._stale_text(inp.autonomy, inp.autonomy_age_s, "autonomy"))

    def _alpha(self, inp: TickInputs, op: Twist, ag: Twist) -> float:
        """The alpha law's value, clipped to [0, 1]; a failing law raises _Brake (InvalidInput if strict)."""
        ctx = AlphaContext(inp.distance_to_goal_m, op, ag, inp.clearance_m(self.robot.radius), inp.dt,
                           inp.operator_latency_s)
        try:
            a = float(self.alpha_law(ctx))
        except Exception as exc:  # a user law must not stop the robot loop
            if self.strict:
                raise InvalidInput("alpha", self.alpha_law, f"the alpha law raised {exc!r}") from exc
            raise _Brake("alpha_failed", f"alpha law raised {exc!r}") from None
        if not math.isfinite(a):
            if self.strict:
                raise InvalidInput("alpha", a, "the alpha law returned a non-finite value")
            raise _Brake("alpha_failed", f"alpha law returned {a}")
        return clip_alpha(a)

    def _blend(self, operator: Twist, autonomy: Twist, alpha: float) -> Twist:
        """The blended reference (1 - alpha) u_op + alpha u_ag, computed once per tick."""
        a1 = 1.0 - alpha
        return Twist(a1 * operator.v + alpha * autonomy.v, a1 * operator.w + alpha * autonomy.w,
                     a1 * operator.vy + alpha * autonomy.vy)

    def _stale_text(self, tw: Twist | None, age: float, name: str) -> str:
        if tw is None:
            return f"{name} command absent"
        timeout = self.operator_timeout_s if name == "operator" else self.autonomy_timeout_s
        if math.isinf(age):
            return f"{name} command never received"
        return f"{name} command stale ({age:.3g} s > {timeout:.3g} s)"

    def _fallback(self, dt: float, status: str, reason: str, t0: float) -> ControlResult:
        self._u_prev, res = braking_result(self.robot, self._u_prev, dt, status, reason, t0=t0)
        return res

    def _compute(
        self, inputs: TickInputs, operator: Twist, autonomy: Twist, alpha: float, reference: Twist
    ) -> ControlResult:
        """The controller's answer for checked, fresh inputs, a clipped alpha and the blended reference."""
        raise NotImplementedError
