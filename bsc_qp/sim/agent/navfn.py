"""The local planner: a navigation function over a rolling grid around the robot (the nav stack's navfn).

When the straight line to the target is blocked, Dijkstra
(``scipy.sparse.csgraph``) runs over a ``planner_window_m`` square grid around
the robot, scan points inflated by the footprint: to the target's cell if it
is inside and reachable, else to the window-edge cell minimising path length
plus straight-line rest (unknown space counts as free). The carrot is the
furthest visible path point within ``lookahead_m``; the plan is kept in the
odometry frame and re-run every ``replan_period_s``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from ...types import Pose2D
from .clearance import visible_many
from .config import DWAConfig

__all__ = ["NavigationFunction"]

#: A plan: (pose it was made at (x, y, theta) in odometry, path length per cell [m], predecessor per cell).
Plan = tuple[tuple[float, float, float], np.ndarray, np.ndarray]


#: Grid graphs by (planner_window_m, planner_resolution_m): building one takes milliseconds, so it is done
#: once per process (:func:`_grid_graph`); each planner copies the matrix, whose weights it rewrites.
_GRAPHS: dict[tuple[float, float], tuple[Any, tuple]] = {}


def _grid_graph(window_m: float, resolution_m: float) -> tuple[Any, tuple]:
    """Constant 8-connected grid graph of a planner window (weights in cells) and its index arrays.

    Returns:
        (csr matrix, (n, cell edge count, edge rows, edge cols, edge weights, source cols, cell x, cell y,
        window-edge mask)); the arrays must not be written to.
    """
    n = int(math.ceil(window_m / resolution_m))
    n += 1 - n % 2  # odd: the robot sits on the centre cell
    idx = np.arange(n * n).reshape(n, n)
    rows, cols, wts = [], [], []
    for dy, dx, wgt in ((0, 1, 1.0), (1, 0, 1.0), (1, 1, math.sqrt(2.0)), (1, -1, math.sqrt(2.0))):
        a = idx[max(0, -dy) : n - max(0, dy), max(0, -dx) : n - max(0, dx)]
        b = idx[max(0, dy) : n - max(0, -dy), max(0, dx) : n - max(0, -dx)]
        rows += [a.ravel(), b.ravel()]
        cols += [b.ravel(), a.ravel()]
        wts += [np.full(a.size, wgt)] * 2
    nn = n * n
    rows.append(np.full(nn, nn))  # virtual source -> every cell (weights set per plan)
    cols.append(np.arange(nn))
    wts.append(np.ones(nn))
    from scipy.sparse import csr_matrix  # scipy lazily: ~0.1 s to import, only needed to plan a detour

    g = csr_matrix((np.concatenate(wts), (np.concatenate(rows), np.concatenate(cols))), shape=(nn + 1, nn + 1))
    g.sort_indices()
    n_cell_edges = int(g.indptr[nn])  # the virtual source's row comes last
    g_rows = np.repeat(np.arange(nn), np.diff(g.indptr[: nn + 1]))
    g_cols = g.indices[:n_cell_edges].copy()
    g_w = g.data[:n_cell_edges].copy()
    src_cols = g.indices[n_cell_edges:].copy()
    centres = (np.arange(n) - (n - 1) // 2) * resolution_m
    p_x = np.tile(centres, n)  # flat index = iy * n + ix
    p_y = np.repeat(centres, n)
    edge = np.zeros((n, n), dtype=bool)
    edge[0, :] = edge[-1, :] = edge[:, 0] = edge[:, -1] = True
    arrays = (g_rows, g_cols, g_w, src_cols, p_x, p_y, edge.ravel())
    for a in arrays:
        a.flags.writeable = False
    return g, (n, n_cell_edges, *arrays)


class NavigationFunction:
    """Grid navigation function around the robot, re-planned every ``replan_period_s``.

    Args:
        config: Planner settings (``planner_resolution_m``, ``planner_window_m``, ``replan_period_s``,
            ``lookahead_m``, ``dt``).
        safe_m: Footprint radius + margin [m]: the inflation of scan points.

    Attributes:
        replans: Number of planner runs since :meth:`reset`.
    """

    def __init__(self, config: DWAConfig, safe_m: float) -> None:
        self.config = config
        self.safe_m = safe_m
        self._graph: Any = None  # built on the first plan (:meth:`_build_graph`): most episodes never plan
        self.reset()

    def reset(self) -> None:
        """Forget the plan and the run count."""
        self._nav: Plan | None = None
        self._replan_left_s = 0.0  # time until the planner runs again [s]
        self.replans = 0

    @property
    def active(self) -> bool:
        """True while a plan is held (the robot follows a detour)."""
        return self._nav is not None

    def drop(self) -> None:
        """Forget the plan (the target is in sight again, or a recovery runs)."""
        self._nav = None

    def navigate(
        self, pose: Pose2D, target: np.ndarray, seen: np.ndarray
    ) -> tuple[np.ndarray, Callable[[np.ndarray, np.ndarray], np.ndarray]] | None:
        """Carrot on the planned path and a nav-function lookup (robot frame), or None without a plan.

        The navigation function (path length to the target through the inflated
        grid [m]) is re-planned every ``replan_period_s`` and kept in the odometry
        frame in between. The carrot follows the planner's predecessors from the
        robot's cell for ``lookahead_m`` of path.

        Args:
            pose: Robot pose (odometry frame).
            target: Target in the robot frame [m].
            seen: Scan points (and virtual obstacles) in the robot frame (N, 2) [m].
        """
        c = self.config
        self._replan_left_s -= c.dt
        if self._nav is None or self._replan_left_s <= 0.0:
            self._nav = self._plan_field(pose, target, seen)
            self.replans += 1
            self._replan_left_s = c.replan_period_s
        if self._nav is None:
            return None
        (px0, py0, pth), field, pred = self._nav
        n, res = self._pn, c.planner_resolution_m
        half = (n - 1) // 2
        # the robot in the planning frame, and the planning grid in the robot frame
        tx0, ty0 = (float(v) for v in Pose2D(px0, py0, pth).to_local(np.array((pose.x, pose.y)))[0])
        robot_in_plan = Pose2D(tx0, ty0, pose.theta - pth)
        jx = min(max(int(round(tx0 / res)) + half, 0), n - 1)
        jy = min(max(int(round(ty0 / res)) + half, 0), n - 1)
        cell = jy * n + jx
        chain = [cell]
        for _ in range(int(c.lookahead_m / res)):
            nxt = int(pred[chain[-1]])
            if nxt < 0 or nxt >= n * n:
                break
            chain.append(nxt)
        idx = np.asarray(chain)
        path = robot_in_plan.to_local(np.column_stack((self._p_x[idx], self._p_y[idx])))
        # carrot: the furthest path point (within lookahead of path) in line of sight
        ok = visible_many(path, seen, self.safe_m)
        k = int(np.flatnonzero(ok)[-1]) if ok.any() else min(1, len(path) - 1)
        carrot = path[k]

        def lookup(x: np.ndarray, y: np.ndarray) -> np.ndarray:
            XY = robot_in_plan.to_world(np.column_stack((x, y)))
            ix = np.clip(np.rint(XY[:, 0] / res).astype(np.intp) + half, 0, n - 1)
            iy = np.clip(np.rint(XY[:, 1] / res).astype(np.intp) + half, 0, n - 1)
            return field[iy * n + ix]

        return carrot, lookup

    def _build_graph(self) -> None:
        """The planner window's graph: this planner's own copy of the (cached) one for its grid."""
        c = self.config
        key = (c.planner_window_m, c.planner_resolution_m)
        if key not in _GRAPHS:
            _GRAPHS[key] = _grid_graph(c.planner_window_m, c.planner_resolution_m)
        g, (self._pn, self._n_cell_edges, self._g_rows, self._g_cols, self._g_w, self._src_cols, self._p_x,
            self._p_y, self._p_edge) = _GRAPHS[key]
        self._graph = g.copy()  # its edge weights are rewritten per plan; the rest is shared read-only

    def _plan_field(self, pose: Pose2D, target: np.ndarray, seen: np.ndarray) -> Plan | None:
        """Navigation function over the planner window by one Dijkstra run from a virtual source.

        The virtual source connects to the target's cell (cost 0, when inside the
        window) and to every window-edge cell (cost = straight-line distance to the
        target: unknown space beyond the window counts as free), so each cell gets
        the shortest known-obstacle-free path length to the target.
        """
        c = self.config
        if self._graph is None:
            self._build_graph()
        n, res = self._pn, c.planner_resolution_m
        half = (n - 1) // 2
        nn = n * n
        ij = np.rint(seen / res).astype(np.intp) + half
        inside = (ij[:, 0] >= 0) & (ij[:, 0] < n) & (ij[:, 1] >= 0) & (ij[:, 1] < n)
        occupied = np.zeros((n, n), dtype=bool)
        occupied[ij[inside, 1], ij[inside, 0]] = True
        from scipy import ndimage

        clearance = ndimage.distance_transform_edt(~occupied, sampling=res)
        start = half * n + half
        # a robot already closer than the threshold may still use cells no worse than its own
        thr = min(self.safe_m + 0.5 * res, float(clearance[half, half]))
        free = (clearance >= thr).ravel()
        free[start] = True
        data = self._graph.data
        data[: self._n_cell_edges] = np.where(free[self._g_rows] & free[self._g_cols], self._g_w, np.inf)
        src = np.where(self._p_edge & free, np.hypot(self._p_x - target[0], self._p_y - target[1]) / res, np.inf)
        jx, jy = int(round(target[0] / res)) + half, int(round(target[1] / res)) + half
        if 0 <= jx < n and 0 <= jy < n and free[jy * n + jx]:
            src[jy * n + jx] = 0.0
        data[self._n_cell_edges :] = src[self._src_cols]
        from scipy.sparse.csgraph import dijkstra

        dist, pred = dijkstra(self._graph, directed=True, indices=nn, return_predecessors=True)
        field = dist[:nn] * res
        if not math.isfinite(field[start]):
            return None
        finite = np.isfinite(field)
        field = np.where(finite, field, float(np.max(field[finite])) + c.planner_window_m)
        return (pose.x, pose.y, pose.theta), field, pred[:nn]
