r"""Planar robot models: Jacobians, nonholonomic rows, limits, integration.

Every model maps its actuator rates ``u`` to the world-frame task twist
:math:`\xi = (\dot x, \dot y, \dot\theta)` through :math:`\xi = J(\theta) u`.
The controller's QP decides :math:`\xi` directly; a model supplies

* the Jacobian :math:`J(\theta)` (3 x n_u) and its left inverse
  :math:`K(\theta)` with :math:`u = K(\theta)\xi` on the model's motion set;
* the nonholonomic constraint as equality rows :math:`A_{eq}(\theta)\xi = 0`
  (one row, ``-sin(theta) x_dot + cos(theta) y_dot = 0``, for a differential
  drive; none for an omnidirectional base);
* velocity, wheel-speed and acceleration limits as *finite* inequality rows
  :math:`G_u u \le h_u` in actuator space (map them with ``G_u @ K``);
* exact integration of a constant command over ``dt``.

Body commands are :class:`~bsc_qp.types.Twist` ``(v, w, vy)``; actuator
vectors are ``(v, w)`` for :class:`DifferentialDrive` and ``(v, vy, w)`` for
:class:`Omnidirectional`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ._checks import check_fields
from .types import Pose2D, Twist

__all__ = ["RobotModel", "DifferentialDrive", "Omnidirectional", "integrate_arc"]

#: Violations below this [m/s or rad/s] are round-off, not a breach of a limit.
_ROUND_OFF = 1e-12


def integrate_arc(pose: Pose2D, v: float, w: float, dt: float, vy: float = 0.0) -> Pose2D:
    """Exactly integrate a constant body twist for ``dt`` seconds.

    For ``vy = 0`` this is the unicycle arc: a straight line when ``w = 0``,
    a circle of radius ``v / w`` otherwise. With ``vy != 0`` the body velocity
    ``(v, vy)`` rotates with the heading, which is integrated the same way.

    Args:
        pose: Start pose (world frame).
        v: Forward speed [m/s].
        w: Yaw rate [rad/s].
        dt: Duration [s].
        vy: Lateral speed [m/s].

    Returns:
        The pose after ``dt``.
    """
    th = pose.theta
    dth = w * dt
    if abs(dth) < 1e-9:
        # Second-order series of the arc to keep full precision near w = 0.
        c = math.cos(th + 0.5 * dth)
        s = math.sin(th + 0.5 * dth)
        dx = (v * c - vy * s) * dt
        dy = (v * s + vy * c) * dt
    else:
        s0, c0 = math.sin(th), math.cos(th)
        s1, c1 = math.sin(th + dth), math.cos(th + dth)
        # integral of R(th + w t) (v, vy) dt
        dx = (v * (s1 - s0) + vy * (c1 - c0)) / w
        dy = (v * (c0 - c1) + vy * (s1 - s0)) / w
    return Pose2D(pose.x + dx, pose.y + dy, th + dth)


@dataclass(frozen=True)
class RobotModel:
    """Common limits of a planar base (use a concrete subclass).

    Attributes:
        max_linear: Body speed limit |v| (and |vy|) [m/s].
        max_angular: Yaw-rate limit |w| [rad/s].
        max_linear_accel: |dv/dt| limit [m/s^2].
        max_angular_accel: |dw/dt| limit [rad/s^2].
        radius: Radius of the circular footprint [m].
    """

    max_linear: float
    max_angular: float
    max_linear_accel: float
    max_angular_accel: float
    radius: float

    #: number of actuator rates; set by subclasses
    n_u: int = field(default=0, init=False, repr=False)

    def __post_init__(self) -> None:
        check_fields(self, positive=("max_linear", "max_angular", "max_linear_accel", "max_angular_accel", "radius"))

    # --- interface ---------------------------------------------------------
    def jacobian(self, theta: float) -> np.ndarray:
        """J(theta): actuator rates -> world task twist, shape (3, n_u)."""
        raise NotImplementedError

    def actuator_map(self, theta: float) -> np.ndarray:
        """K(theta) with u = K xi on the model's motion set, shape (n_u, 3)."""
        raise NotImplementedError

    def equality_rows(self, theta: float) -> tuple[np.ndarray, np.ndarray]:
        """Nonholonomic rows (A, b) with A xi = b; A has shape (m, 3)."""
        raise NotImplementedError

    def twist_to_u(self, twist: Twist) -> np.ndarray:
        """Actuator vector of a body twist."""
        raise NotImplementedError

    def u_to_twist(self, u: np.ndarray) -> Twist:
        """Body twist of an actuator vector."""
        raise NotImplementedError

    def velocity_rows(self) -> tuple[np.ndarray, np.ndarray, tuple[str, ...]]:
        """Constant speed and wheel-speed rows (G_u, h_u, labels) in actuator space."""
        raise NotImplementedError

    def accel_bounds(self) -> np.ndarray:
        """Per-actuator acceleration limits [m/s^2 or rad/s^2], shape (n_u,)."""
        raise NotImplementedError

    def velocity_bounds(self) -> np.ndarray:
        """Per-actuator speed limits [m/s or rad/s], shape (n_u,)."""
        raise NotImplementedError

    def accel_step(self, dt: float) -> tuple[float, ...]:
        """Largest change of each actuator rate in ``dt`` seconds, a_max * dt, as floats (n_u,).

        The one place the acceleration step is computed; a controller computes it once per tick.
        """
        return tuple((self.accel_bounds() * dt).tolist())

    # --- shared behaviour --------------------------------------------------
    def acceleration_rows(
        self, u_prev: np.ndarray, dt: float
    ) -> tuple[np.ndarray, np.ndarray, tuple[str, ...]]:
        """Rows |u - u_prev| <= a_max dt as (G_u, h_u, labels)."""
        step = np.array(self.accel_step(dt))
        h = np.concatenate((u_prev + step, step - u_prev))
        return self._accel_G, h, self._accel_labels  # type: ignore[attr-defined]

    def _init_accel_rows(self) -> None:
        n = self.n_u
        object.__setattr__(self, "_accel_G", np.vstack((np.eye(n), -np.eye(n))))
        names = self.actuator_names()
        object.__setattr__(self, "_accel_labels", tuple(f"accel_{s}_{k}" for s in ("max", "min") for k in names))

    def actuator_names(self) -> tuple[str, ...]:
        """Names of the actuator components, e.g. ``("v", "w")``."""
        raise NotImplementedError

    def is_within_limits(self, u: np.ndarray, u_prev: np.ndarray | None, dt: float, tol: float = 1e-9) -> bool:
        """True when ``u`` satisfies the speed, wheel and (if given) acceleration rows."""
        G, h, _ = self.velocity_rows()
        if np.any(G @ u > h + tol):
            return False
        if u_prev is not None:
            Ga, ha, _ = self.acceleration_rows(u_prev, dt)
            if np.any(Ga @ u > ha + tol):
                return False
        return True

    def clamp_to_velocity_limits(self, u: np.ndarray) -> np.ndarray:
        """Scale ``u`` toward zero until it satisfies the speed and wheel rows."""
        u = np.clip(np.asarray(u, dtype=float), -self.velocity_bounds(), self.velocity_bounds())
        G, h, _ = self.velocity_rows()
        g = G @ u
        worst = np.max(g / h)
        if worst > 1.0:
            u = u / worst
        return u

    def saturate(self, u: np.ndarray, u_prev: np.ndarray, dt: float) -> np.ndarray:
        """A command within every limit, close to the desired ``u``.

        The previous command is first clamped into the speed limits; the
        desired command is clipped to the intersection of the speed box and the
        acceleration box around it, then pulled back along the segment toward
        the previous command until the wheel-speed rows hold. Every point of
        that segment lies in both boxes, so the answer satisfies all rows
        (to 1e-12: smaller excesses are round-off and left alone, because
        pulling back from them along a segment that runs inside the same face
        would move the command far for nothing).

        Args:
            u: Desired actuator vector.
            u_prev: Last command sent (actuator vector).
            dt: Control period [s].

        Returns:
            A feasible actuator vector.
        """
        prev = self.clamp_to_velocity_limits(u_prev)
        vb = self.velocity_bounds()
        ab = np.array(self.accel_step(dt))
        lo = np.maximum(-vb, prev - ab)
        hi = np.minimum(vb, prev + ab)
        target = np.clip(np.where(np.isfinite(u), u, prev), lo, hi)
        G, h, _ = self.velocity_rows()
        g_t = G @ target
        if np.all(g_t <= h + _ROUND_OFF):
            return target
        g_p = G @ prev
        # largest t in [0, 1] with G (prev + t (target - prev)) <= h
        d = g_t - g_p
        with np.errstate(divide="ignore", invalid="ignore"):
            t_row = np.where(d > 0, (h - g_p) / d, np.inf)
        t = float(np.clip(np.min(t_row), 0.0, 1.0))
        return prev + t * (target - prev)

    def nudge_into_limits(self, u: np.ndarray, u_prev: np.ndarray, dt: float, max_moves: int = 8) -> np.ndarray | None:
        """Remove a tiny excess over the limits (a solver's tolerance) by the smallest moves.

        Projects ``u`` onto the most violated speed, wheel or acceleration row, a few
        times (alternating projections converge at once for excesses of ~1e-7); unlike
        :meth:`saturate`, which pulls back along the segment to ``u_prev`` and can move
        the command far when that segment runs along a face, this moves it by about the
        excess. Returns None when the rows do not all hold (to 1e-12) after ``max_moves``.
        """
        Gv, hv, _ = self.velocity_rows()
        Ga, ha, _ = self.acceleration_rows(self.clamp_to_velocity_limits(u_prev), dt)
        G = np.vstack((Gv, Ga))
        h = np.concatenate((hv, ha)) - 1e-13  # aim a hair inside
        norms = np.einsum("ij,ij->i", G, G)
        x = np.asarray(u, dtype=float).copy()
        for _ in range(max_moves):
            excess = G @ x - h
            i = int(np.argmax(excess))
            if excess[i] <= 1e-13:
                return x
            x -= (excess[i] / norms[i]) * G[i]
        return x if float(np.max(G @ x - h)) <= 1e-12 else None

    def brake(self, u_prev: np.ndarray, dt: float) -> np.ndarray:
        """Decelerate toward zero as fast as the acceleration limits allow."""
        prev = self.clamp_to_velocity_limits(u_prev)
        step = np.array(self.accel_step(dt))
        return prev - np.clip(prev, -step, step)

    def integrate(self, pose: Pose2D, twist: Twist, dt: float) -> Pose2D:
        """Exact pose after holding ``twist`` for ``dt`` seconds (see :func:`integrate_arc`)."""
        return integrate_arc(pose, twist.v, twist.w, dt, twist.vy)


