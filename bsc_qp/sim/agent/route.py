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
        self._wp_key: tuple | None = None  # (goal, route) of the cached waypoints (immutable routes only)
        self._wps = np.zeros((0, 2))
        self._wp_list: list[tuple[float, float]] = []
        self._wp_src: np.ndarray | None = None  # the array the lists and suffix lengths below belong to
        self._rest_m: dict[int, float] = {}

    def reset(self) -> None:
        """Back to the first waypoint."""
        self.index = 0

    def waypoints(self, goal: tuple[float, float], route: Sequence[tuple[float, float]] | None) -> np.ndarray:
        """:func:`waypoints`, cached while the goal and the route stay the same (a route given as a tuple of
        tuples of numbers is immutable, so the same object means the same waypoints; others are rebuilt)."""
        key = self._wp_key
        if key is not None and key[1] is route and key[0] == goal:  # checked immutable when cached
            return self._wps
        immutable = route is None or (isinstance(route, tuple) and all(
            isinstance(p, tuple) and all(isinstance(v, (float, int)) for v in p) for p in route))
        wps = waypoints(goal, route)
        if immutable:
            self._wps = wps
            self._wp_key = (tuple(goal), route)
        return wps

    def _lists(self, wps: np.ndarray) -> list[tuple[float, float]]:
        """The waypoints as Python floats (the same values; scalar arithmetic on them is numpy's, bit for bit)."""
        if wps is not self._wp_src:
            self._wp_src = wps
            self._wp_list = [(float(x), float(y)) for x, y in wps.tolist()]
            self._rest_m = {}
        return self._wp_list

    def advance(self, pose: Pose2D, wps: np.ndarray) -> None:
        """Leave reached waypoints, and those the robot is already past along the next segment."""
        c = self.config
        pts = self._lists(wps)
        n = len(pts)
        i = min(self.index, n - 1)
        while i < n - 1:
            ax, ay = pts[i]
            bx, by = pts[i + 1]
            d = math.hypot(ax - pose.x, ay - pose.y)
            passed = (pose.x - ax) * (bx - ax) + (pose.y - ay) * (by - ay) > 0.0
            if d < c.waypoint_reached_m or (passed and d < c.lookahead_m):
                i += 1
            else:
                break
        self.index = i

    def remaining(self, pose: Pose2D, wps: np.ndarray) -> float:
        """Route distance left [m]: to the next waypoint, then along the rest."""
        pts = self._lists(wps)
        i = self.index
        d = math.hypot(pts[i][0] - pose.x, pts[i][1] - pose.y)
        if i < len(pts) - 1:
            rest = self._rest_m.get(i)
            if rest is None:  # the same numpy sum as ever, once per waypoint
                seg = np.diff(wps[i:], axis=0)
                rest = self._rest_m[i] = float(np.sum(np.hypot(seg[:, 0], seg[:, 1])))
            d += rest
        return d

    def carrot(self, pose: Pose2D, wps: np.ndarray, pts: np.ndarray) -> tuple[float, float]:
        """The furthest waypoint from the current one on that is within the lookahead and in sight."""
        wl = self._lists(wps)
        i = self.index
        best = i
        j = i + 1
        while j < len(wl) and math.hypot(wl[j][0] - pose.x, wl[j][1] - pose.y) <= self.config.lookahead_m:
            j += 1
        if j - 1 > i:
            c, s = math.cos(pose.theta), math.sin(pose.theta)
            for k in range(j - 1, i, -1):
                dx, dy = wl[k][0] - pose.x, wl[k][1] - pose.y  # Pose2D.to_local, in scalars
                if visible((c * dx + s * dy, -s * dx + c * dy), pts, self.sight_m):
                    best = k
                    break
        return wl[best]
