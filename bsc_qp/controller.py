"""What every bsc_qp controller shares: the ``step`` call, input checks,
stale-input handling, the alpha law, the braking fallback and the result type.

Per-tick input policy
---------------------
* **Bad input** (NaN/inf or a wrong shape in ``pose``, ``operator``,
  ``autonomy``, ``goal``, ``obstacles``, ``dt`` or an age): by default the
  controller returns the braking fallback (decelerate toward zero within the
  acceleration limits), ``fallback=True`` and ``reason`` naming the field.
  With ``strict=True`` it raises :class:`~bsc_qp.exceptions.InvalidInput`.
* **Stale or absent commands** (``None``, or an age above the timeout; the
  age is the time since the latest message *arrived*, i.e. a watchdog, not
  the link latency):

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
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from .arbitration import AlphaContext, AlphaLaw, EnesBookAlpha, as_alpha_law, clip_alpha
from .exceptions import ConfigurationError, InvalidInput
from .kinematics import RobotModel
from .types import Pose2D, Twist

__all__ = ["ControlResult", "SharedController", "EMPTY_OBSTACLES"]

#: A ready-made "no obstacles" array of shape (0, 2).
EMPTY_OBSTACLES = np.zeros((0, 2))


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


class _BadInput(Exception):
    def __init__(self, field: str, value: Any, problem: str) -> None:
        super().__init__(field)
        self.field = field
        self.value = value
        self.problem = problem


#: Commands larger than this [m/s or rad/s] are not plausible for any ground robot: bad input.
_MAX_PLAUSIBLE = 1.0e3


def _finite_fields(name: str, obj: Any, values: tuple[Any, ...]) -> None:
    if type(values[0]) is float and type(values[1]) is float and type(values[2]) is float:  # the common case
        if math.isfinite(values[0]) and math.isfinite(values[1]) and math.isfinite(values[2]):
            return
        raise _BadInput(name, obj, "contains NaN or inf")
    for v in values:
        if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)):
            raise _BadInput(name, obj, "fields must be real numbers")
        if not math.isfinite(v):
            raise _BadInput(name, obj, "contains NaN or inf")


def _finite_twist(name: str, tw: Twist | None, holonomic: bool) -> Twist | None:
    if tw is None:
        return None
    if not isinstance(tw, Twist):
        raise _BadInput(name, tw, "expected a Twist or None")
    _finite_fields(name, tw, (tw.v, tw.w, tw.vy))
    if max(abs(tw.v), abs(tw.w), abs(tw.vy)) > _MAX_PLAUSIBLE:
        raise _BadInput(name, tw, f"implausibly large (> {_MAX_PLAUSIBLE:g} m/s or rad/s)")
    if tw.vy != 0.0 and not holonomic:
        raise _BadInput(name, tw, "vy must be 0 for a differential drive (it cannot move sideways)")
    return tw


def _age(name: str, value: float) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise _BadInput(name, value, "expected a number of seconds") from None
    if not (v >= 0.0) or math.isnan(v):
        raise _BadInput(name, value, "must be a number >= 0 (inf allowed: never received)")
    return v


class SharedController:
    """Base of :class:`~bsc_qp.blend_qp.BlendedQPController` and
    :class:`~bsc_qp.linear_blend.LinearBlendController`.

    Args:
        robot: Kinematic model with limits.
        alpha: Alpha law, callable or constant (agent authority).
        strict: Raise :class:`InvalidInput` on bad per-tick input instead of braking.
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
        for name, val in (("operator_timeout_s", operator_timeout_s), ("autonomy_timeout_s", autonomy_timeout_s)):
            if not (isinstance(val, (int, float)) and val > 0 and not math.isnan(val)):
                raise ConfigurationError(name, val, "must be a number > 0")
        if on_operator_loss not in ("autonomy", "brake"):
            raise ConfigurationError("on_operator_loss", on_operator_loss, "choose 'autonomy' or 'brake'")
        self.strict = bool(strict)
        self.operator_timeout_s = float(operator_timeout_s)
        self.autonomy_timeout_s = float(autonomy_timeout_s)
        self.on_operator_loss = on_operator_loss
        self._u_prev = np.zeros(robot.n_u)
        self._last_dt = 0.05

    # ------------------------------------------------------------------ state
    @property
    def last_command(self) -> Twist:
        """The command returned by the previous ``step`` (zero after ``reset``)."""
        return self.robot.u_to_twist(self._u_prev)

    def reset(self, command: Twist | None = None) -> None:
        """Forget the previous command (the acceleration limits start from ``command``, default zero)."""
        if command is None:
            self._u_prev = np.zeros(self.robot.n_u)
        else:
            if not isinstance(command, Twist) or not command.is_finite():
                raise InvalidInput("command", command, "expected a finite Twist")
            self._u_prev = self.robot.clamp_to_velocity_limits(self.robot.twist_to_u(command))

    # ------------------------------------------------------------- checking
    def _check(
        self,
        pose: Any,
        operator: Any,
        autonomy: Any,
        goal: Any,
        obstacles: Any,
        dt: Any,
        operator_age_s: Any,
        autonomy_age_s: Any,
    ) -> tuple[Pose2D, Twist | None, Twist | None, np.ndarray | None, np.ndarray, float, float, float]:
        if not isinstance(pose, Pose2D):
            raise _BadInput("pose", pose, "expected a Pose2D")
        _finite_fields("pose", pose, (pose.x, pose.y, pose.theta))
        holonomic = self.robot.n_u == 3
        op = _finite_twist("operator", operator, holonomic)
        ag = _finite_twist("autonomy", autonomy, holonomic)
        if goal is None:
            g = None
        else:
            try:
                g = np.asarray(goal, dtype=float)
            except (TypeError, ValueError):
                raise _BadInput("goal", goal, "expected two numbers (x, y)") from None
            if g.shape != (2,):
                raise _BadInput("goal", goal, f"expected shape (2,), got {g.shape}")
            if not (math.isfinite(g[0]) and math.isfinite(g[1])):
                raise _BadInput("goal", goal, "contains NaN or inf")
        if obstacles is None:
            obs = EMPTY_OBSTACLES
        else:
            try:
                obs = np.asarray(obstacles, dtype=float)
            except (TypeError, ValueError):
                raise _BadInput("obstacles", obstacles, "expected an (N, 2) array of numbers") from None
            if obs.ndim != 2 or obs.shape[1] != 2:
                raise _BadInput("obstacles", obstacles, f"expected shape (N, 2), got {obs.shape}")
            # one reduction instead of an isfinite pass: NaN/inf (and absurd 1e308-scale values) make the sum non-finite
            if obs.shape[0] and not math.isfinite(float(obs.sum())):
                raise _BadInput("obstacles", obstacles, "contains NaN or inf (or absurdly large values)")
        try:
            dtf = float(dt)
        except (TypeError, ValueError):
            raise _BadInput("dt", dt, "expected a number of seconds") from None
        if not (math.isfinite(dtf) and dtf > 0.0):
            raise _BadInput("dt", dt, "must be a finite number > 0")
        oa = _age("operator_age_s", operator_age_s)
        aa = _age("autonomy_age_s", autonomy_age_s)
        return pose, op, ag, g, obs, dtf, oa, aa

    # ----------------------------------------------------------------- step
    def step(
        self,
        pose: Pose2D,
        operator: Twist | None,
        autonomy: Twist | None,
        goal: tuple[float, float] | np.ndarray | None,
        obstacles: np.ndarray | None,
        dt: float,
        operator_age_s: float = 0.0,
        autonomy_age_s: float = 0.0,
    ) -> ControlResult:
        """Run one control tick.

        Args:
            pose: Pose estimate (odometry) in the same frame as ``goal``.
            operator: Operator's body command [m/s, rad/s], or None when absent.
            autonomy: Agent's body command, or None when absent.
            goal: Goal position (x, y) [m] in the pose's frame, or None.
            obstacles: Obstacle points in the robot frame, shape (N, 2) [m].
            dt: Control period [s].
            operator_age_s: Time since the latest operator command arrived [s].
            autonomy_age_s: Time since the latest agent command arrived [s].

        Returns:
            A :class:`ControlResult`; its command is always finite and within limits.

        Raises:
            InvalidInput: Only with ``strict=True``, on malformed input.
        """
        t0 = time.perf_counter()
        try:
            pose, op, ag, g, obs, dt, oa, aa = self._check(
                pose, operator, autonomy, goal, obstacles, dt, operator_age_s, autonomy_age_s
            )
        except _BadInput as bad:
            if self.strict:
                raise InvalidInput(bad.field, bad.value, bad.problem) from None
            return self._fallback(self._last_dt, "invalid_input", f"{bad.field}: {bad.problem}", t0)
        self._last_dt = dt
        dist = np.sqrt(obs[:, 0] * obs[:, 0] + obs[:, 1] * obs[:, 1]) if obs.shape[0] else None

        op_ok = op is not None and oa <= self.operator_timeout_s
        ag_ok = ag is not None and aa <= self.autonomy_timeout_s
        reason = None
        if op_ok and ag_ok:
            assert op is not None and ag is not None
            d = math.hypot(g[0] - pose.x, g[1] - pose.y) if g is not None else math.inf
            ctx = AlphaContext(d, op, ag, self._clearance(obs, dist), dt)
            try:
                a = float(self.alpha_law(ctx))
            except Exception as exc:  # a user law must not stop the robot loop
                if self.strict:
                    raise InvalidInput("alpha", self.alpha_law, f"the alpha law raised {exc!r}") from exc
                return self._fallback(dt, "alpha_failed", f"alpha law raised {exc!r}", t0)
            if not math.isfinite(a):
                if self.strict:
                    raise InvalidInput("alpha", a, "the alpha law returned a non-finite value")
                return self._fallback(dt, "alpha_failed", f"alpha law returned {a}", t0)
            a = clip_alpha(a)
        elif ag_ok:
            if self.on_operator_loss == "brake":
                return self._fallback(dt, "stale_inputs", self._stale_text(op, oa, "operator"), t0)
            op, a, reason = ag, 1.0, self._stale_text(op, oa, "operator") + "; agent alone"
        elif op_ok:
            ag, a, reason = op, 0.0, self._stale_text(ag, aa, "autonomy") + "; operator alone"
        else:
            text = self._stale_text(op, oa, "operator") + "; " + self._stale_text(ag, aa, "autonomy")
            return self._fallback(dt, "stale_inputs", text, t0)
        assert op is not None and ag is not None
        result = self._compute(pose, op, ag, g, obs, dt, a, dist)
        if reason is not None:
            result.reason = reason if result.reason is None else f"{reason}; {result.reason}"
        self._u_prev = self.robot.twist_to_u(result.command)
        result.step_time_s = time.perf_counter() - t0
        return result

    def _stale_text(self, tw: Twist | None, age: float, name: str) -> str:
        if tw is None:
            return f"{name} command absent"
        timeout = self.operator_timeout_s if name == "operator" else self.autonomy_timeout_s
        return f"{name} command stale ({age:.3g} s > {timeout:.3g} s)"

    def _clearance(self, obstacles_in_robot: np.ndarray, dist: np.ndarray | None = None) -> float:
        """Distance from the footprint's edge to the nearest obstacle point [m] (inf when none)."""
        if obstacles_in_robot.shape[0] == 0:
            return math.inf
        if dist is None:
            x, y = obstacles_in_robot[:, 0], obstacles_in_robot[:, 1]
            dist = np.sqrt(x * x + y * y)
        return float(dist.min()) - self.robot.radius

    def _fallback(self, dt: float, status: str, reason: str, t0: float) -> ControlResult:
        u = self.robot.brake(self._u_prev, dt)
        self._u_prev = u
        return ControlResult(
            command=self.robot.u_to_twist(u),
            alpha=0.0,
            fallback=True,
            status=status,
            reason=reason,
            step_time_s=time.perf_counter() - t0,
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
        """The controller's answer for validated, fresh inputs and a clipped alpha."""
        raise NotImplementedError
