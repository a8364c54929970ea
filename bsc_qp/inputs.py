"""One checker for every per-tick input of every controller, and the frozen value it returns.

:func:`check_inputs` is *total*: whatever it is given, it either returns a
:class:`TickInputs` whose every number is a finite float of sane size, or
raises :class:`~bsc_qp.exceptions.InvalidInput` naming the field. It never lets
an exception of numpy or Python escape (a ``10**400`` int, a string such as
``"0.05"``, a bool, an object whose ``__float__`` raises: all are bad input).

Policy, field by field (the one copy of this table: the docs' concepts page links here):

=======================  ===============================  ==============================================
field                    ``None`` means                   accepted values
=======================  ===============================  ==============================================
``pose``                 bad input                        a ``Pose2D`` of reals, |x|, |y|, |theta| <= 1e9
``operator``             absent (agent alone)             a ``Twist`` of reals, each <= 1e3 in size;
                                                          ``vy == 0`` on a differential drive
``autonomy``             absent (operator alone)          as ``operator``
``goal``                 no goal (distance = inf)         two reals (x, y), |.| <= 1e9 [m]
``obstacles``            no obstacles                     an (N, 2) array or sequence of reals, within 1e9 m;
                                                          an empty one (``[]``, shape (0,) or (0, 2)) = no obstacles
``obstacle_velocities``  every point static               an (N, 2) array matching ``obstacles``, |.| <= 1e3 [m/s]
``dt``                   bad input                        a real in (0, 10] [s]
``*_age_s``              never received (age = inf)       a real >= 0 (``inf`` = never received), <= 1e9 [s]
=======================  ===============================  ==============================================

"Real" means ``int``, ``float`` or a numpy integer / floating scalar; ``bool``
and ``numpy.bool_`` are rejected, and so is anything else (strings included).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import _compiled
from .exceptions import InvalidInput
from .types import Pose2D, Twist

__all__ = ["TickInputs", "check_inputs", "check_twist", "check_real", "fallback_dt", "SAFE_DT_S", "EMPTY_OBSTACLES"]

#: A ready-made "no obstacles" array of shape (0, 2).
EMPTY_OBSTACLES = np.zeros((0, 2))
EMPTY_OBSTACLES.flags.writeable = False

#: Positions and angles beyond this [m or rad] are not plausible: bad input.
MAX_COORDINATE = 1.0e9
#: Commands and point velocities beyond this [m/s or rad/s] are not plausible for any ground robot.
MAX_SPEED = 1.0e3
#: Ages beyond this (other than ``inf``) [s] are not plausible.
MAX_AGE_S = 1.0e9
#: Control periods above this [s] are not plausible.
MAX_DT_S = 10.0
#: The period [s] the braking fallback assumes when this tick's ``dt`` is itself bad input: the
#: shortest plausible control period (a 1 kHz loop), so the braking step a_max * SAFE_DT_S stays
#: within the acceleration limits of any real tick of 1 ms or more.
SAFE_DT_S = 1.0e-3

_REAL_TYPES = (int, float, np.integer, np.floating)
_NO_DIST = np.zeros(0)
_NO_DIST.flags.writeable = False
_FLOAT64 = np.dtype(np.float64)


@dataclass(frozen=True, slots=True)
class TickInputs:
    """One tick's inputs after :func:`check_inputs`: every number finite, of sane size, a float.

    Attributes:
        pose: Pose estimate (odometry frame).
        operator: Operator's body command, or None when absent.
        autonomy: Agent's body command, or None when absent.
        goal: Goal (x, y) [m] in the pose's frame, or None.
        obstacles_in_robot: Obstacle points (N, 2) [m], robot frame (N may be 0).
        obstacle_dist: Their distances from the robot's centre (N,) [m].
        obstacle_dist_min: The smallest of them [m] (inf when N = 0).
        obstacle_dist_max: The largest of them [m] (0 when N = 0).
        obstacle_velocities: Their velocities (N, 2) [m/s] over ground, in robot-frame axes,
            or None (every point static).
        dt: Control period [s].
        operator_age_s: Time since the latest operator command arrived [s] (inf: never).
        autonomy_age_s: Time since the latest agent command arrived [s] (inf: never).
        operator_latency_s: Latency of the operator's command, the time since it was *sent* [s]
            (0 when unknown).
    """

    pose: Pose2D
    operator: Twist | None
    autonomy: Twist | None
    goal: tuple[float, float] | None
    obstacles_in_robot: np.ndarray
    obstacle_dist: np.ndarray
    obstacle_dist_min: float
    obstacle_dist_max: float
    obstacle_velocities: np.ndarray | None
    dt: float
    operator_age_s: float
    autonomy_age_s: float
    operator_latency_s: float = 0.0

    @property
    def distance_to_goal_m(self) -> float:
        """Euclidean distance from the pose to the goal [m] (inf without a goal)."""
        g = self.goal
        return math.inf if g is None else math.hypot(g[0] - self.pose.x, g[1] - self.pose.y)

    def clearance_m(self, radius: float) -> float:
        """Distance from a footprint of ``radius`` [m] to the nearest point [m] (inf when none)."""
        return self.obstacle_dist_min - radius


def _real(field: str, obj: Any, v: Any, bound: float, what: str) -> float:
    """``v`` as a float with |v| <= bound, or InvalidInput naming ``field`` (``obj`` is shown)."""
    if type(v) is float:  # the common case first
        if -bound <= v <= bound:
            return v
    elif isinstance(v, bool) or isinstance(v, np.bool_) or not isinstance(v, _REAL_TYPES):
        raise InvalidInput(field, obj, f"{what} must be a real number, not {type(v).__name__}")
    elif -bound <= v <= bound:  # exact for Python ints of any size: no OverflowError
        return float(v)
    if v != v:
        raise InvalidInput(field, obj, f"{what} is NaN")
    raise InvalidInput(field, obj, f"{what} must be finite with magnitude <= {bound:g}")


def check_real(field: str, value: Any, bound: float) -> float:
    """``value`` as a float with |value| <= bound, or InvalidInput naming ``field``."""
    return _real(field, value, value, bound, field)


def check_twist(field: str, tw: Any, holonomic: bool) -> Twist | None:
    """A body command checked as ``operator``/``autonomy`` are (None passes as None)."""
    if tw is None:
        return None
    if not isinstance(tw, Twist):
        raise InvalidInput(field, tw, "expected a Twist or None")
    v, w, vy = tw.v, tw.w, tw.vy
    if type(v) is float and type(w) is float and type(vy) is float:
        if -MAX_SPEED <= v <= MAX_SPEED and -MAX_SPEED <= w <= MAX_SPEED and -MAX_SPEED <= vy <= MAX_SPEED:
            if vy != 0.0 and not holonomic:
                raise InvalidInput(field, tw, "vy must be 0 for a differential drive (it cannot move sideways)")
            return tw
    fv = _real(field, tw, v, MAX_SPEED, "v")
    fw = _real(field, tw, w, MAX_SPEED, "w")
    fvy = _real(field, tw, vy, MAX_SPEED, "vy")
    if fvy != 0.0 and not holonomic:
        raise InvalidInput(field, tw, "vy must be 0 for a differential drive (it cannot move sideways)")
    return Twist(fv, fw, fvy)


def _pose(pose: Any) -> Pose2D:
    if not isinstance(pose, Pose2D):
        raise InvalidInput("pose", pose, "expected a Pose2D")
    x, y, th = pose.x, pose.y, pose.theta
    b = MAX_COORDINATE
    if type(x) is float and type(y) is float and type(th) is float and -b <= x <= b and -b <= y <= b and -b <= th <= b:
        return pose
    return Pose2D(_real("pose", pose, x, b, "x"), _real("pose", pose, y, b, "y"), _real("pose", pose, th, b, "theta"))


def _goal(goal: Any) -> tuple[float, float] | None:
    if goal is None:
        return None
    if type(goal) is tuple and len(goal) == 2:  # the common case first: two floats of sane size, as they are
        gx, gy = goal
        b = MAX_COORDINATE
        if type(gx) is float and type(gy) is float and -b <= gx <= b and -b <= gy <= b:
            return goal
    if isinstance(goal, np.ndarray):
        if goal.shape != (2,):
            raise InvalidInput("goal", goal, f"expected shape (2,), got {goal.shape}")
        items: Sequence[Any] = goal.tolist() if goal.dtype.kind in "fiu" else list(goal)
    elif isinstance(goal, (tuple, list)):
        if len(goal) != 2:
            raise InvalidInput("goal", goal, f"expected two numbers (x, y), got {len(goal)}")
        items = goal
    else:
        raise InvalidInput("goal", goal, "expected two numbers (x, y) or None")
    return (_real("goal", goal, items[0], MAX_COORDINATE, "x"), _real("goal", goal, items[1], MAX_COORDINATE, "y"))


def _points(field: str, value: Any, bound: float) -> np.ndarray:
    """An (N, 2) float array of reals with |.| <= bound; N = 0 for an empty input."""
    if type(value) is np.ndarray and value.dtype is _FLOAT64 and value.ndim == 2 and value.shape[1] == 2:
        return value  # the common case first (its bound is checked with the distances)
    if isinstance(value, np.ndarray):
        arr = value
        if arr.dtype.kind not in "fiu":
            raise InvalidInput(field, value, f"expected real numbers, got dtype {arr.dtype}")
        if arr.dtype != np.float64:
            arr = arr.astype(np.float64)
    elif isinstance(value, (list, tuple)):
        rows = []
        for row in value:
            if not isinstance(row, (list, tuple, np.ndarray)) or len(row) != 2:
                raise InvalidInput(field, value, "expected (N, 2) points: every row two numbers")
            x = _real(field, value, row[0], bound, "a coordinate")
            rows.append((x, _real(field, value, row[1], bound, "a coordinate")))
        arr = np.array(rows, dtype=float).reshape(-1, 2)
    else:
        raise InvalidInput(field, value, "expected an (N, 2) array of numbers or None")
    if arr.ndim != 2 or arr.shape[1] != 2:
        if arr.size == 0 and arr.ndim <= 2:
            return EMPTY_OBSTACLES
        raise InvalidInput(field, value, f"expected shape (N, 2), got {arr.shape}")
    return arr


def _dt(dt: Any) -> float:
    if type(dt) is float and 0.0 < dt <= MAX_DT_S:
        return dt
    v = _real("dt", dt, dt, MAX_DT_S, "dt")
    if not v > 0.0:
        raise InvalidInput("dt", dt, f"must be a number of seconds in (0, {MAX_DT_S:g}]")
    return v


def _age(field: str, value: Any) -> float:
    if value is None:
        return math.inf  # never received
    if type(value) is float and 0.0 <= value <= MAX_AGE_S:
        return value
    if type(value) is float and value == math.inf:
        return value
    v = _real(field, value, value, MAX_AGE_S, "the age")
    if v < 0.0:
        raise InvalidInput(field, value, "must be >= 0 seconds (inf or None: never received)")
    return v


def check_inputs(
    pose: Any,
    operator: Any,
    autonomy: Any,
    goal: Any,
    obstacles: Any,
    dt: Any,
    operator_age_s: Any = 0.0,
    autonomy_age_s: Any = 0.0,
    obstacle_velocities: Any = None,
    operator_latency_s: Any = None,
    *,
    holonomic: bool = False,
) -> TickInputs:
    """Check every input of one tick (see the module docstring for the policy).

    Args:
        holonomic: True when the robot can move sideways (``vy`` allowed).

    Returns:
        The inputs as one frozen :class:`TickInputs`.

    Raises:
        InvalidInput: The first bad field, named, with the value and the problem.
    """
    return _check_inputs(_compiled.compiled(), pose, operator, autonomy, goal, obstacles, dt, operator_age_s,
                         autonomy_age_s, obstacle_velocities, operator_latency_s, holonomic)


def _check_inputs(
    kern: Any, pose: Any, operator: Any, autonomy: Any, goal: Any, obstacles: Any, dt: Any, operator_age_s: Any,
    autonomy_age_s: Any, obstacle_velocities: Any, operator_latency_s: Any, holonomic: bool,
) -> TickInputs:
    """:func:`check_inputs` with the obstacle distances computed by ``kern`` (the compiled core kernels, the same
    numbers in one pass) or, for None, by numpy (a controller passes the choice it was built with)."""
    field, value = "pose", pose
    try:
        p = _pose(pose)
        field, value = "operator", operator
        op = check_twist("operator", operator, holonomic)
        field, value = "autonomy", autonomy
        ag = check_twist("autonomy", autonomy, holonomic)
        field, value = "goal", goal
        g = _goal(goal)
        field, value = "obstacles", obstacles
        obs = EMPTY_OBSTACLES if obstacles is None else _points("obstacles", obstacles, MAX_COORDINATE)
        vel = None
        if obstacle_velocities is not None:
            field, value = "obstacle_velocities", obstacle_velocities
            vel = _points("obstacle_velocities", obstacle_velocities, MAX_SPEED)
            if vel.shape != obs.shape:
                raise InvalidInput(field, value, f"expected one velocity per obstacle point, shape {obs.shape}, "
                                   f"got {vel.shape}")
            if not vel.shape[0]:
                vel = None
        field, value = "obstacles", obstacles
        if obs.shape[0]:
            if kern is not None and obs.flags.c_contiguous and (vel is None or vel.flags.c_contiguous):
                dist = np.empty(obs.shape[0])  # the same numbers as the numpy lines below, in one pass
                dmin, dmax, vel_ok = kern.points_dist(dist, obs, vel, MAX_SPEED)
            else:
                x, y = obs[:, 0], obs[:, 1]
                dist = np.sqrt(x * x + y * y)  # (a coordinate beyond ~1e154 m overflows here: inf, bad input below)
                dmin, dmax = float(dist.min()), float(dist.max())
                vel_ok = vel is None or bool(-MAX_SPEED <= vel.min() and vel.max() <= MAX_SPEED)
            if not dmax <= MAX_COORDINATE:  # NaN fails this comparison too
                raise InvalidInput("obstacles", obstacles, f"contains NaN, inf or a point beyond {MAX_COORDINATE:g} m")
            if not vel_ok:
                raise InvalidInput("obstacle_velocities", obstacle_velocities,
                                   f"contains NaN, inf or a magnitude > {MAX_SPEED:g} m/s")
        else:
            dist, dmin, dmax = _NO_DIST, math.inf, 0.0
        field, value = "dt", dt
        dtf = _dt(dt)
        field, value = "operator_age_s", operator_age_s
        oa = _age("operator_age_s", operator_age_s)
        field, value = "autonomy_age_s", autonomy_age_s
        aa = _age("autonomy_age_s", autonomy_age_s)
        field, value = "operator_latency_s", operator_latency_s
        lat = 0.0 if operator_latency_s is None else _age("operator_latency_s", operator_latency_s)
        if lat == math.inf:
            raise InvalidInput(field, value, "must be a finite number of seconds >= 0 (None: unknown)")
    except InvalidInput:
        raise
    except Exception as exc:  # e.g. an object whose __float__ or __len__ raises: still bad input, named
        raise InvalidInput(field, value, f"could not be read ({type(exc).__name__}: {exc})") from None
    return TickInputs(p, op, ag, g, obs, dist, dmin, dmax, vel, dtf, oa, aa, lat)


def fallback_dt(dt: Any) -> float:
    """This tick's ``dt`` when it is valid, else :data:`SAFE_DT_S` (for the braking fallback)."""
    try:
        return _dt(dt)
    except Exception:
        return SAFE_DT_S
