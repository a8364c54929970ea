r"""Dynamic-window local planner: the simulator's autonomous agent.

The paper's agent is the ROS navigation stack with the dynamic window
approach (DWA, Fox, Burgard and Thrun, "The dynamic window approach to
collision avoidance", IEEE RAM 1997) as its local planner; it has no global
map, sees only its scanner's local view and navigates on (possibly drifting)
odometry (paper, Sec. "Study 2"). :class:`DWAAgent` reproduces that:

1. **Dynamic window.** Velocities reachable within one control period
   ``dt`` from the current command, :math:`[v_0 \pm \dot v_{max} dt] \times
   [w_0 \pm \dot w_{max} dt]`, intersected with the speed and wheel-speed
   limits, sampled on a ``samples_v x samples_w`` grid (always including the
   window's corners and ``w = 0`` if it lies inside).
2. **Closed-form arcs.** Each sample is held constant for ``horizon_s``; the
   robot-frame positions are
   :math:`x = v t\,\mathrm{sinc}(wt),\; y = v t \tfrac{wt}{2}\mathrm{sinc}^2(wt/2)`
   (branch-free at ``w = 0``), computed for all samples at once.
3. **Clearance.** A local distance field: the scan points are rasterised into
   a small robot-frame grid and ``scipy.ndimage.distance_transform_edt`` gives
   the distance to the nearest point in every cell; each arc's clearance is
   the minimum over its positions. The lookup is a *lower bound* after
   subtracting ``sqrt(2) * resolution_m`` (rasterisation plus lookup error), so
   the collision test is conservative. ``clearance_method="points"`` instead
   takes the exact vectorised minimum over (at most ``max_points``) scan points
   near the robot; ``benchmarks/bench_dwa.py`` measures both.
4. **Score.** Arcs that come within ``radius + margin_m`` of a point are
   rejected; the rest minimise a weighted sum of heading error at the arc's end
   toward the target, remaining distance to the target, a clearance cost,
   slowness, and a penalty for flipping the sign of ``w`` between consecutive
   plans (anti-oscillation).

The target is the goal, or with a ``route`` (global-plan waypoints ending at
the goal) a carrot: the furthest waypoint ahead that is within
``lookahead_m`` and in line of sight; reached waypoints are passed for good.
When progress along the route stalls for ``stuck_time_s`` the agent enters a
recovery of at most ``recovery_time_s``: it heads for an escape point in
the freest direction of its scan (rotating in place first if needed, backing
up slowly if that is the only admissible motion) and then resumes. The spot
where it got stuck is remembered (odometry frame, until :meth:`reset`) as a
virtual obstacle of radius ``stuck_spot_radius_m`` for the line-of-sight and
detour tests, so it does not head straight back into the same dead end.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from ..exceptions import ConfigurationError
from ..kinematics import RobotModel
from ..types import Pose2D, Twist, wrap_angle

__all__ = ["DWAConfig", "DWAAgent"]


@dataclass(frozen=True)
class DWAConfig:
    """Settings of :class:`DWAAgent` (defaults tuned for the TurtleBot 2 and Jackal presets).

    Attributes:
        dt: Control period [s]; the dynamic window is what the acceleration
            limits reach in ``dt``. 0.05 s = 20 Hz, the ``controller_frequency``
            of the ROS navigation stack the paper's agent runs in.
        horizon_s: Forward-simulation time of each arc [s] (ROS
            ``dwa_local_planner`` ``sim_time`` default 1.7 s; 1.5 s here).
        samples_v: Number of linear-speed samples in the window.
        samples_w: Number of yaw-rate samples in the window.
        rollout_step_m: Spacing of the positions checked along an arc at top
            speed [m]; the number of steps is clipped to [6, 40].
        margin_m: Safety margin added to the robot's footprint radius [m].
        clearance_cap_m: Clearance beyond ``radius + margin_m`` that no longer
            lowers the clearance cost [m].
        resolution_m: Cell size of the local distance grid [m].
        clearance_method: ``"grid"`` (distance transform) or ``"points"``
            (exact vectorised minimum over scan points).
        max_points: ``"points"`` method only: at most this many scan points
            near the robot are used (evenly strided).
        weight_heading: Cost per unit of |heading error| / pi at the arc's end.
        weight_distance: Cost per unit of (distance from the arc's end to the
            target) / (top speed * horizon).
        weight_clearance: Cost of an arc that just grazes the margin (falls
            linearly to 0 at ``clearance_cap_m``).
        weight_speed: Cost of standing still (falls linearly to 0 at top speed).
        weight_oscillation: Cost of flipping the sign of ``w`` relative to the
            previous plan.
        lookahead_m: Carrot distance along the route [m].
        waypoint_reached_m: A waypoint within this distance is passed [m].
        goal_tolerance_m: Within this distance of the goal the agent brakes to
            a stop [m].
        slowdown_m: Within this distance of the goal the speed reward fades
            out linearly [m].
        stuck_time_s: Recovery starts when route progress stays below
            ``stuck_progress_m`` for this long [s].
        stuck_progress_m: Progress that counts as not stuck [m].
        recovery_time_s: Longest duration of a recovery [s]; it ends earlier
            when the escape point is within ``waypoint_reached_m``.
        recovery_backup_m_per_s: Largest reverse speed allowed in recovery [m/s].
        stuck_spot_radius_m: Radius of the virtual obstacle left where a
            recovery started [m].
        max_stuck_spots: How many stuck spots are remembered (oldest dropped).
        escape_distance_m: Distance of the escape target placed in the freest
            scan direction [m].
        free_space_bins: Number of angular bins for the freest-direction search.
        detour_step_rad: Angular step of the detour rays tried when the
            straight line to the target is blocked [rad].
        detour_hysteresis_rad: Extra angle charged for switching the detour
            side (left/right) relative to the previous plan [rad].
    """

    dt: float = 0.05
    horizon_s: float = 1.5
    samples_v: int = 7
    samples_w: int = 15
    rollout_step_m: float = 0.08
    margin_m: float = 0.04
    clearance_cap_m: float = 0.25
    resolution_m: float = 0.05
    clearance_method: str = "grid"
    max_points: int = 90
    weight_heading: float = 1.0
    weight_distance: float = 1.0
    weight_clearance: float = 0.3
    weight_speed: float = 0.5
    weight_oscillation: float = 0.08
    lookahead_m: float = 1.5
    waypoint_reached_m: float = 0.35
    goal_tolerance_m: float = 0.1
    slowdown_m: float = 0.8
    stuck_time_s: float = 3.0
    stuck_progress_m: float = 0.15
    recovery_time_s: float = 4.0
    stuck_spot_radius_m: float = 0.5
    max_stuck_spots: int = 16
    recovery_backup_m_per_s: float = 0.15
    escape_distance_m: float = 1.5
    free_space_bins: int = 24
    detour_step_rad: float = math.radians(10.0)
    detour_hysteresis_rad: float = math.radians(30.0)

    def __post_init__(self) -> None:
        for name in (
            "dt",
            "horizon_s",
            "rollout_step_m",
            "resolution_m",
            "clearance_cap_m",
            "lookahead_m",
            "waypoint_reached_m",
            "goal_tolerance_m",
            "slowdown_m",
            "stuck_time_s",
            "recovery_time_s",
            "escape_distance_m",
            "detour_step_rad",
            "stuck_spot_radius_m",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ConfigurationError(name, value, "must be a finite number > 0")
        for name in ("samples_v", "samples_w", "max_points", "free_space_bins", "max_stuck_spots"):
            if int(getattr(self, name)) < 2:
                raise ConfigurationError(name, getattr(self, name), "must be an integer >= 2")
        for name in ("margin_m", "recovery_backup_m_per_s", "stuck_progress_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ConfigurationError(name, value, "must be a finite number >= 0")
        if self.clearance_method not in ("grid", "points"):
            raise ConfigurationError("clearance_method", self.clearance_method, "choose one of ['grid', 'points']")


class DWAAgent:
    """Dynamic window approach local planner on a local scan (see the module docstring).

    Args:
        robot: Robot model; uses ``max_linear``, ``max_angular``,
            ``max_linear_accel``, ``max_angular_accel``, ``radius`` and its
            velocity rows (wheel-speed limits).
        config: Planner settings.

    Attributes:
        robot: The robot model.
        config: The settings.
        in_recovery: True while an anti-stuck recovery is running.
        recoveries: Number of recoveries started since :meth:`reset`.
    """

    def __init__(self, robot: RobotModel, config: DWAConfig = DWAConfig()) -> None:  # noqa: B008 (frozen)
        self.robot = robot
        self.config = config
        c = config
        v_max = float(robot.max_linear)
        self._reach_m = v_max * c.horizon_s
        n_steps = int(np.clip(math.ceil(self._reach_m / c.rollout_step_m), 6, 40))
        self._t = np.linspace(c.horizon_s / n_steps, c.horizon_s, n_steps)  # (K,) [s]
        self._safe_m = robot.radius + c.margin_m
        # local grid (robot frame) holding every arc position plus the clearance band
        band = self._safe_m + c.clearance_cap_m + 2.0 * c.resolution_m
        res = c.resolution_m
        self._x0 = -(c.recovery_backup_m_per_s * c.horizon_s + band)
        self._y0 = -(self._reach_m + band)
        self._nx = int(math.ceil((self._reach_m + band - self._x0) / res)) + 1
        self._ny = int(math.ceil(-2.0 * self._y0 / res)) + 1
        self._grid_err_m = math.sqrt(2.0) * res
        self._band_m = band
        # detour rays need what the arc check will demand, plus a little
        self._detour_clear_m = self._safe_m + 0.02
        # velocity rows in (v, w) for the diff-drive subset (vy = 0) of any model
        G, h, _ = robot.velocity_rows()
        names = robot.actuator_names()
        self._G_vw = np.column_stack((G[:, names.index("v")], G[:, names.index("w")]))
        self._h_vel = np.asarray(h, dtype=float)
        steps = np.arange(1, int(math.pi / c.detour_step_rad) + 1) * c.detour_step_rad
        self._detour_offsets = np.concatenate(([0.0], np.ravel(np.column_stack((steps, -steps)))))
        a = np.linspace(0.0, 2.0 * math.pi, 12, endpoint=False)
        self._spot_ring = c.stuck_spot_radius_m * np.column_stack((np.cos(a), np.sin(a)))
        self._bin_edges = np.linspace(-math.pi, math.pi, c.free_space_bins + 1)
        self._bin_centres = 0.5 * (self._bin_edges[:-1] + self._bin_edges[1:])
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Forget the route progress, oscillation memory and stuck timers."""
        self._wp_index = 0
        self._detour_side = 0.0
        self._detour_in_odom: tuple[float, float] | None = None
        self._last_w = 0.0
        self._ref_progress_m = math.inf
        self._stall_s = 0.0
        self._recovery_left_s = 0.0
        self._escape_in_odom: tuple[float, float] | None = None
        self._stuck_spots: list[tuple[float, float]] = []
        self.in_recovery = False
        self.recoveries = 0

    # ------------------------------------------------------------------ public
    def plan(
        self,
        pose: Pose2D,
        goal: tuple[float, float],
        obstacles_in_robot: np.ndarray,
        current: Twist,
        route: Sequence[tuple[float, float]] | None = None,
    ) -> Twist:
        """One DWA plan: the command for the next control period.

        Args:
            pose: Robot pose estimate (odometry frame).
            goal: Goal position (odometry frame) [m].
            obstacles_in_robot: (N, 2) scan points in the robot frame [m];
                non-finite rows are ignored; (0, 2) for none.
            current: Command currently executed (centre of the dynamic window).
            route: Optional waypoints (odometry frame) ending at the goal.

        Returns:
            A finite Twist (``vy = 0``) within the robot's speed, wheel-speed
            and acceleration limits relative to ``current``.
        """
        c = self.config
        robot = self.robot
        u_prev = self._finite_current(current)
        gx, gy = float(goal[0]), float(goal[1])
        if not (pose.is_finite() and math.isfinite(gx) and math.isfinite(gy)):
            return self._saturate(0.0, 0.0, u_prev)
        pts = np.asarray(obstacles_in_robot, dtype=float).reshape(-1, 2)
        if pts.size and not np.isfinite(pts).all():
            pts = pts[np.isfinite(pts).all(axis=1)]

        # --- target: goal or carrot on the route --------------------------------
        waypoints = self._waypoints(goal, route)
        self._advance(pose, waypoints)
        remaining_m = self._remaining(pose, waypoints)
        goal_dist_m = math.hypot(gx - pose.x, gy - pose.y)
        if goal_dist_m < c.goal_tolerance_m:
            self._stall_s = 0.0
            self._ref_progress_m = remaining_m
            self.in_recovery = False
            self._recovery_left_s = 0.0
            return self._saturate(0.0, 0.0, u_prev)
        tx, ty = self._carrot(pose, waypoints, pts)
        carrot_rad = wrap_angle(math.atan2(ty - pose.y, tx - pose.x) - pose.theta)
        self._update_stuck(pose, remaining_m, pts, carrot_rad)
        if self.in_recovery and self._escape_in_odom is not None:
            tx, ty = self._escape_in_odom
        target = pose.to_local(np.array([[tx, ty]]))[0]
        final_target = (not self.in_recovery) and tx == gx and ty == gy
        if self.in_recovery:
            self._detour_in_odom = None
        else:
            seen = self._with_stuck_spots(pose, (tx, ty), pts)
            detour = self._detour(target, seen)
            if detour is None:
                self._detour_in_odom = None
            else:
                # keep a committed detour point (odometry frame) while it is ahead and in sight
                kept = self._detour_in_odom
                if kept is not None:
                    k_local = pose.to_local(np.array([kept]))[0]
                    if math.hypot(k_local[0], k_local[1]) > c.waypoint_reached_m and self._visible(
                        k_local, seen, self._detour_clear_m
                    ):
                        detour = k_local
                    else:
                        kept = None
                if kept is None:
                    w = pose.to_world(detour[None, :])[0]
                    self._detour_in_odom = (float(w[0]), float(w[1]))
                target = detour
                final_target = False

        # --- dynamic window -----------------------------------------------------
        v_max, w_max = float(robot.max_linear), float(robot.max_angular)
        dv, dw = robot.max_linear_accel * c.dt, robot.max_angular_accel * c.dt
        v_lo_lim = -c.recovery_backup_m_per_s if self.in_recovery else 0.0
        v0 = min(max(u_prev[0], v_lo_lim), v_max)
        v_lo, v_hi = max(v_lo_lim, v0 - dv), min(v_max, v0 + dv)
        w_lo, w_hi = max(-w_max, u_prev[1] - dw), min(w_max, u_prev[1] + dw)
        if v_lo > v_hi:  # previous speed outside [v_lo_lim, v_max]: brake toward it
            v_lo = v_hi = min(max(v0, v_lo_lim), v_max)
        vs = np.linspace(v_lo, v_hi, c.samples_v)
        ws = np.linspace(w_lo, w_hi, c.samples_w)
        if w_lo < 0.0 < w_hi:
            ws[np.argmin(np.abs(ws))] = 0.0
        V, W = np.meshgrid(vs, ws, indexing="ij")
        V = V.ravel()
        W = W.ravel()
        feasible = np.all(self._G_vw[:, 0:1] * V + self._G_vw[:, 1:2] * W <= self._h_vel[:, None] + 1e-9, axis=0)

        # --- closed-form arcs (S, K) ----------------------------------------------
        t = self._t
        wt = W[:, None] * t  # heading change
        vt = V[:, None] * t
        sinc_half = np.sinc(wt / (2.0 * math.pi))  # sin(wt/2)/(wt/2)
        X = vt * np.sinc(wt / math.pi)
        Y = vt * (0.5 * wt) * sinc_half * sinc_half
        TH = wt[:, -1]

        # --- clearance -------------------------------------------------------------
        clear = self._clearance(X, Y, pts)  # (S,) lower bound of min distance [m]
        admissible = feasible & (clear > self._safe_m)

        if not admissible.any():
            return self._no_admissible(V, W, X, Y, pts, feasible, u_prev)

        # --- score -------------------------------------------------------------------
        ex, ey = X[:, -1], Y[:, -1]
        dxt, dyt = target[0] - ex, target[1] - ey
        dist_end = np.hypot(dxt, dyt)
        head_err = np.abs(np.angle(np.exp(1j * (np.arctan2(dyt, dxt) - TH)))) / math.pi
        # heading is meaningless once the arc ends on the target
        head_err = head_err * np.minimum(1.0, dist_end / max(self._safe_m, 1e-6))
        cost = c.weight_heading * head_err
        cost += c.weight_distance * dist_end / max(self._reach_m, 1e-6)
        cost += c.weight_clearance * (1.0 - np.minimum(clear - self._safe_m, c.clearance_cap_m) / c.clearance_cap_m)
        speed_scale = min(1.0, goal_dist_m / c.slowdown_m) if final_target else 1.0
        cost += c.weight_speed * speed_scale * (1.0 - V / v_max)
        if abs(self._last_w) > 0.05 * w_max:
            cost += c.weight_oscillation * (W * self._last_w < 0.0)
        cost = np.where(admissible, cost, np.inf)
        best = int(np.argmin(cost))
        out = self._saturate(float(V[best]), float(W[best]), u_prev)
        self._last_w = out.w
        return out

    # ------------------------------------------------------------------ helpers
    def _finite_current(self, current: Twist) -> np.ndarray:
        v = current.v if math.isfinite(current.v) else 0.0
        w = current.w if math.isfinite(current.w) else 0.0
        return np.array([v, w])

    def _saturate(self, v: float, w: float, u_prev: np.ndarray) -> Twist:
        robot = self.robot
        names = robot.actuator_names()
        u = np.zeros(robot.n_u)
        up = np.zeros(robot.n_u)
        iv, iw = names.index("v"), names.index("w")
        u[iv], u[iw] = v, w
        up[iv], up[iw] = u_prev
        s = robot.saturate(u, up, self.config.dt)
        return Twist(float(s[iv]), float(s[iw]), 0.0)

    @staticmethod
    def _waypoints(goal: tuple[float, float], route: Sequence[tuple[float, float]] | None) -> np.ndarray:
        g = (float(goal[0]), float(goal[1]))
        if route is None or len(route) == 0:
            return np.array([g])
        wps = np.asarray(route, dtype=float).reshape(-1, 2)
        wps = wps[np.isfinite(wps).all(axis=1)]
        if len(wps) == 0 or np.hypot(*(wps[-1] - g)) > 1e-9:
            wps = np.vstack((wps, g)) if len(wps) else np.array([g])
        return wps

    def _advance(self, pose: Pose2D, wps: np.ndarray) -> None:
        c = self.config
        i = min(self._wp_index, len(wps) - 1)
        while i < len(wps) - 1:
            px, py = pose.x, pose.y
            ax, ay = wps[i]
            bx, by = wps[i + 1]
            if math.hypot(ax - px, ay - py) < c.waypoint_reached_m:
                i += 1
                continue
            # passed: the robot is beyond the waypoint along the next segment's direction
            sx, sy = bx - ax, by - ay
            if (px - ax) * sx + (py - ay) * sy > 0.0 and math.hypot(ax - px, ay - py) < c.lookahead_m:
                i += 1
                continue
            break
        self._wp_index = i

    def _remaining(self, pose: Pose2D, wps: np.ndarray) -> float:
        i = self._wp_index
        d = math.hypot(wps[i, 0] - pose.x, wps[i, 1] - pose.y)
        if i < len(wps) - 1:
            d += float(np.sum(np.hypot(*np.diff(wps[i:], axis=0).T)))
        return d

    def _carrot(self, pose: Pose2D, wps: np.ndarray, pts: np.ndarray) -> tuple[float, float]:
        c = self.config
        i = self._wp_index
        d = np.hypot(wps[i:, 0] - pose.x, wps[i:, 1] - pose.y)
        within = np.flatnonzero(d <= c.lookahead_m)
        best = i
        if len(within) and within[0] == 0:
            # consecutive run of waypoints from i inside the lookahead
            run = int(np.argmax(np.diff(np.append(within, -1)) != 1)) + 1
            cand = wps[i : i + run]
            for j in range(run - 1, 0, -1):
                if self._visible(pose.to_local(cand[j : j + 1])[0], pts):
                    best = i + j
                    break
        return float(wps[best, 0]), float(wps[best, 1])

    def _visible(self, p_robot: np.ndarray, pts: np.ndarray, clear_m: float | None = None) -> bool:
        """True when the segment from the robot to ``p_robot`` stays ``clear_m`` (default: footprint) from points."""
        clear = self._safe_m if clear_m is None else clear_m
        if len(pts) == 0:
            return True
        L = math.hypot(p_robot[0], p_robot[1])
        if L < 1e-9:
            return True
        ux, uy = p_robot[0] / L, p_robot[1] / L
        s = np.clip(pts[:, 0] * ux + pts[:, 1] * uy, 0.0, L)
        dx = pts[:, 0] - s * ux
        dy = pts[:, 1] - s * uy
        return bool(np.min(dx * dx + dy * dy) > clear * clear)

    def _with_stuck_spots(self, pose: Pose2D, target: tuple[float, float], pts: np.ndarray) -> np.ndarray:
        """Scan points plus rings of virtual points around remembered stuck spots (robot frame).

        Spots whose disc (grown by the footprint) holds the robot or the target are skipped.
        """
        if not self._stuck_spots:
            return pts
        spots = np.asarray(self._stuck_spots)
        keep_r = self.config.stuck_spot_radius_m + self._safe_m + 0.05
        keep = (np.hypot(spots[:, 0] - pose.x, spots[:, 1] - pose.y) > keep_r) & (
            np.hypot(spots[:, 0] - target[0], spots[:, 1] - target[1]) > keep_r
        )
        if not keep.any():
            return pts
        ring = self._spot_ring + spots[keep][:, None, :]
        return np.vstack((pts, pose.to_local(ring.reshape(-1, 2))))

    def _detour(self, target: np.ndarray, pts: np.ndarray) -> np.ndarray | None:
        """A robot-frame subgoal around whatever blocks the straight line to ``target`` (None if clear).

        The stand-in for the nav stack's planner on the local costmap: rays at
        growing angular offsets from the target direction, of length
        min(distance to target, lookahead), are tested for footprint clearance
        against the scan (all at once); the first free one wins, preferring
        the side chosen last time (hysteresis against left/right flip-flop).
        """
        c = self.config
        if len(pts) == 0:
            self._detour_side = 0.0
            return None
        dist = math.hypot(target[0], target[1])
        L = min(dist, c.lookahead_m)
        if L < 1e-6:
            return None
        base = math.atan2(target[1], target[0])
        ang = base + self._detour_offsets
        ux, uy = np.cos(ang), np.sin(ang)
        near = pts[pts[:, 0] ** 2 + pts[:, 1] ** 2 < (L + self._safe_m) ** 2]
        if len(near) == 0:
            self._detour_side = 0.0
            return None
        s = np.clip(ux[:, None] * near[:, 0] + uy[:, None] * near[:, 1], 0.0, L)
        dx = near[:, 0] - s * ux[:, None]
        dy = near[:, 1] - s * uy[:, None]
        free = np.min(dx * dx + dy * dy, axis=1) > self._detour_clear_m**2
        if free[0]:
            self._detour_side = 0.0
            return None
        if not free.any():
            a = self._free_direction(pts, prefer_rad=base)
            return np.array([L * math.cos(a), L * math.sin(a)])
        offs = self._detour_offsets
        cost = np.abs(offs) + np.where(np.sign(offs) == self._detour_side, 0.0, c.detour_hysteresis_rad)
        cost = np.where(free, cost, np.inf)
        k = int(np.argmin(cost))
        self._detour_side = float(np.sign(offs[k]))
        return np.array([L * ux[k], L * uy[k]])

    def _clearance(self, X: np.ndarray, Y: np.ndarray, pts: np.ndarray) -> np.ndarray:
        """Lower bound of each arc's minimum distance to a point [m], capped above the band."""
        S = X.shape[0]
        cap = self._safe_m + self.config.clearance_cap_m
        if len(pts) == 0:
            return np.full(S, cap + 1.0)
        if self.config.clearance_method == "points":
            return self._clearance_points(X, Y, pts, cap)
        res = self.config.resolution_m
        ix = np.rint((pts[:, 0] - self._x0) / res).astype(np.intp)
        iy = np.rint((pts[:, 1] - self._y0) / res).astype(np.intp)
        inside = (ix >= 0) & (ix < self._nx) & (iy >= 0) & (iy < self._ny)
        if not inside.any():
            return np.full(S, cap + 1.0)
        free = np.ones((self._ny, self._nx), dtype=bool)
        free[iy[inside], ix[inside]] = False
        field = ndimage.distance_transform_edt(free, sampling=res)
        jx = np.clip(np.rint((X - self._x0) / res).astype(np.intp), 0, self._nx - 1)
        jy = np.clip(np.rint((Y - self._y0) / res).astype(np.intp), 0, self._ny - 1)
        F = field[jy, jx]
        err = self._grid_err_m
        lower = F - err
        # steps the grid cannot decide (true distance within +-err of the threshold) get an exact check
        border = (lower <= self._safe_m) & (F + err > self._safe_m)
        definite = (F + err <= self._safe_m).any(axis=1)
        border &= ~definite[:, None]
        clear = np.where(border, np.inf, lower).min(axis=1)
        if border.any():
            ia, ik = np.nonzero(border)
            px, py = X[ia, ik], Y[ia, ik]
            lim = self._safe_m + err
            near = pts[inside]
            # only points that can be within lim of some borderline position
            bx0, bx1, by0, by1 = px.min() - lim, px.max() + lim, py.min() - lim, py.max() + lim
            near = near[(near[:, 0] > bx0) & (near[:, 0] < bx1) & (near[:, 1] > by0) & (near[:, 1] < by1)]
            if len(near):
                d2 = (px[:, None] - near[:, 0]) ** 2 + (py[:, None] - near[:, 1]) ** 2
                exact = np.sqrt(d2.min(axis=1))
            else:
                exact = np.full(len(px), lim)
            # arc clearance: min over its undecided steps (exact) and decided steps (lower bound)
            ex_min = np.full(X.shape[0], np.inf)
            np.minimum.at(ex_min, ia, exact)
            clear = np.minimum(clear, ex_min)
        return clear

    def _clearance_points(self, X: np.ndarray, Y: np.ndarray, pts: np.ndarray, cap: float) -> np.ndarray:
        r2 = pts[:, 0] ** 2 + pts[:, 1] ** 2
        near = pts[r2 < (self._reach_m + cap + 0.1) ** 2]
        if len(near) == 0:
            return np.full(X.shape[0], cap + 1.0)
        if len(near) > self.config.max_points:
            near = near[:: int(math.ceil(len(near) / self.config.max_points))]
        P = np.stack((X.ravel(), Y.ravel()), axis=1)
        d2 = (P[:, 0:1] - near[:, 0]) ** 2 + (P[:, 1:2] - near[:, 1]) ** 2
        return np.sqrt(d2.min(axis=1)).reshape(X.shape).min(axis=1)

    def _free_direction(self, pts: np.ndarray, prefer_rad: float) -> float:
        """Robot-frame angle [rad] of the angular bin whose nearest point is furthest away."""
        c = self.config
        horizon = c.escape_distance_m + self._safe_m
        if len(pts) == 0:
            return prefer_rad
        r = np.hypot(pts[:, 0], pts[:, 1])
        a = np.arctan2(pts[:, 1], pts[:, 0])
        idx = np.clip(np.digitize(a, self._bin_edges) - 1, 0, c.free_space_bins - 1)
        nearest = np.full(c.free_space_bins, horizon)
        np.minimum.at(nearest, idx, np.minimum(r, horizon))
        # a direction is as free as its neighbourhood (the footprint is wider than one bin)
        free = np.minimum(nearest, np.minimum(np.roll(nearest, 1), np.roll(nearest, -1)))
        dev = np.abs(np.angle(np.exp(1j * (self._bin_centres - prefer_rad))))
        score = np.minimum(free, horizon) - 0.05 * dev
        return float(self._bin_centres[int(np.argmax(score))])

    def _update_stuck(self, pose: Pose2D, remaining_m: float, pts: np.ndarray, carrot_rad: float) -> None:
        c = self.config
        if self.in_recovery:
            self._recovery_left_s -= c.dt
            esc = self._escape_in_odom
            near_escape = esc is not None and math.hypot(esc[0] - pose.x, esc[1] - pose.y) < c.waypoint_reached_m
            if self._recovery_left_s <= 0.0 or near_escape:
                self.in_recovery = False
                self._escape_in_odom = None
                self._stall_s = 0.0
                self._ref_progress_m = remaining_m
            return
        if remaining_m < self._ref_progress_m - c.stuck_progress_m or not math.isfinite(self._ref_progress_m):
            self._ref_progress_m = remaining_m
            self._stall_s = 0.0
            return
        self._stall_s += c.dt
        if self._stall_s >= c.stuck_time_s:
            angle = self._free_direction(pts, prefer_rad=carrot_rad)
            world_a = pose.theta + angle
            self._escape_in_odom = (
                pose.x + c.escape_distance_m * math.cos(world_a),
                pose.y + c.escape_distance_m * math.sin(world_a),
            )
            self.in_recovery = True
            self.recoveries += 1
            self._stuck_spots.append((pose.x, pose.y))
            del self._stuck_spots[: -c.max_stuck_spots]
            self._recovery_left_s = c.recovery_time_s
            self._stall_s = 0.0

    def _no_admissible(
        self,
        V: np.ndarray,
        W: np.ndarray,
        X: np.ndarray,
        Y: np.ndarray,
        pts: np.ndarray,
        feasible: np.ndarray,
        u_prev: np.ndarray,
    ) -> Twist:
        """Every arc collides: brake and turn toward free space (escape if already in contact)."""
        if len(pts):
            r = np.hypot(pts[:, 0], pts[:, 1])
            k = int(np.argmin(r))
            if r[k] < self._safe_m:
                # contact: back away from the nearest point (straight, slowly), turning to free space
                ang = self._free_direction(pts, prefer_rad=0.0)
                back = self.config.recovery_backup_m_per_s
                away_v = -math.copysign(back, pts[k, 0]) if abs(pts[k, 0]) > 1e-6 else 0.0
                out = self._saturate(away_v, math.copysign(self.robot.max_angular, ang) * min(1.0, abs(ang)), u_prev)
                self._last_w = out.w
                return out
            ang = self._free_direction(pts, prefer_rad=0.0)
            out = self._saturate(0.0, math.copysign(self.robot.max_angular, ang) * min(1.0, abs(ang)), u_prev)
            self._last_w = out.w
            return out
        return self._saturate(0.0, 0.0, u_prev)
