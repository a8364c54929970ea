"""Imperfect hands: correlated steering noise, and the joystick's dead zone, saturation and steps."""

from __future__ import annotations

import math

import numpy as np

from ...kinematics import RobotModel
from ...types import Twist
from .params import OperatorParams

__all__ = ["SteeringNoise", "Joystick"]


def _clip(x: float, limit: float) -> float:
    """``float(np.clip(x, -limit, limit))`` for a scalar (NaN stays NaN), without numpy's overhead."""
    x = float(x)
    if x != x:
        return x
    return min(max(x, -limit), limit)


class SteeringNoise:
    """Yaw-rate noise: an Ornstein-Uhlenbeck process (std ``steering_noise_rad_per_s``, time ``noise_correlation_s``).

    Args:
        params: Operator traits.
        rng: Generator of the noise (the caller seeds it; :meth:`reset` does not rewind it).
    """

    def __init__(self, params: OperatorParams, rng: np.random.Generator) -> None:
        self.params = params
        self.rng = rng
        self.reset()

    def reset(self) -> None:
        """Noise state back to zero."""
        self._noise = 0.0
        self._t_last: float | None = None

    def step(self, t: float) -> float:
        """Advance the noise to time ``t`` and return it [rad/s]."""
        p = self.params
        if p.steering_noise_rad_per_s == 0.0 or not math.isfinite(t):
            return 0.0
        dt = 0.0 if self._t_last is None else max(0.0, t - self._t_last)
        self._t_last = t
        z = float(self.rng.standard_normal())
        if dt == 0.0 and self._noise == 0.0:
            self._noise = p.steering_noise_rad_per_s * z
        else:
            a = math.exp(-dt / p.noise_correlation_s)
            self._noise = a * self._noise + p.steering_noise_rad_per_s * math.sqrt(max(0.0, 1.0 - a * a)) * z
        return self._noise


class Joystick:
    """Dead zone, saturation and quantisation of the stick, then the robot's velocity limits.

    Args:
        params: Operator traits (``deadzone_fraction``, ``*_saturation``, ``*_steps``).
        robot: Robot model (full scale = ``max_linear``, ``max_angular``).
    """

    def __init__(self, params: OperatorParams, robot: RobotModel) -> None:
        self.params = params
        self.robot = robot
        names = robot.actuator_names()
        self._iv, self._iw = names.index("v"), names.index("w")

    def __call__(self, v: float, w: float) -> Twist:
        """The command the stick sends for the intended (v [m/s], w [rad/s])."""
        p = self.params
        robot = self.robot
        full_v = robot.max_linear
        full_w = robot.max_angular
        fv = _clip(v / full_v, p.linear_saturation)
        fw = _clip(w / full_w, p.angular_saturation)
        if abs(fv) < p.deadzone_fraction:
            fv = 0.0
        if abs(fw) < p.deadzone_fraction:
            fw = 0.0
        if p.linear_steps:
            fv = round(fv * p.linear_steps) / p.linear_steps
            fv = _clip(fv, p.linear_saturation)
        if p.angular_steps:
            fw = round(fw * p.angular_steps) / p.angular_steps
            fw = _clip(fw, p.angular_saturation)
        u = np.zeros(robot.n_u)
        u[self._iv] = fv * full_v
        u[self._iw] = fw * full_w
        u = robot.clamp_to_velocity_limits(u)
        return Twist(float(u[self._iv]), float(u[self._iw]), 0.0)
