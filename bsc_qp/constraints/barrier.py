r"""Obstacle barrier: discrete-time control-barrier half-planes from obstacle points.

For an obstacle point :math:`p_i` (robot frame) the barrier is the gap
:math:`h_i = \|p_i\| - r - \delta` between the footprint (radius r) plus the
safety distance :math:`\delta` and the point. The point moves with velocity
:math:`v_i` (over ground, robot-frame axes; zero when no velocities are given:
**every point is assumed static then**), the footprint's centre with
:math:`v_b`. Asking :math:`h_i(k+1) \ge (1-\gamma) h_i(k)` over one tick, with
:math:`\|p + dt(v_i - v_b)\| \ge n^T (p + dt(v_i - v_b))`
(:math:`n = p/\|p\|`, which makes the row conservative), gives the linear row

.. math:: (R(\theta) n_i)^T (\dot x, \dot y) - s \le \gamma\, h_i / dt + n_i^T v_i,

with :math:`\gamma = \min(1, \lambda\, dt)`. A point that approaches
(:math:`n_i^T v_i < 0`) tightens its row by its approach speed, so the
robot keeps the safety distance by backing off as fast as the point comes
(within the acceleration limits; the slack takes what they cannot). One shared
slack :math:`s \ge 0` is penalised by ``slack_linear`` s + 1/2
``slack_quadratic`` s^2, so a tight scene still has a defined answer (the
exact-penalty linear term keeps :math:`s = 0` whenever the rows can hold
together with the hard limits).

Rotation does not move a circular footprint centred on the rotation axis, so
the yaw rate does not enter.
"""

from __future__ import annotations

import math

import numpy as np

from .. import _compiled
from .._checks import nonnegative, positive
from ..context import TickContext
from ..exceptions import ConfigurationError
from ..kinematics import RobotModel
from .base import Constraint, FillReport, RowFiller

__all__ = ["ObstacleBarrier"]

_CENTRE_NOTE = "obstacle point at the robot's centre ignored (no direction to keep away from)"


