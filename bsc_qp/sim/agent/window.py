r"""The dynamic window: the (v, w) samples reachable in one control period, and saturation to the limits.

Velocities reachable within ``dt`` from the current command,
:math:`[v_0 \pm \dot v_{max} dt] \times [w_0 \pm \dot w_{max} dt]`, intersected
with the speed limits (forward only), sampled on a ``samples_v x samples_w``
grid (``w = 0`` included when inside); samples violating the wheel-speed rows
are dropped. Toward the final goal the top speed is also Fox et al.'s
admissible speed: one that can still stop on the goal.
"""

from __future__ import annotations

import math

import numpy as np

from ...kinematics import RobotModel
from ...types import Twist
from .config import DWAConfig

__all__ = ["DynamicWindow"]


class DynamicWindow:
    """Samples of the dynamic window and saturation of (v, w) for any robot model (``vy = 0``).

    Args:
        robot: Robot model (speed, acceleration and wheel-speed limits, ``saturate``).
        config: Planner settings (``dt``, ``samples_v``, ``samples_w``, ``goal_tolerance_m``).
    """

    def __init__(self, robot: RobotModel, config: DWAConfig) -> None:
        self.robot = robot
        self.config = config
        # velocity rows restricted to (v, w) with vy = 0, for any model
        G, h, _ = robot.velocity_rows()
        names = robot.actuator_names()
        self._iv, self._iw = names.index("v"), names.index("w")
        self._Gv = np.ascontiguousarray(G[:, self._iv])[:, None]
        self._Gw = np.ascontiguousarray(G[:, self._iw])[:, None]
        self._h_vel = np.asarray(h, dtype=float)[:, None] + 1e-9

    def samples(self, v_prev: float, w_prev: float, goal_dist_m: float | None) -> tuple[np.ndarray, np.ndarray]:
        """Feasible (V, W) samples [m/s, rad/s] around the current command (both empty when none is).

        Args:
            v_prev: Current forward speed [m/s] (centre of the window).
            w_prev: Current yaw rate [rad/s].
            goal_dist_m: Distance to the final goal when it is the target [m] (caps the speed so the
                robot can stop on it), else None.
        """
        c = self.config
        robot = self.robot
        v_max, w_max = float(robot.max_linear), float(robot.max_angular)
        dv, dw = robot.max_linear_accel * c.dt, robot.max_angular_accel * c.dt
        v0 = min(max(v_prev, -v_max), v_max)
        w0 = min(max(w_prev, -w_max), w_max)
        v_lo, v_hi = max(0.0, v0 - dv), min(v_max, v0 + dv)
        if v_lo > v_hi:  # moving backwards faster than allowed: brake toward the floor
            v_lo = v_hi
        if goal_dist_m is not None:  # Fox et al.'s admissible speed, applied to the goal: able to stop on it
            v_stop = math.sqrt(2.0 * robot.max_linear_accel * max(goal_dist_m - 0.5 * c.goal_tolerance_m, 0.0))
            v_hi = max(v_lo, min(v_hi, v_stop))
        w_lo, w_hi = max(-w_max, w0 - dw), min(w_max, w0 + dw)
        vs = np.linspace(v_lo, v_hi, c.samples_v)
        ws = np.linspace(w_lo, w_hi, c.samples_w)
        if w_lo < 0.0 < w_hi:
            ws[np.argmin(np.abs(ws))] = 0.0
        V = np.repeat(vs, c.samples_w)
        W = np.tile(ws, c.samples_v)
        feasible = np.all(self._Gv * V + self._Gw * W <= self._h_vel, axis=0)
        if not feasible.all():
            V, W = V[feasible], W[feasible]
        return V, W

    def saturate(self, v: float, w: float, v_prev: float, w_prev: float) -> Twist:
        """(v, w) clipped to the speed, wheel-speed and acceleration limits from (v_prev, w_prev)."""
        robot = self.robot
        u = np.zeros(robot.n_u)
        up = np.zeros(robot.n_u)
        u[self._iv], u[self._iw] = v, w
        up[self._iv], up[self._iw] = v_prev, w_prev
        s = robot.saturate(u, up, self.config.dt)
        return Twist(float(s[self._iv]), float(s[self._iw]), 0.0)