@dataclass(frozen=True)
class DifferentialDrive(RobotModel):
    r"""Two-wheel differential drive; actuator vector ``u = (v, w)``.

    :math:`J(\theta) = [[\cos\theta, 0], [\sin\theta, 0], [0, 1]]`; wheel
    speeds are :math:`\omega_{r,l} = (v \pm w b / 2) / r`.

    Attributes:
        wheel_radius: r [m].
        track_width: b, distance between the wheels' contact points [m].
        max_wheel_speed: |omega| limit of each wheel [rad/s].
    """

    wheel_radius: float = 0.035
    track_width: float = 0.23
    max_wheel_speed: float = 20.0

    def __post_init__(self) -> None:
        super().__post_init__()
        check_fields(self, positive=("wheel_radius", "track_width", "max_wheel_speed"))
        object.__setattr__(self, "n_u", 2)
        rim = self.wheel_radius * self.max_wheel_speed  # wheel rim speed limit [m/s]
        half = 0.5 * self.track_width
        G = np.array(
            [
                [1.0, 0.0],
                [-1.0, 0.0],
                [0.0, 1.0],
                [0.0, -1.0],
                [1.0, half],
                [-1.0, -half],
                [1.0, -half],
                [-1.0, half],
            ]
        )
        h = np.array([self.max_linear] * 2 + [self.max_angular] * 2 + [rim] * 4)
        object.__setattr__(self, "_G_vel", G)
        object.__setattr__(self, "_h_vel", h)
        self._init_accel_rows()

    @classmethod
    def turtlebot2(cls, **overrides: float) -> DifferentialDrive:
        """TurtleBot 2 (Kobuki base), the robot of the paper's first study.

        Numbers: Kobuki datasheet (Yujin Robot) — max translational speed
        0.7 m/s, max rotational speed 180 deg/s (3.14 rad/s), wheel radius
        0.035 m, wheel base 0.230 m, body diameter 351.5 mm (radius 0.18 m
        used by ``turtlebot_navigation``). Acceleration limits from
        ``turtlebot_navigation/param/dwa_local_planner_params.yaml``
        (``acc_lim_x: 1.0``, ``acc_lim_theta: 2.0``). Wheel-speed limit
        0.7 / 0.035 = 20 rad/s, i.e. the datasheet top speed on one wheel.
        """
        params: dict[str, float] = dict(
            max_linear=0.7,
            max_angular=math.pi,
            max_linear_accel=1.0,
            max_angular_accel=2.0,
            radius=0.18,
            wheel_radius=0.035,
            track_width=0.230,
            max_wheel_speed=20.0,
        )
        params.update(overrides)
        return cls(**params)

    @classmethod
    def jackal(cls, **overrides: float) -> DifferentialDrive:
        """Clearpath Jackal, the robot of the paper's second study.

        Numbers: Clearpath Jackal datasheet — max speed 2.0 m/s, footprint
        508 x 430 mm (circumscribed radius 0.33 m); ``jackal_control/config/
        control.yaml`` — angular ``max_velocity: 4.0`` rad/s, linear
        ``max_acceleration: 20.0`` m/s^2, angular ``max_acceleration: 25.0``
        rad/s^2, ``wheel_radius: 0.098`` m, ``wheel_separation: 0.37559`` m.
        Wheel-speed limit 2.0 / 0.098 = 20.4 rad/s (top speed on one wheel).
        """
        params: dict[str, float] = dict(
            max_linear=2.0,
            max_angular=4.0,
            max_linear_accel=20.0,
            max_angular_accel=25.0,
            radius=0.33,
            wheel_radius=0.098,
            track_width=0.37559,
            max_wheel_speed=2.0 / 0.098,
        )
        params.update(overrides)
        return cls(**params)

    def jacobian(self, theta: float) -> np.ndarray:
        c, s = math.cos(theta), math.sin(theta)
        return np.array([[c, 0.0], [s, 0.0], [0.0, 1.0]])

    def actuator_map(self, theta: float) -> np.ndarray:
        c, s = math.cos(theta), math.sin(theta)
        return np.array([[c, s, 0.0], [0.0, 0.0, 1.0]])

    def equality_rows(self, theta: float) -> tuple[np.ndarray, np.ndarray]:
        c, s = math.cos(theta), math.sin(theta)
        return np.array([[-s, c, 0.0]]), np.zeros(1)

    def twist_to_u(self, twist: Twist) -> np.ndarray:
        return np.array([twist.v, twist.w], dtype=float)

    def u_to_twist(self, u: np.ndarray) -> Twist:
        return Twist(float(u[0]), float(u[1]), 0.0)

    def actuator_names(self) -> tuple[str, ...]:
        return ("v", "w")

    def velocity_rows(self) -> tuple[np.ndarray, np.ndarray, tuple[str, ...]]:
        labels = ("v_max", "v_min", "w_max", "w_min", "wheel_r_max", "wheel_r_min", "wheel_l_max", "wheel_l_min")
        return self._G_vel, self._h_vel, labels  # type: ignore[attr-defined]

    def velocity_bounds(self) -> np.ndarray:
        return np.array([self.max_linear, self.max_angular])

    def accel_bounds(self) -> np.ndarray:
        return np.array([self.max_linear_accel, self.max_angular_accel])

    def accel_step(self, dt: float) -> tuple[float, ...]:
        return (self.max_linear_accel * dt, self.max_angular_accel * dt)

    # Scalar fast paths (same results as the generic numpy versions, ~10x faster
    # for two actuators; the generic ones are kept in RobotModel and tested against these).
    def _limits_ok(self, v: float, w: float, tol: float) -> bool:
        rim = self.wheel_radius * self.max_wheel_speed
        half = 0.5 * self.track_width
        return (
            abs(v) <= self.max_linear + tol
            and abs(w) <= self.max_angular + tol
            and abs(v) + half * abs(w) <= rim + tol
        )

    def clamp_to_velocity_limits(self, u: np.ndarray) -> np.ndarray:
        v = min(max(float(u[0]), -self.max_linear), self.max_linear)
        w = min(max(float(u[1]), -self.max_angular), self.max_angular)
        worst = (abs(v) + 0.5 * self.track_width * abs(w)) / (self.wheel_radius * self.max_wheel_speed)
        if worst > 1.0:
            v, w = v / worst, w / worst
        return np.array([v, w])

    def is_within_limits(self, u: np.ndarray, u_prev: np.ndarray | None, dt: float, tol: float = 1e-9) -> bool:
        if u_prev is None:
            return self._limits_ok(float(u[0]), float(u[1]), tol)
        return self.within_limits_vw(float(u[0]), float(u[1]), float(u_prev[0]), float(u_prev[1]),
                                     self.accel_step(dt), tol)

    def within_limits_vw(self, v: float, w: float, pv: float, pw: float, step: tuple[float, ...],
                         tol: float = 1e-9) -> bool:
        """:meth:`is_within_limits` of the command (v [m/s], w [rad/s]) after (pv, pw), in scalars; ``step`` is
        the tick's :meth:`accel_step` (a controller has it computed once per tick)."""
        if not self._limits_ok(v, w, tol):
            return False
        av, aw = step
        return abs(v - pv) <= av + tol and abs(w - pw) <= aw + tol

    def saturate(self, u: np.ndarray, u_prev: np.ndarray, dt: float) -> np.ndarray:
        pv, pw = self.clamp_to_velocity_limits(u_prev)
        av, aw = self.accel_step(dt)
        tv, tw = float(u[0]), float(u[1])
        if not math.isfinite(tv):
            tv = pv
        if not math.isfinite(tw):
            tw = pw
        tv = min(max(tv, -self.max_linear, pv - av), self.max_linear, pv + av)
        tw = min(max(tw, -self.max_angular, pw - aw), self.max_angular, pw + aw)
        if self._limits_ok(tv, tw, _ROUND_OFF):
            return np.array([tv, tw])
        return RobotModel.saturate(self, np.array([tv, tw]), np.array([pv, pw]), dt)

    def brake(self, u_prev: np.ndarray, dt: float) -> np.ndarray:
        pv, pw = self.clamp_to_velocity_limits(u_prev)
        av, aw = self.accel_step(dt)
        return np.array([pv - min(max(pv, -av), av), pw - min(max(pw, -aw), aw)])

    def wheel_speeds(self, twist: Twist) -> tuple[float, float]:
        """(right, left) wheel speeds [rad/s] of a body twist."""
        half = 0.5 * self.track_width
        return (
            (twist.v + twist.w * half) / self.wheel_radius,
            (twist.v - twist.w * half) / self.wheel_radius,
        )