class ObstacleBarrier(Constraint):
    """Barrier rows from obstacle points in the robot frame (see the module docstring for the row).

    To keep a fixed QP shape, at most ``max_points`` rows are emitted: the
    nearest point in each of ``max_points`` equal angular sectors, among points
    whose gap is below ``influence_m`` (all of them, in input order, when there
    are no more than ``max_points``); unused rows are ``0 x <= 1``. The last row
    is the slack's sign, ``-s <= 0`` (label ``slack_nonneg``).

    Args:
        safety_distance_m: delta [m], kept between footprint and obstacles.
        decay_rate_per_s: lambda [1/s]; larger lets the robot approach faster.
            None (default) picks ``0.9 * max_linear_accel / max_linear`` of the
            robot: along the barrier's profile v = lambda h the needed
            deceleration is lambda v, so this is the fastest rate that the
            acceleration limit can follow from top speed (10 % margin).
        max_points: Number of barrier rows (sectors).
        influence_m: Points whose gap exceeds this [m] emit no row.
        slack_linear: Linear slack penalty [cost]/[m/s].
        slack_quadratic: Quadratic slack penalty [cost]/[m/s]^2.
    """

    name = "obstacle_barrier"

    def __init__(
        self,
        safety_distance_m: float = 0.05,
        decay_rate_per_s: float | None = None,
        max_points: int = 16,
        influence_m: float = 1.5,
        slack_linear: float = 1.0e3,
        slack_quadratic: float = 1.0e2,
    ) -> None:
        if isinstance(max_points, bool) or not isinstance(max_points, (int, np.integer)) or max_points < 1:
            raise ConfigurationError("max_points", max_points, "must be an int >= 1")
        self.safety_distance_m = nonnegative("safety_distance_m", safety_distance_m)
        self.influence_m = nonnegative("influence_m", influence_m)
        self.decay_rate_per_s = None if decay_rate_per_s is None else positive("decay_rate_per_s", decay_rate_per_s)
        self.slack_linear = positive("slack_linear", slack_linear)
        self.slack_quadratic = positive("slack_quadratic", slack_quadratic)
        self.max_points = int(max_points)
        self._labels = tuple(f"obstacle_{k}" for k in range(max_points)) + ("slack_nonneg",)
        self._kernels = _compiled.compiled()  # the sector choice compiled (bsc_qp._core_kernels), the same rows

    def decay_rate(self, robot: RobotModel) -> float:
        """lambda [1/s] used with this robot."""
        if self.decay_rate_per_s is not None:
            return self.decay_rate_per_s
        return 0.9 * robot.max_linear_accel / robot.max_linear

    def labels(self, robot: RobotModel | None = None) -> tuple[str, ...]:
        return self._labels

    def select_points(self, obstacles_in_robot: np.ndarray, radius: float) -> np.ndarray:
        """Points that get a row: nearest per angular sector within the influence range, (M, 2)."""
        pts = np.asarray(obstacles_in_robot, dtype=float).reshape(-1, 2)
        dist = np.sqrt(pts[:, 0] * pts[:, 0] + pts[:, 1] * pts[:, 1])
        idx, _ = self.select(pts, dist, radius, float(dist.min(initial=np.inf)), float(dist.max(initial=0.0)))
        return pts if idx is None else pts[idx]

    def select(
        self, pts: np.ndarray, dist: np.ndarray, radius: float, dmin: float, dmax: float
    ) -> tuple[np.ndarray | None, bool]:
        """Indices of the points that get a row (None: all, in input order) and whether a point
        at the robot's centre was dropped. ``dmin``, ``dmax``: the extremes of ``dist`` [m]."""
        n = pts.shape[0]
        if n == 0:
            return None, False
        reach = radius + self.safety_distance_m + self.influence_m
        centre = False
        idx: np.ndarray | None = None
        if not (dmin > 1e-9 and dmax <= reach):
            centre = dmin <= 1e-9
            idx = np.flatnonzero((dist > 1e-9) & (dist <= reach))
            n = idx.shape[0]
        if n <= self.max_points:
            return idx, centre
        p = pts if idx is None else pts[idx]
        d = dist if idx is None else dist[idx]
        ang = np.arctan2(p[:, 1], p[:, 0])
        if self._kernels is not None:
            chosen = np.empty(self.max_points, dtype=np.int64)
            k = self._kernels.barrier_select(chosen, ang, np.ascontiguousarray(d, dtype=float), self.max_points,
                                             reach)
            if k >= 0:
                return (chosen[:k] if idx is None else idx[chosen[:k]]), centre
        scale = self.max_points / (2.0 * math.pi)
        sector = np.minimum(((ang + math.pi) * scale).astype(np.int64), self.max_points - 1)
        # sort by (sector, distance) with one float key; distances are below the
        # influence range, so sector * (range + 1) + distance keeps sectors apart
        order = np.argsort(sector * (reach + 1.0) + d, kind="stable")
        ss = sector[order]
        first = np.empty(ss.shape[0], dtype=bool)
        first[0] = True
        np.not_equal(ss[1:], ss[:-1], out=first[1:])
        chosen = order[first]
        return (chosen if idx is None else idx[chosen]), centre

    def fill(self, ctx: TickContext, G: np.ndarray, h: np.ndarray) -> FillReport:
        robot = ctx.robot
        m = self.max_points
        G.fill(0.0)
        h.fill(1.0)
        inp = ctx.inputs
        pts, dist, vel = inp.obstacles_in_robot, inp.obstacle_dist, inp.obstacle_velocities
        idx, centre = self.select(pts, dist, robot.radius, inp.obstacle_dist_min, inp.obstacle_dist_max)
        if idx is not None:
            pts, dist = pts[idx], dist[idx]
            if vel is not None:
                vel = vel[idx]
        k = pts.shape[0]
        if k:
            c, s = ctx.cos, ctx.sin
            dt = ctx.dt
            normals = pts * (1.0 / dist)[:, None]
            # unit normals rotated into the world frame: R(theta) p / |p|
            np.matmul(normals, np.array([[c, s], [-s, c]]), out=G[:k, :2])
            G[:k, 3] = -1.0
            gamma = min(1.0, self.decay_rate(robot) * dt)
            np.multiply(dist - (robot.radius + self.safety_distance_m), gamma / dt, out=h[:k])
            if vel is not None:  # moving points: + n_i . v_i (negative for a point that approaches)
                h[:k] += (normals * vel).sum(axis=1)
        G[m, 3] = -1.0
        h[m] = 0.0
        return FillReport(k, inp.obstacles_in_robot.shape[0] - k, _CENTRE_NOTE if centre else None, pts)

    def bind(self, robot: RobotModel, G: np.ndarray, h: np.ndarray) -> RowFiller:
        """The per-tick fill. With the compiled kernels (``bsc_qp._core_kernels``) and the class's own
        :meth:`fill` and :meth:`select`, a fill that writes the generic fill's rows and report bit for bit in a
        few calls: the range filter, the rows and the padding in C, numpy's ``arctan2`` for the sector choice and
        numpy's ``matmul`` for the heading's rotation (both as the generic fill calls them); otherwise (a
        subclass, the numpy references, inputs that are not C-contiguous) the generic :meth:`fill`."""
        generic = super().bind(robot, G, h)
        kern = self._kernels
        own = type(self).fill is ObstacleBarrier.fill and type(self).select is ObstacleBarrier.select
        if kern is None or not own or not (G.flags.c_contiguous and h.flags.c_contiguous):
            return generic
        m = self.max_points
        normals, chosen, rot = np.empty((m, 2)), np.empty(m, dtype=np.int64), np.empty((2, 2))
        rows = [(normals[:k], G[:k, :2]) for k in range(m + 1)]  # the matmul's operands for k rows
        room: list[np.ndarray] = []  # the range filter's outputs (idx, points, dist, velocities), grown as needed
        gather, write_rows, choose, arctan2, matmul = kern.barrier_gather, kern.barrier_rows, kern.barrier_select, \
            np.arctan2, np.matmul

        def fill_compiled(ctx: TickContext) -> FillReport:
            inp = ctx.inputs
            pts, dist, vel = inp.obstacles_in_robot, inp.obstacle_dist, inp.obstacle_velocities
            if not (pts.flags.c_contiguous and dist.flags.c_contiguous and (vel is None or vel.flags.c_contiguous)):
                return self.fill(ctx, G, h)
            n = pts.shape[0]
            rs = robot.radius + self.safety_distance_m
            reach = robot.radius + self.safety_distance_m + self.influence_m
            centre = False
            report: np.ndarray | None = pts  # the input itself when every point has a row, in input order
            if n and not (inp.obstacle_dist_min > 1e-9 and inp.obstacle_dist_max <= reach):
                centre = inp.obstacle_dist_min <= 1e-9
                if not room or room[0].shape[0] < n:
                    cap = max(2 * n, 64)
                    room[:] = [np.empty(cap, dtype=np.int64), np.empty((cap, 2)), np.empty(cap), np.empty((cap, 2))]
                n = gather(room[0], room[1], room[2], None if vel is None else room[3], pts, dist, vel, reach)
                pts, dist = room[1][:n], room[2][:n]
                vel = None if vel is None else room[3][:n]
                report = None
            sel = None
            k = n
            if n > m:
                k = choose(chosen, arctan2(pts[:, 1], pts[:, 0]), dist, m, reach)
                if k < 0:  # a bearing that is not finite: the generic fill's numpy path
                    return self.fill(ctx, G, h)
                sel = chosen[:k]
                report = None
            points = np.empty((k, 2)) if report is None else None
            dt = ctx.dt
            gamma = min(1.0, self.decay_rate(robot) * dt)
            write_rows(G, h, normals, rot, points, pts, dist, vel, sel, k, rs, gamma / dt, ctx.cos, ctx.sin)
            if k:
                nk, gk = rows[k]
                matmul(nk, rot, out=gk)
            total = inp.obstacles_in_robot.shape[0]
            return FillReport(k, total - k, _CENTRE_NOTE if centre else None, report if points is None else points)

        return fill_compiled
