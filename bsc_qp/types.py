"""Small value types shared by the whole library.

Frames: a :class:`Pose2D` is given in whatever world frame the caller uses
(odometry on a robot); a :class:`Twist` is a *body-frame* command
(``v`` forward [m/s], ``w`` yaw rate [rad/s], and ``vy`` lateral [m/s] for
holonomic bases, zero for a differential drive).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Pose2D", "Twist", "wrap_angle"]


def wrap_angle(angle: float) -> float:
    """Wrap an angle [rad] to the interval [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


@dataclass(frozen=True, slots=True)
class Pose2D:
    """Planar pose.

    Attributes:
        x: Position [m].
        y: Position [m].
        theta: Heading [rad], counter-clockwise from the frame's x axis.
    """

    x: float
    y: float
    theta: float

    def as_array(self) -> np.ndarray:
        """Return ``[x, y, theta]`` as a float array."""
        return np.array([self.x, self.y, self.theta], dtype=float)

    def is_finite(self) -> bool:
        """True when every field is a finite number."""
        return math.isfinite(self.x) and math.isfinite(self.y) and math.isfinite(self.theta)

    def to_local(self, points: np.ndarray) -> np.ndarray:
        """Express world points (N, 2) [m] in this pose's body frame."""
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        c, s = math.cos(self.theta), math.sin(self.theta)
        dx = pts[:, 0] - self.x
        dy = pts[:, 1] - self.y
        return np.column_stack((c * dx + s * dy, -s * dx + c * dy))

    def to_world(self, points: np.ndarray) -> np.ndarray:
        """Express body-frame points (N, 2) [m] in the world frame."""
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        c, s = math.cos(self.theta), math.sin(self.theta)
        return np.column_stack(
            (self.x + c * pts[:, 0] - s * pts[:, 1], self.y + s * pts[:, 0] + c * pts[:, 1])
        )


@dataclass(frozen=True, slots=True)
class Twist:
    """Body-frame velocity command.

    Attributes:
        v: Forward speed [m/s].
        w: Yaw rate [rad/s].
        vy: Lateral speed [m/s] (holonomic bases only; 0 for a differential drive).
    """

    v: float
    w: float
    vy: float = 0.0

    def as_array(self) -> np.ndarray:
        """Return ``[v, vy, w]`` as a float array (body frame)."""
        return np.array([self.v, self.vy, self.w], dtype=float)

    def is_finite(self) -> bool:
        """True when every field is a finite number."""
        return math.isfinite(self.v) and math.isfinite(self.w) and math.isfinite(self.vy)

    @staticmethod
    def zero() -> Twist:
        """The zero command."""
        return Twist(0.0, 0.0, 0.0)
