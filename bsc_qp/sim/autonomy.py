r"""Dynamic-window local planner: the simulator's autonomous agent.

The paper's agent is the ROS navigation stack with the dynamic window
approach (DWA; Fox, Burgard and Thrun, "The dynamic window approach to
collision avoidance", IEEE RAM 4(1), 1997) as its local planner. It has no
global map, plans "with respect to its surrounding obstacles only" and
navigates on the robot's (possibly drifting) odometry (paper, Sec. "Study 2").
:class:`DWAAgent` reproduces that on the scanner's local view:

1. **Dynamic window.** Velocities reachable within one control period ``dt``
   from the current command, :math:`[v_0 \pm \dot v_{max} dt] \times [w_0 \pm
   \dot w_{max} dt]`, intersected with the speed limits, sampled on a
   ``samples_v x samples_w`` grid (``w = 0`` included when inside); samples
   violating the wheel-speed rows are dropped.
2. **Closed-form arcs.** Each sample is held for ``horizon_s``; robot-frame
   positions :math:`x = v \sin(wt)/w,\; y = 2 v \sin^2(wt/2)/w` (no
   cancellation at small ``w``) for all samples and steps at once.
3. **Clearance.** Only scan points inside the arcs' bounding box grown by
   the clearance band matter. When few remain, the exact vectorised minimum
   distance (steps x points) is taken; otherwise they are rasterised into a
   grid over that box and ``scipy.ndimage.distance_transform_edt`` gives a
   distance field. A grid lookup is within ``sqrt(2) * resolution_m`` of the
   truth, so steps it cannot decide are re-checked exactly: the collision test
   is exact up to round-off either way (``clearance_method`` forces one path;
   ``benchmarks/bench_dwa.py`` measures them).
4. **Score.** Arcs that come within ``radius + margin_m`` of a point are
   rejected; the rest minimise a weighted sum of the heading error at the
   arc's end toward the target (plus the rotation that braking at the
   angular-acceleration limit would overshoot), the remaining distance to the
   target, a clearance cost, slowness, and a penalty for flipping the sign of
   ``w`` relative to the previous plan (anti-oscillation).

**Target.** The goal, or with a ``route`` (global-plan waypoints ending at the
goal) a carrot: the furthest waypoint ahead within ``lookahead_m`` that is in
line of sight; reached or passed waypoints are left behind for good. When the
straight line to the target is blocked, a small **local planner** (the nav
stack's planner on its rolling local costmap) runs Dijkstra
(``scipy.sparse.csgraph``) over a ``planner_window_m`` square grid around the
robot, scan points inflated by the footprint: to the target's cell if it is
inside and reachable, else to the window-edge cell minimising path length
plus straight-line rest (unknown space counts as free). The subgoal is the
furthest visible path point within ``lookahead_m``; it is kept in the
odometry frame and re-planned every ``replan_period_s`` or as soon as it is
reached or hidden.

**Anti-stuck.** When progress along the route stalls for ``stuck_time_s``,
or the agent's own commanded speed has stayed below ``idle_speed_fraction *
max_linear`` that long away from the goal, the agent runs a recovery of at
most ``recovery_time_s``: it heads for an escape point in the freest direction
of its scan. The recovery is decisive rather than a re-weighted DWA step: it
turns in place at ``recovery_turn_fraction * max_angular`` until the escape
point is within ``recovery_heading_tol_rad``, then drives at
``recovery_speed_fraction * max_linear`` (only turning while that arc is
blocked, backing up slowly when already inside the margin), ramped from its
**own** previous command rather than from the executed one. Under blended
control the executed command is the blend with the operator's; a window
centred on it let an operator pulling the other way (e.g. a delayed operator
flipping his yaw rate by the doorway's bucket) pin the agent's proposals near
zero, so both cancelled out for a minute or more. The spot where it
got stuck is remembered (odometry frame, until :meth:`DWAAgent.reset`) as a
virtual obstacle of radius ``stuck_spot_radius_m`` for the line-of-sight
tests and the local planner, so it does not drive back into the same dead end.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy import ndimage
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from ..exceptions import ConfigurationError
from ..kinematics import RobotModel
from ..types import Pose2D, Twist, wrap_angle

__all__ = ["DWAConfig", "DWAAgent"]


@dataclass(frozen=True)
class DWAConfig:
    """Settings of :class:`DWAAgent` (defaults tuned on the TurtleBot 2 and Jackal presets).

    Attributes:
        dt: Control period [s]; the dynamic window is what the acceleration
            limits reach in ``dt``. 0.05 s = 20 Hz, the ``controller_frequency``
            of the ROS navigation stack the paper's agent runs in.
        horizon_s: Forward-simulation time of each arc [s] (ROS
            ``dwa_local_planner`` ``sim_time`` defaults to 1.7 s).
        samples_v: Number of linear-speed samples in the window.
        samples_w: Number of yaw-rate samples in the window.
        rollout_step_m: Spacing at top speed of the positions checked along an
            arc [m]; the number of steps is clipped to [6, 40].
        margin_m: Safety margin added to the footprint radius [m]; an arc
            passing closer than ``radius + margin_m`` to a point is rejected.
        clearance_cap_m: Clearance beyond ``radius + margin_m`` that no longer
            lowers the clearance cost [m].
        resolution_m: Cell size of the clearance grid [m].
        clearance_method: ``"auto"`` (exact when ``steps x points`` is at most
            ``exact_max_pairs``, grid otherwise), ``"grid"`` or ``"points"``.
        exact_max_pairs: Threshold of the ``"auto"`` method.
        weight_heading: Cost per unit of |heading error| / pi at the arc's end.
        weight_distance: Cost per unit of (distance from the arc's end to the
            target; closest approach for the final goal) / (top speed * horizon).
        weight_clearance: Cost of an arc that just grazes the margin (falls
            linearly to 0 at ``clearance_cap_m``).
        weight_speed: Cost of standing still (falls linearly to 0 at top speed).
        weight_oscillation: Cost of flipping the sign of ``w`` relative to the
            previous plan.
        lookahead_m: Carrot distance for route waypoints and planner subgoals [m].
        waypoint_reached_m: A waypoint (or subgoal) within this distance is passed [m].
        goal_tolerance_m: Within this distance of the goal the agent brakes to
            a stop [m].
        slowdown_m: Within this distance of the goal the speed reward fades
            out linearly [m].
        sight_margin_m: Extra clearance, beyond ``radius + margin_m``, a
            straight line needs to count as "in sight" [m].
        planner_resolution_m: Cell size of the local planner grid [m].
        planner_window_m: Side of the square planner window centred on the robot [m].
        replan_period_s: Longest time a planner subgoal is kept [s].
        stuck_time_s: Recovery starts when route progress stays below
            ``stuck_progress_m`` for this long [s].
        stuck_progress_m: Progress that counts as not stuck [m].
        recovery_time_s: Longest duration of a recovery [s]; it ends earlier
            when the escape point is within ``waypoint_reached_m``.
        recovery_backup_m_per_s: Largest reverse speed allowed in a recovery
            or when already inside the margin [m/s].
        recovery_turn_fraction: Yaw rate of a recovery's turn toward the escape
            point, as a fraction of ``max_angular`` (0.5: 1.57 rad/s on the TurtleBot 2).
        recovery_speed_fraction: Speed of a recovery's drive to the escape point,
            as a fraction of ``max_linear`` (0.4: 0.28 m/s on the TurtleBot 2).
        recovery_heading_tol_rad: A recovery turns in place until the escape
            point is within this bearing, then drives [rad].
        idle_speed_fraction: The agent's own commanded speed below this fraction of
            ``max_linear`` counts as idle; idling for ``stuck_time_s`` away from the
            goal also starts a recovery. A recovery's own turn in place does not
            count, so one that times out is followed by at least ``stuck_time_s``
            of normal planning, not chained into the next.
        escape_distance_m: Distance of the escape point placed in the freest
            scan direction [m].
        free_space_bins: Number of angular bins of the freest-direction search.
        stuck_spot_radius_m: Radius of the virtual obstacle left where a
            recovery started [m].
        max_stuck_spots: How many stuck spots are remembered (oldest dropped).
    """

    dt: float = 0.05
    horizon_s: float = 1.5
    samples_v: int = 6
    samples_w: int = 13
    rollout_step_m: float = 0.08
    margin_m: float = 0.04
    clearance_cap_m: float = 0.25
    resolution_m: float = 0.05
    clearance_method: str = "auto"
    exact_max_pairs: int = 12000
    weight_heading: float = 1.0
    weight_distance: float = 1.0
    weight_clearance: float = 0.3
    weight_speed: float = 0.5
    weight_oscillation: float = 0.08
    lookahead_m: float = 1.5
    waypoint_reached_m: float = 0.35
    goal_tolerance_m: float = 0.1
    slowdown_m: float = 0.8
    sight_margin_m: float = 0.02
    planner_resolution_m: float = 0.1
    planner_window_m: float = 6.0
    replan_period_s: float = 0.5
    stuck_time_s: float = 3.0
    stuck_progress_m: float = 0.15
    recovery_time_s: float = 4.0
    recovery_backup_m_per_s: float = 0.15
    recovery_turn_fraction: float = 0.5
    recovery_speed_fraction: float = 0.4
    recovery_heading_tol_rad: float = 0.35
    idle_speed_fraction: float = 0.05
    escape_distance_m: float = 1.5
    free_space_bins: int = 24
    stuck_spot_radius_m: float = 0.5
    max_stuck_spots: int = 16

    def __post_init__(self) -> None:
        positive = (
            "dt",
            "horizon_s",
            "rollout_step_m",
            "clearance_cap_m",
            "resolution_m",
            "lookahead_m",
            "waypoint_reached_m",
            "goal_tolerance_m",
            "slowdown_m",
            "planner_resolution_m",
            "planner_window_m",
            "replan_period_s",
            "stuck_time_s",
            "recovery_time_s",
            "escape_distance_m",
            "stuck_spot_radius_m",
            "recovery_turn_fraction",
            "recovery_speed_fraction",
            "recovery_heading_tol_rad",
        )
        non_negative = (
            "idle_speed_fraction",
            "margin_m",
            "sight_margin_m",
            "stuck_progress_m",
            "recovery_backup_m_per_s",
            "weight_heading",
            "weight_distance",
            "weight_clearance",
            "weight_speed",
            "weight_oscillation",
        )
        for name in positive + non_negative:
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value)):
                raise ConfigurationError(name, value, "must be a finite number")
            if value < 0.0 or (name in positive and value == 0.0):
                raise ConfigurationError(name, value, "must be > 0" if name in positive else "must be >= 0")
        for name in ("samples_v", "samples_w", "free_space_bins", "max_stuck_spots", "exact_max_pairs"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 2:
                raise ConfigurationError(name, value, "must be an integer >= 2")
        if self.clearance_method not in ("auto", "grid", "points"):
            choices = "choose one of ['auto', 'grid', 'points']"
            raise ConfigurationError("clearance_method", self.clearance_method, choices)
        for name in ("recovery_turn_fraction", "recovery_speed_fraction"):
            if getattr(self, name) > 1.0:
                raise ConfigurationError(name, getattr(self, name), "must be <= 1")
        if self.planner_window_m < 4.0 * self.planner_resolution_m:
            raise ConfigurationError("planner_window_m", self.planner_window_m, "must span >= 4 planner cells")


class DWAAgent:
    """Dynamic window approach local planner on a local scan (see the module docstring).

    Args:
        robot: Robot model; uses ``max_linear``, ``max_angular``,
            ``max_linear_accel``, ``max_angular_accel``, ``radius``, the
            velocity rows (wheel-speed limits) and ``saturate``.
        config: Planner settings.

    Attributes:
        robot: The robot model.
        config: The settings.
        in_recovery: True while an anti-stuck recovery is running.
        recoveries: Number of recoveries started since :meth:`reset`.
        replans: Number of local-planner runs since :meth:`reset`.
    """

    def __init__(self, robot: RobotModel, config: DWAConfig = DWAConfig()) -> None:  # noqa: B008 (frozen)
        self.robot = robot
        self.config = config
        c = config
        self._reach_m = float(robot.max_linear) * c.horizon_s
        n_steps = int(np.clip(math.ceil(self._reach_m / c.rollout_step_m), 6, 40))
        self._t = np.linspace(c.horizon_s / n_steps, c.horizon_s, n_steps)  # (K,) [s]
        self._safe_m = robot.radius + c.margin_m
        self._sight_m = self._safe_m + c.sight_margin_m
        self._grid_err_m = math.sqrt(2.0) * c.resolution_m
        # velocity rows restricted to (v, w) with vy = 0, for any model
        G, h, _ = robot.velocity_rows()
        names = robot.actuator_names()
        self._iv, self._iw = names.index("v"), names.index("w")
        self._Gv = np.ascontiguousarray(G[:, self._iv])[:, None]
        self._Gw = np.ascontiguousarray(G[:, self._iw])[:, None]
        self._h_vel = np.asarray(h, dtype=float)[:, None] + 1e-9
        a = np.linspace(0.0, 2.0 * math.pi, 12, endpoint=False)
        self._spot_ring = c.stuck_spot_radius_m * np.column_stack((np.cos(a), np.sin(a)))
        self._bin_edges = np.linspace(-math.pi, math.pi, c.free_space_bins + 1)
        self._bin_centres = 0.5 * (self._bin_edges[:-1] + self._bin_edges[1:])
        self._build_planner_graph()
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Forget route progress, subgoal, oscillation memory, stuck timers and stuck spots."""
        self._wp_index = 0
        self._last_w = 0.0
        self._nav: tuple[tuple[float, float, float], np.ndarray, np.ndarray] | None = None
        self._replan_left_s = 0.0  # time until the local planner runs again [s]
        self._ref_progress_m = math.inf
        self._ref_xy = (math.inf, math.inf)
        self._stall_s = 0.0
        self._idle_s = 0.0
        self._last_cmd = (0.0, 0.0)  # the agent's own previous command (v, w)
        self._recovery_left_s = 0.0
        self._escape_in_odom: tuple[float, float] | None = None
        self._stuck_spots: list[tuple[float, float]] = []
        self.in_recovery = False
        self.recoveries = 0
        self.replans = 0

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
            and acceleration limits relative to ``current`` - during a recovery,
            relative to the agent's own previous command instead, so that a
            blend with an operator who pulls the other way cannot hold the
            recovery's turn and drive near zero (the robot's controller applies
            its own acceleration limits). Non-finite ``pose`` or ``goal`` give a
            braking command.
        """
        out = self._plan(pose, goal, obstacles_in_robot, current, route)
        self._last_cmd = (out.v, out.w)
        vmin = self.config.idle_speed_fraction * float(self.robot.max_linear)
        # a recovery's own turn in place is not idling: it must not start the next recovery as soon as it ends
        self._idle_s = self._idle_s + self.config.dt if abs(out.v) < vmin and not self.in_recovery else 0.0
        return out

    def _plan(
        self,
        pose: Pose2D,
        goal: tuple[float, float],
        obstacles_in_robot: np.ndarray,
        current: Twist,
        route: Sequence[tuple[float, float]] | None,
    ) -> Twist:
        c = self.config
        robot = self.robot
        v_prev = current.v if math.isfinite(current.v) else 0.0
        w_prev = current.w if math.isfinite(current.w) else 0.0
        gx, gy = float(goal[0]), float(goal[1])
        if not (pose.is_finite() and math.isfinite(gx) and math.isfinite(gy)):
            return self._saturate(0.0, 0.0, v_prev, w_prev)
        pts = np.asarray(obstacles_in_robot, dtype=float).reshape(-1, 2)
        if pts.size and not np.isfinite(pts).all():
            pts = pts[np.isfinite(pts).all(axis=1)]

        # --- target: goal, route carrot, planner subgoal or escape point ----------
        wps = self._waypoints((gx, gy), route)
        self._advance(pose, wps)
        remaining_m = self._remaining(pose, wps)
        goal_dist_m = math.hypot(gx - pose.x, gy - pose.y)
        if goal_dist_m < c.goal_tolerance_m:
            self._stall_s = 0.0
            self._idle_s = 0.0
            self._ref_progress_m = remaining_m
            self.in_recovery = False
            return self._saturate(0.0, 0.0, v_prev, w_prev)
        tx, ty = self._carrot(pose, wps, pts)
        self._update_stuck(pose, remaining_m, pts, math.atan2(ty - pose.y, tx - pose.x) - pose.theta)
        final_target = False
        nav = None
        if self.in_recovery and self._escape_in_odom is not None:
            self._nav = None
            return self._recovery_command(pose, pts)
        else:
            target = self._local(pose, (tx, ty))
            final_target = tx == gx and ty == gy
            seen = self._with_stuck_spots(pose, (tx, ty), pts)
            half = 0.5 * c.planner_window_m
            dist_t = math.hypot(target[0], target[1])
            sight = target * min(1.0, half / dist_t) if dist_t > 1e-9 else target
            if self._visible(sight, seen, self._sight_m):
                self._nav = None
            else:
                nav = self._navigation(pose, target, seen)
                if nav is not None:
                    target = nav[0]
                    final_target = False

        # --- dynamic window -----------------------------------------------------
        v_max, w_max = float(robot.max_linear), float(robot.max_angular)
        dv, dw = robot.max_linear_accel * c.dt, robot.max_angular_accel * c.dt
        v_floor = -c.recovery_backup_m_per_s if self.in_recovery else 0.0
        v0 = min(max(v_prev, -v_max), v_max)
        w0 = min(max(w_prev, -w_max), w_max)
        v_lo, v_hi = max(v_floor, v0 - dv), min(v_max, v0 + dv)
        if v_lo > v_hi:  # moving backwards faster than allowed: brake toward the floor
            v_lo = v_hi
        if final_target:  # Fox et al.'s admissible speed, applied to the goal: able to stop on it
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
            if V.size == 0:
                return self._saturate(0.0, 0.0, v_prev, w_prev)

        # --- closed-form arcs (S, K) ----------------------------------------------
        Ws = np.where(np.abs(W) < 1e-9, 1e-9, W)
        wt = Ws[:, None] * self._t
        k = (V / Ws)[:, None]
        X = k * np.sin(wt)
        s_half = np.sin(0.5 * wt)
        Y = 2.0 * k * s_half * s_half
        TH = wt[:, -1]

        # --- clearance and admissibility ---------------------------------------------
        clear = self._clearance(X, Y, pts)
        admissible = clear > self._safe_m
        if not admissible.any():
            return self._no_admissible(pts, v_prev, w_prev)

        # --- score -------------------------------------------------------------------
        ex, ey = X[:, -1], Y[:, -1]
        dxt, dyt = target[0] - ex, target[1] - ey
        dist_end = np.hypot(dxt, dyt)
        if final_target:  # closest approach: an arc through the goal is as good as one ending on it
            dist_end = np.sqrt(np.min((X - target[0]) ** 2 + (Y - target[1]) ** 2, axis=1))
        progress = dist_end if nav is None else nav[1](ex, ey)
        err = np.arctan2(dyt, dxt) - TH
        head = np.abs((err + math.pi) % (2.0 * math.pi) - math.pi)
        head *= np.minimum(1.0, dist_end / self._safe_m)  # meaningless once the arc ends on the target
        # rotation still to come when braking from w at the angular-acceleration limit
        need = math.atan2(target[1], target[0])
        stop_rot = W * c.dt + W * np.abs(W) / (2.0 * robot.max_angular_accel)
        overshoot = np.maximum(0.0, math.copysign(1.0, need) * stop_rot - abs(need))
        cost = (c.weight_heading / math.pi) * (head + overshoot)
        cost += (c.weight_distance / max(self._reach_m, 1e-6)) * progress
        margin_left = np.minimum(clear - self._safe_m, c.clearance_cap_m)
        cost += (c.weight_clearance / c.clearance_cap_m) * (c.clearance_cap_m - margin_left)
        speed_scale = min(1.0, goal_dist_m / c.slowdown_m) if final_target else 1.0
        cost += (c.weight_speed * speed_scale / v_max) * (v_max - V)
        if abs(self._last_w) > 0.05 * w_max:
            cost += c.weight_oscillation * (W * self._last_w < 0.0)
        cost[~admissible] = np.inf
        best = int(np.argmin(cost))
        out = self._saturate(float(V[best]), float(W[best]), v_prev, w_prev)
        self._last_w = out.w
        return out

    # ------------------------------------------------------------------ helpers
    @staticmethod
    def _local(pose: Pose2D, p: tuple[float, float]) -> np.ndarray:
        cth, sth = math.cos(pose.theta), math.sin(pose.theta)
        dx, dy = p[0] - pose.x, p[1] - pose.y
        return np.array([cth * dx + sth * dy, -sth * dx + cth * dy])

    def _saturate(self, v: float, w: float, v_prev: float, w_prev: float) -> Twist:
        robot = self.robot
        u = np.zeros(robot.n_u)
        up = np.zeros(robot.n_u)
        u[self._iv], u[self._iw] = v, w
        up[self._iv], up[self._iw] = v_prev, w_prev
        s = robot.saturate(u, up, self.config.dt)
        return Twist(float(s[self._iv]), float(s[self._iw]), 0.0)

    @staticmethod
    def _waypoints(goal: tuple[float, float], route: Sequence[tuple[float, float]] | None) -> np.ndarray:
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

    def _advance(self, pose: Pose2D, wps: np.ndarray) -> None:
        """Leave reached waypoints, and those the robot is already past along the next segment."""
        c = self.config
        i = min(self._wp_index, len(wps) - 1)
        while i < len(wps) - 1:
            ax, ay = wps[i]
            d = math.hypot(ax - pose.x, ay - pose.y)
            passed = (pose.x - ax) * (wps[i + 1, 0] - ax) + (pose.y - ay) * (wps[i + 1, 1] - ay) > 0.0
            if d < c.waypoint_reached_m or (passed and d < c.lookahead_m):
                i += 1
            else:
                break
        self._wp_index = i

    def _remaining(self, pose: Pose2D, wps: np.ndarray) -> float:
        i = self._wp_index
        d = math.hypot(wps[i, 0] - pose.x, wps[i, 1] - pose.y)
        if i < len(wps) - 1:
            seg = np.diff(wps[i:], axis=0)
            d += float(np.sum(np.hypot(seg[:, 0], seg[:, 1])))
        return d

    def _carrot(self, pose: Pose2D, wps: np.ndarray, pts: np.ndarray) -> tuple[float, float]:
        """The furthest waypoint from the current one on that is within the lookahead and in sight."""
        i = self._wp_index
        best = i
        j = i + 1
        while j < len(wps) and math.hypot(wps[j, 0] - pose.x, wps[j, 1] - pose.y) <= self.config.lookahead_m:
            j += 1
        for k in range(j - 1, i, -1):
            if self._visible(self._local(pose, (wps[k, 0], wps[k, 1])), pts, self._sight_m):
                best = k
                break
        return float(wps[best, 0]), float(wps[best, 1])

    @staticmethod
    def _visible(p_robot: np.ndarray, pts: np.ndarray, clear_m: float) -> bool:
        """True when the segment from the robot to ``p_robot`` stays ``clear_m`` away from every point."""
        if len(pts) == 0:
            return True
        L = math.hypot(p_robot[0], p_robot[1])
        if L < 1e-9:
            return True
        ux, uy = p_robot[0] / L, p_robot[1] / L
        px, py = pts[:, 0], pts[:, 1]
        s = np.clip(px * ux + py * uy, 0.0, L)
        dx = px - s * ux
        dy = py - s * uy
        return bool(np.min(dx * dx + dy * dy) > clear_m * clear_m)

    @staticmethod
    def _visible_many(ends: np.ndarray, pts: np.ndarray, clear_m: float) -> np.ndarray:
        """Vectorised :meth:`_visible` for (C, 2) segment ends; returns (C,) bools."""
        if len(pts) == 0:
            return np.ones(len(ends), dtype=bool)
        L = np.hypot(ends[:, 0], ends[:, 1])
        Ls = np.maximum(L, 1e-9)[:, None]
        ux, uy = ends[:, 0:1] / Ls, ends[:, 1:2] / Ls
        s = np.clip(ux * pts[:, 0] + uy * pts[:, 1], 0.0, L[:, None])
        dx = pts[:, 0] - s * ux
        dy = pts[:, 1] - s * uy
        return np.min(dx * dx + dy * dy, axis=1) > clear_m * clear_m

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
        ring = (self._spot_ring + spots[keep][:, None, :]).reshape(-1, 2)
        return np.vstack((pts, pose.to_local(ring)))

    # --- local planner -------------------------------------------------------------
    def _build_planner_graph(self) -> None:
        """Constant 8-connected grid graph of the planner window (weights in cells)."""
        c = self.config
        n = int(math.ceil(c.planner_window_m / c.planner_resolution_m))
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
        g = csr_matrix((np.concatenate(wts), (np.concatenate(rows), np.concatenate(cols))), shape=(nn + 1, nn + 1))
        g.sort_indices()
        self._pn = n
        self._graph = g
        self._n_cell_edges = int(g.indptr[nn])  # the virtual source's row comes last
        self._g_rows = np.repeat(np.arange(nn), np.diff(g.indptr[: nn + 1]))
        self._g_cols = g.indices[: self._n_cell_edges].copy()
        self._g_w = g.data[: self._n_cell_edges].copy()
        self._src_cols = g.indices[self._n_cell_edges :].copy()
        centres = (np.arange(n) - (n - 1) // 2) * c.planner_resolution_m
        self._p_x = np.tile(centres, n)  # flat index = iy * n + ix
        self._p_y = np.repeat(centres, n)
        edge = np.zeros((n, n), dtype=bool)
        edge[0, :] = edge[-1, :] = edge[:, 0] = edge[:, -1] = True
        self._p_edge = edge.ravel()

    def _navigation(
        self, pose: Pose2D, target: np.ndarray, seen: np.ndarray
    ) -> tuple[np.ndarray, Callable[[np.ndarray, np.ndarray], np.ndarray]] | None:
        """Carrot on the planned path and a nav-function lookup (robot frame), or None without a plan.

        The navigation function (path length to the target through the inflated
        grid [m]) is re-planned every ``replan_period_s`` and kept in the odometry
        frame in between. The carrot follows the planner's predecessors from the
        robot's cell for ``lookahead_m`` of path.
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
        # robot frame -> planning frame
        dth = pose.theta - pth
        cp, sp = math.cos(pth), math.sin(pth)
        ox, oy = pose.x - px0, pose.y - py0
        tx0, ty0 = cp * ox + sp * oy, -sp * ox + cp * oy
        cd, sd = math.cos(dth), math.sin(dth)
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
        qx, qy = self._p_x[idx] - tx0, self._p_y[idx] - ty0
        path = np.column_stack((cd * qx + sd * qy, -sd * qx + cd * qy))  # robot frame
        # carrot: the furthest path point (within lookahead of path) in line of sight
        ok = self._visible_many(path, seen, self._safe_m)
        k = int(np.flatnonzero(ok)[-1]) if ok.any() else min(1, len(path) - 1)
        carrot = path[k]

        def lookup(x: np.ndarray, y: np.ndarray) -> np.ndarray:
            X = tx0 + cd * x - sd * y
            Y = ty0 + sd * x + cd * y
            ix = np.clip(np.rint(X / res).astype(np.intp) + half, 0, n - 1)
            iy = np.clip(np.rint(Y / res).astype(np.intp) + half, 0, n - 1)
            return field[iy * n + ix]

        return carrot, lookup

    def _plan_field(
        self, pose: Pose2D, target: np.ndarray, seen: np.ndarray
    ) -> tuple[tuple[float, float, float], np.ndarray, np.ndarray] | None:
        """Navigation function over the planner window by one Dijkstra run from a virtual source.

        The virtual source connects to the target's cell (cost 0, when inside the
        window) and to every window-edge cell (cost = straight-line distance to the
        target: unknown space beyond the window counts as free), so each cell gets
        the shortest known-obstacle-free path length to the target.
        """
        c = self.config
        n, res = self._pn, c.planner_resolution_m
        half = (n - 1) // 2
        nn = n * n
        ij = np.rint(seen / res).astype(np.intp) + half
        inside = (ij[:, 0] >= 0) & (ij[:, 0] < n) & (ij[:, 1] >= 0) & (ij[:, 1] < n)
        occupied = np.zeros((n, n), dtype=bool)
        occupied[ij[inside, 1], ij[inside, 0]] = True
        clearance = ndimage.distance_transform_edt(~occupied, sampling=res)
        start = half * n + half
        # a robot already closer than the threshold may still use cells no worse than its own
        thr = min(self._safe_m + 0.5 * res, float(clearance[half, half]))
        free = (clearance >= thr).ravel()
        free[start] = True
        data = self._graph.data
        data[: self._n_cell_edges] = np.where(free[self._g_rows] & free[self._g_cols], self._g_w, np.inf)
        src = np.where(self._p_edge & free, np.hypot(self._p_x - target[0], self._p_y - target[1]) / res, np.inf)
        jx, jy = int(round(target[0] / res)) + half, int(round(target[1] / res)) + half
        if 0 <= jx < n and 0 <= jy < n and free[jy * n + jx]:
            src[jy * n + jx] = 0.0
        data[self._n_cell_edges :] = src[self._src_cols]
        dist, pred = dijkstra(self._graph, directed=True, indices=nn, return_predecessors=True)
        field = dist[:nn] * res
        if not math.isfinite(field[start]):
            return None
        finite = np.isfinite(field)
        field = np.where(finite, field, float(np.max(field[finite])) + c.planner_window_m)
        return (pose.x, pose.y, pose.theta), field, pred[:nn]

    # --- clearance ---------------------------------------------------------------------
    def _clearance(self, X: np.ndarray, Y: np.ndarray, pts: np.ndarray) -> np.ndarray:
        """Each arc's minimum distance to a scan point [m] (exact where it decides admissibility)."""
        c = self.config
        S = X.shape[0]
        far = np.full(S, self._safe_m + c.clearance_cap_m + 1.0)
        if len(pts) == 0:
            return far
        band = self._safe_m + c.clearance_cap_m + self._grid_err_m
        x_lo, x_hi = min(float(X.min()), 0.0) - band, max(float(X.max()), 0.0) + band
        y_lo, y_hi = min(float(Y.min()), 0.0) - band, max(float(Y.max()), 0.0) + band
        px, py = pts[:, 0], pts[:, 1]
        near = pts[(px > x_lo) & (px < x_hi) & (py > y_lo) & (py < y_hi)]
        if len(near) == 0:
            return far
        method = c.clearance_method
        if method == "auto":
            method = "points" if X.size * len(near) <= c.exact_max_pairs else "grid"
        if method == "points":
            d2 = (X.reshape(-1, 1) - near[:, 0]) ** 2 + (Y.reshape(-1, 1) - near[:, 1]) ** 2
            return np.sqrt(d2.min(axis=1).reshape(X.shape).min(axis=1))
        res = c.resolution_m
        nx = int((x_hi - x_lo) / res) + 2
        ny = int((y_hi - y_lo) / res) + 2
        free = np.ones((ny, nx), dtype=bool)
        free[np.rint((near[:, 1] - y_lo) / res).astype(np.intp), np.rint((near[:, 0] - x_lo) / res).astype(np.intp)] = (
            False
        )
        field = ndimage.distance_transform_edt(free, sampling=res)
        F = field[np.rint((Y - y_lo) / res).astype(np.intp), np.rint((X - x_lo) / res).astype(np.intp)]
        err = self._grid_err_m
        lower = F - err
        # steps the grid cannot decide (true distance within +-err of the threshold) get an exact check
        border = (lower <= self._safe_m) & (F + err > self._safe_m)
        definite = (F + err <= self._safe_m).any(axis=1)
        border &= ~definite[:, None]
        clear = np.where(border, np.inf, lower).min(axis=1)
        if border.any():
            ia, ik = np.nonzero(border)
            bx, by = X[ia, ik], Y[ia, ik]
            lim = self._safe_m + err
            cand = near[
                (near[:, 0] > bx.min() - lim)
                & (near[:, 0] < bx.max() + lim)
                & (near[:, 1] > by.min() - lim)
                & (near[:, 1] < by.max() + lim)
            ]
            if len(cand):
                exact = np.sqrt(((bx[:, None] - cand[:, 0]) ** 2 + (by[:, None] - cand[:, 1]) ** 2).min(axis=1))
            else:
                exact = np.full(len(bx), lim)
            ex_min = np.full(S, np.inf)
            np.minimum.at(ex_min, ia, exact)
            clear = np.minimum(clear, ex_min)
        return clear

    # --- anti-stuck ----------------------------------------------------------------------
    def _free_direction(self, pts: np.ndarray, prefer_rad: float) -> float:
        """Robot-frame angle [rad] of the angular bin (and neighbours) whose nearest point is furthest."""
        c = self.config
        horizon = c.escape_distance_m + self._safe_m
        if len(pts) == 0:
            return wrap_angle(prefer_rad)
        r = np.hypot(pts[:, 0], pts[:, 1])
        a = np.arctan2(pts[:, 1], pts[:, 0])
        idx = np.clip(np.digitize(a, self._bin_edges) - 1, 0, c.free_space_bins - 1)
        nearest = np.full(c.free_space_bins, horizon)
        np.minimum.at(nearest, idx, np.minimum(r, horizon))
        free = np.minimum(nearest, np.minimum(np.roll(nearest, 1), np.roll(nearest, -1)))
        dev = np.abs(np.angle(np.exp(1j * (self._bin_centres - prefer_rad))))
        return float(self._bin_centres[int(np.argmax(free - 0.05 * dev))])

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
                self._ref_xy = (pose.x, pose.y)
            return
        # progress: route distance shrinks, or (following a planner detour, which may lead away) the robot moves on
        detour_moving = (
            self._nav is not None
            and math.hypot(pose.x - self._ref_xy[0], pose.y - self._ref_xy[1]) > 2.0 * c.stuck_progress_m
        )
        idle = self._idle_s >= c.stuck_time_s  # commanded ~zero speed for stuck_time_s, not at the goal
        if not idle and (
            not math.isfinite(self._ref_progress_m)
            or remaining_m < self._ref_progress_m - c.stuck_progress_m
            or detour_moving
        ):
            self._ref_progress_m = min(remaining_m, self._ref_progress_m) if detour_moving else remaining_m
            self._ref_xy = (pose.x, pose.y)
            self._stall_s = 0.0
            return
        self._stall_s += c.dt
        if self._stall_s >= c.stuck_time_s or idle:
            world_a = pose.theta + self._free_direction(pts, prefer_rad=carrot_rad)
            self._escape_in_odom = (
                pose.x + c.escape_distance_m * math.cos(world_a),
                pose.y + c.escape_distance_m * math.sin(world_a),
            )
            self.in_recovery = True
            self.recoveries += 1
            self._recovery_left_s = c.recovery_time_s
            self._stall_s = 0.0
            self._idle_s = 0.0
            self._nav = None
            self._stuck_spots.append((pose.x, pose.y))
            del self._stuck_spots[: -c.max_stuck_spots]

    def _recovery_command(self, pose: Pose2D, pts: np.ndarray) -> Twist:
        """A decisive recovery step: turn toward the escape point, then drive to it.

        Turns in place at ``recovery_turn_fraction * max_angular`` (slowing so it
        stops on the bearing at the angular-acceleration limit) until the escape
        point is within ``recovery_heading_tol_rad``, then drives at
        ``recovery_speed_fraction * max_linear`` steering toward it. The step is
        ramped from the agent's own previous command, and its arc (held for
        ``horizon_s``) must clear ``radius + margin_m``; otherwise it only turns
        (a round footprint turning in place cannot hit anything), or backs away
        when already inside the margin.
        """
        c = self.config
        robot = self.robot
        v_prev, w_prev = self._last_cmd
        esc = self._local(pose, self._escape_in_odom)  # type: ignore[arg-type]
        err = math.atan2(esc[1], esc[0])
        if len(pts):
            # close to an obstacle: leave it by a heading that opens the distance (nearest point abeam or
            # behind), not along its tangent, where a controller's obstacle constraint holds the speed near zero
            r = np.hypot(pts[:, 0], pts[:, 1])
            k = int(np.argmin(r))
            if r[k] < self._safe_m + c.clearance_cap_m:
                b_near = math.atan2(pts[k, 1], pts[k, 0])
                rel = wrap_angle(err - b_near)
                away = 0.5 * math.pi + 0.2
                if abs(rel) < away:
                    err = wrap_angle(b_near + math.copysign(away, rel if rel != 0.0 else 1.0))
        w_turn = c.recovery_turn_fraction * float(robot.max_angular)
        turn_left_rad = max(abs(err) - 0.25 * c.recovery_heading_tol_rad, 0.0)
        w_stop = math.sqrt(2.0 * float(robot.max_angular_accel) * turn_left_rad)  # can still stop on the bearing
        w_spin = math.copysign(min(w_turn, max(w_stop, 0.2 * w_turn)), err)
        if abs(err) > c.recovery_heading_tol_rad:
            v, w = 0.0, w_spin
        else:
            v = c.recovery_speed_fraction * float(robot.max_linear)
            w = max(-w_turn, min(w_turn, 2.0 * err))
        out = self._saturate(v, w, v_prev, w_prev)
        if out.v != 0.0 and len(pts):
            tt = self._t
            wv = out.w if abs(out.w) > 1e-9 else 1e-9
            wt = wv * tt
            X = (out.v / wv) * np.sin(wt)
            sh = np.sin(0.5 * wt)
            Y = 2.0 * (out.v / wv) * sh * sh
            if not self._clearance(X[None, :], Y[None, :], pts)[0] > self._safe_m:
                r = np.hypot(pts[:, 0], pts[:, 1])
                if float(np.min(r)) < self._safe_m:
                    return self._no_admissible(pts, v_prev, w_prev)
                out = self._saturate(0.0, w_spin, v_prev, w_prev)  # blocked ahead: only turn
        self._last_w = out.w
        return out

    def _no_admissible(self, pts: np.ndarray, v_prev: float, w_prev: float) -> Twist:
        """Every arc collides: brake and turn toward free space; already inside the margin: back away."""
        if len(pts) == 0:
            return self._saturate(0.0, 0.0, v_prev, w_prev)
        r = np.hypot(pts[:, 0], pts[:, 1])
        k = int(np.argmin(r))
        ang = self._free_direction(pts, prefer_rad=0.0)
        w = math.copysign(self.robot.max_angular, ang) * min(1.0, abs(ang))
        v = 0.0
        if r[k] < self._safe_m and abs(pts[k, 0]) > 1e-6:
            v = -math.copysign(self.config.recovery_backup_m_per_s, pts[k, 0])
        out = self._saturate(v, w, v_prev, w_prev)
        self._last_w = out.w
        return out