@dataclass(frozen=True)
class Omnidirectional(RobotModel):
    r"""Holonomic base (mecanum-like); actuator vector ``u = (v, vy, w)``.

    :math:`J(\theta) = \mathrm{blockdiag}(R(\theta), 1)`. There is no
    nonholonomic row, so with a 2-D primary task over (x_dot, y_dot) the
    heading is a free (redundant) degree of freedom for a secondary task.

    Attributes:
        wheel_radius: r [m] (used for the wheel-speed rows).
        wheel_lever: lx + ly, half wheelbase plus half track [m].
        max_wheel_speed: |omega| limit of each wheel [rad/s]; the mecanum rows
            are |v| + |vy| + (lx + ly)|w| <= r omega_max.
    """

    wheel_radius: float = 0.05
    wheel_lever: float = 0.4
    max_wheel_speed: float = 40.0

    def __post_init__(self) -> None:
        super().__post_init__()
        check_fields(self, positive=("wheel_radius", "wheel_lever", "max_wheel_speed"))
        object.__setattr__(self, "n_u", 3)
        rows = [np.eye(3)[i] * sgn for i in range(3) for sgn in (1.0, -1.0)]
        h = [self.max_linear, self.max_linear, self.max_linear, self.max_linear, self.max_angular, self.max_angular]
        labels = ["v_max", "v_min", "vy_max", "vy_min", "w_max", "w_min"]
        k = self.wheel_lever
        for sx in (1.0, -1.0):
            for sy in (1.0, -1.0):
                for sw in (1.0, -1.0):
                    rows.append(np.array([sx, sy, sw * k]))
                    h.append(self.wheel_radius * self.max_wheel_speed)
                    labels.append(f"wheel_{'+' if sx > 0 else '-'}{'+' if sy > 0 else '-'}{'+' if sw > 0 else '-'}")
        object.__setattr__(self, "_G_vel", np.array(rows))
        object.__setattr__(self, "_h_vel", np.array(h))
        object.__setattr__(self, "_labels", tuple(labels))
        self._init_accel_rows()

    def jacobian(self, theta: float) -> np.ndarray:
        c, s = math.cos(theta), math.sin(theta)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    def actuator_map(self, theta: float) -> np.ndarray:
        c, s = math.cos(theta), math.sin(theta)
        return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])

    def equality_rows(self, theta: float) -> tuple[np.ndarray, np.ndarray]:
        return np.zeros((0, 3)), np.zeros(0)

    def twist_to_u(self, twist: Twist) -> np.ndarray:
        return np.array([twist.v, twist.vy, twist.w], dtype=float)

    def u_to_twist(self, u: np.ndarray) -> Twist:
        return Twist(float(u[0]), float(u[2]), float(u[1]))

    def actuator_names(self) -> tuple[str, ...]:
        return ("v", "vy", "w")

    def velocity_rows(self) -> tuple[np.ndarray, np.ndarray, tuple[str, ...]]:
        return self._G_vel, self._h_vel, self._labels  # type: ignore[attr-defined]

    def velocity_bounds(self) -> np.ndarray:
        return np.array([self.max_linear, self.max_linear, self.max_angular])

    def accel_bounds(self) -> np.ndarray:
        return np.array([self.max_linear_accel, self.max_linear_accel, self.max_angular_accel])

    def accel_step(self, dt: float) -> tuple[float, ...]:
        a = self.max_linear_accel * dt
        return (a, a, self.max_angular_accel * dt)
