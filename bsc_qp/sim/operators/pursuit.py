r"""Route following by pure pursuit: progress along the map-frame route and the carrot ahead.

The operator steers toward a carrot ``lookahead_m`` ahead along the route:
curvature :math:`\kappa = 2 y_c / \ell^2` for a carrot at :math:`(x_c, y_c)` in
the robot frame, :math:`\ell = |(x_c, y_c)|` (the steering itself is in
:mod:`.intent`). Progress never goes back.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ...exceptions import ConfigurationError

__all__ = ["RoutePursuit"]


class RoutePursuit:
    """Progress (segment, arc position) on a polyline route and the carrot ``lookahead_m`` ahead.

    Args:
        route: Waypoints (M, 2) in the MAP frame; the last one is where the operator stops.
        lookahead_m: Carrot distance along the route [m].

    Raises:
        ConfigurationError: The route is empty or not finite.
    """

    def __init__(self, route: Sequence[tuple[float, float]], lookahead_m: float) -> None:
        wps = np.asarray(route, dtype=float).reshape(-1, 2)
        if len(wps) == 0 or not np.isfinite(wps).all():
            raise ConfigurationError("route", route, "needs at least one finite (x, y) waypoint")
        self.waypoints = wps
        self.lookahead_m = lookahead_m
        self._seg_len = np.hypot(*np.diff(wps, axis=0).T) if len(wps) > 1 else np.zeros(0)
        # the same values as Python floats for the per-tick scalar arithmetic (identical results, less overhead)
        self._wl: list[tuple[float, float]] = [(float(x), float(y)) for x, y in wps.tolist()]
        self._ll: list[float] = [float(v) for v in self._seg_len.tolist()]
        self.reset()

    def reset(self) -> None:
        """Back to the first segment."""
        self._seg = 0

    def progress(self, x: float, y: float) -> tuple[int, float]:
        """Segment index and arc position on it [m] of the robot's projection (never goes back)."""
        wps = self._wl
        seg_len = self._ll
        if len(wps) == 1:
            return 0, 0.0
        best_i, best_s, best_d = self._seg, 0.0, math.inf
        for i in range(self._seg, min(self._seg + 3, len(wps) - 1)):
            ax, ay = wps[i]
            L = seg_len[i]
            if L < 1e-9:
                s, d = 0.0, math.hypot(x - ax, y - ay)
            else:
                ux, uy = (wps[i + 1][0] - ax) / L, (wps[i + 1][1] - ay) / L
                s = min(max((x - ax) * ux + (y - ay) * uy, 0.0), L)
                d = math.hypot(x - ax - s * ux, y - ay - s * uy)
            if d < best_d - 1e-9:
                best_i, best_s, best_d = i, s, d
        # a segment whose end has been reached is done
        while best_i < len(wps) - 2 and best_s >= seg_len[best_i] - 1e-9:
            best_i, best_s = best_i + 1, 0.0
        self._seg = best_i
        return best_i, best_s

    def carrot(self, i: int, s: float) -> tuple[float, float]:
        """Point ``lookahead_m`` along the route from segment ``i`` at ``s`` (the last waypoint at most)."""
        wps = self._wl
        if len(wps) == 1:
            return wps[0]
        left = self.lookahead_m
        while i < len(wps) - 1:
            L = self._ll[i]
            if s + left <= L or i == len(wps) - 2:
                f = min(s + left, L) / L if L > 1e-9 else 1.0
                a, b = wps[i], wps[i + 1]
                return float(a[0] + f * (b[0] - a[0])), float(a[1] + f * (b[1] - a[1]))
            left -= L - s
            i, s = i + 1, 0.0
        return wps[-1]
