"""Route tracking: the global plan's waypoints, progress along them and the carrot to steer for.

With a ``route`` (waypoints ending at the goal) the target is a carrot: the
furthest waypoint ahead within ``lookahead_m`` that is in line of sight;
reached or passed waypoints are left behind for good (until :meth:`RouteTracker.reset`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ...types import Pose2D
from .clearance import visible
from .config import DWAConfig

__all__ = ["RouteTracker", "waypoints"]


def waypoints(goal: tuple[float, float], route: Sequence[tuple[float, float]] | None) -> np.ndarray:
    """The route's finite waypoints (M, 2) ending at the goal (just the goal without a route)."""
    g = np.array([goal], dtype=float)
    if route is None or len(route) == 0:
        return g
    wps = np.asarray(route, dtype=float).reshape(-1, 2)
    wps = wps[np.isfinite(wps).all(axis=1)]
    if len(wps) == 0:
        return g
    if math.hypot(wps[-1, 0] - goal[0], wps[-1, 1] - goal[1]) > 1e-9:
        wps = np.vstack((wps, g))
    return wps


class RouteTracker:
    """Which waypoint is next (state: :attr:`index`), the distance left, and the carrot.

    Args:
        config: Planner settings (``waypoint_reached_m``, ``lookahead_m``).
        sight_m: Clearance a line of sight needs from every scan point [m].
    """

    def __init__(self, config: DWAConfig, sight_m: float) -> None:
        self.config = config
        self.sight_m = sight_m
        self.index = 0

    def reset(self) -> None:
        """Back to the first waypoint."""
        self.index = 0

    def advance(self, pose: Pose2D, wps: np.ndarray) -> None:
        """Leave reached waypoints, and those the robot is already past along the next segment."""
        c = self.config
        i = min(self.index, len(wps) - 1)
        while i < len(wps) - 1:
            ax, ay = wps[i]
            d = math.hypot(ax - pose.x, ay - pose.y)
            passed = (pose.x - ax) * (wps[i + 1, 0] - ax) + (pose.y - ay) * (wps[i + 1, 1] - ay) > 0.0
            if d < c.waypoint_reached_m or (passed and d < c.lookahead_m):
                i += 1
            else:
                break
        self.index = i

    def remaining(self, pose: Pose2D, wps: np.ndarray) -> float:
        """Route distance left [m]: to the next waypoint, then along the rest."""
        i = self.index
        d = math.hypot(wps[i, 0] - pose.x, wps[i, 1] - pose.y)
        if i < len(wps) - 1:
            seg = np.diff(wps[i:], axis=0)
            d += float(np.sum(np.hypot(seg[:, 0], seg[:, 1])))
        return d

    def carrot(self, pose: Pose2D, wps: np.ndarray, pts: np.ndarray) -> tuple[float, float]:
        """The furthest waypoint from the current one on that is within the lookahead and in sight."""
        i = self.index
        best = i
        j = i + 1
        while j < len(wps) and math.hypot(wps[j, 0] - pose.x, wps[j, 1] - pose.y) <= self.config.lookahead_m:
            j += 1
        for k in range(j - 1, i, -1):
            if visible(pose.to_local(wps[k])[0], pts, self.sight_m):
                best = k
                break
        return float(wps[best, 0]), float(wps[best, 1])
