"""Anti-stuck: when the agent stalls, a decisive recovery toward the freest direction.

When progress along the route stalls for ``stuck_time_s``, or the agent's own
commanded speed has stayed below ``idle_speed_fraction * max_linear`` that
long away from the goal, the agent runs a recovery of at most
``recovery_time_s``: it heads for an escape point in the freest direction of
its scan. The recovery is decisive rather than a re-weighted DWA step: it
turns in place at ``recovery_turn_fraction * max_angular`` until the escape
point is within ``recovery_heading_tol_rad``, then drives at
``recovery_speed_fraction * max_linear`` (only turning while that arc is
blocked, backing up slowly when already inside the margin), ramped from its
**own** previous command rather than from the executed one. Under blended
control the executed command is the blend with the operator's; a window
centred on it let an operator pulling the other way (e.g. a delayed operator
flipping his yaw rate by the doorway's bucket) pin the agent's proposals near
zero, so both cancelled out for a minute or more. The spot where it got stuck
is remembered (odometry frame, until :meth:`Recovery.reset`) as a virtual
obstacle of radius ``stuck_spot_radius_m`` for the line-of-sight tests and
the local planner, so it does not drive back into the same dead end.
"""

from __future__ import annotations

import math

import numpy as np

from ...kinematics import RobotModel
from ...types import Pose2D, Twist, wrap_angle
from .clearance import ArcClearance, FreeDirection
from .config import DWAConfig
from .rollout import ArcRollout
from .window import DynamicWindow

__all__ = ["Recovery"]


class Recovery:
    """Stall detection, the escape point, the recovery command and the remembered stuck spots.

    Args:
        robot: Robot model (speed and acceleration limits).
        config: Planner settings.
        window: Saturation to the robot's limits.
        rollout: Arc rollout (a recovery's drive must clear ``safe_m`` over the horizon).
        clearance: Arc clearance of the scan.
        free_direction: Freest direction of the scan.

    Attributes:
        active: True while a recovery runs.
        escape: The escape point (odometry frame) of the running recovery, or None.
        count: Number of recoveries started since :meth:`reset`.
    """

    def __init__(self, robot: RobotModel, config: DWAConfig, window: DynamicWindow, rollout: ArcRollout,
                 clearance: ArcClearance, free_direction: FreeDirection) -> None:
        self.robot = robot
        self.config = config
        self.window = window
        self.rollout = rollout
        self.clearance = clearance
        self.free_direction = free_direction
        self.safe_m = clearance.safe_m
        a = np.linspace(0.0, 2.0 * math.pi, 12, endpoint=False)
        self._spot_ring = config.stuck_spot_radius_m * np.column_stack((np.cos(a), np.sin(a)))
        self.reset()

    def reset(self) -> None:
        """Forget the stall timers, the running recovery and the stuck spots."""
        self._ref_progress_m = math.inf
        self._ref_xy = (math.inf, math.inf)
        self._stall_s = 0.0
        self._idle_s = 0.0
        self._left_s = 0.0
        self.escape: tuple[float, float] | None = None
        self._stuck_spots: list[tuple[float, float]] = []
        self.active = False
        self.count = 0

    def at_goal(self, remaining_m: float) -> None:
        """At the goal: no stall, no idling, no recovery."""
        self._stall_s = 0.0
        self._idle_s = 0.0
        self._ref_progress_m = remaining_m
        self.active = False

    def note_command(self, v: float) -> None:
        """Count idle time: the agent's own speed below ``idle_speed_fraction * max_linear``.

        A recovery's own turn in place is not idling: it must not start the next recovery as soon as it ends.
        """
        vmin = self.config.idle_speed_fraction * float(self.robot.max_linear)
        self._idle_s = self._idle_s + self.config.dt if abs(v) < vmin and not self.active else 0.0

    def update(self, pose: Pose2D, remaining_m: float, pts: np.ndarray, carrot_rad: float, detour: bool) -> None:
        """Advance the stall timers; end a running recovery, or start one.

        Args:
            pose: Robot pose (odometry frame).
            remaining_m: Route distance left [m].
            pts: Scan points (robot frame) [m].
            carrot_rad: Bearing of the carrot in the robot frame [rad] (preferred escape direction).
            detour: True while the local planner holds a detour (moving on counts as progress then).
        """
        c = self.config
        if self.active:
            self._left_s -= c.dt
            esc = self.escape
            near_escape = esc is not None and math.hypot(esc[0] - pose.x, esc[1] - pose.y) < c.waypoint_reached_m
            if self._left_s <= 0.0 or near_escape:
                self.active = False
                self.escape = None
                self._stall_s = 0.0
                self._ref_progress_m = remaining_m
                self._ref_xy = (pose.x, pose.y)
            return
        # progress: route distance shrinks, or (following a planner detour, which may lead away) the robot moves on
        detour_moving = detour and math.hypot(pose.x - self._ref_xy[0], pose.y - self._ref_xy[1]) > (
            2.0 * c.stuck_progress_m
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
            world_a = pose.theta + self.free_direction(pts, prefer_rad=carrot_rad)
            self.escape = (
                pose.x + c.escape_distance_m * math.cos(world_a),
                pose.y + c.escape_distance_m * math.sin(world_a),
            )
            self.active = True
            self.count += 1
            self._left_s = c.recovery_time_s
            self._stall_s = 0.0
            self._idle_s = 0.0
            self._stuck_spots.append((pose.x, pose.y))
            del self._stuck_spots[: -c.max_stuck_spots]

    def with_stuck_spots(self, pose: Pose2D, target: tuple[float, float], pts: np.ndarray) -> np.ndarray:
        """Scan points plus rings of virtual points around remembered stuck spots (robot frame).

        Spots whose disc (grown by the footprint) holds the robot or the target are skipped.
        """
        if not self._stuck_spots:
            return pts
        spots = np.asarray(self._stuck_spots)
        keep_r = self.config.stuck_spot_radius_m + self.safe_m + 0.05
        keep = (np.hypot(spots[:, 0] - pose.x, spots[:, 1] - pose.y) > keep_r) & (
            np.hypot(spots[:, 0] - target[0], spots[:, 1] - target[1]) > keep_r
        )
        if not keep.any():
            return pts
        ring = (self._spot_ring + spots[keep][:, None, :]).reshape(-1, 2)
        return np.vstack((pts, pose.to_local(ring)))

    def command(self, pose: Pose2D, pts: np.ndarray, v_prev: float, w_prev: float) -> Twist:
        """A decisive recovery step: turn toward the escape point, then drive to it.

        Turns in place at ``recovery_turn_fraction * max_angular`` (slowing so it
        stops on the bearing at the angular-acceleration limit) until the escape
        point is within ``recovery_heading_tol_rad``, then drives at
        ``recovery_speed_fraction * max_linear`` steering toward it. The step is
        ramped from the agent's own previous command (``v_prev``, ``w_prev``), and
        its arc (held for ``horizon_s``) must clear ``radius + margin_m``; otherwise
        it only turns (a round footprint turning in place cannot hit anything), or
        backs away when already inside the margin.
        """
        c = self.config
        robot = self.robot
        esc = pose.to_local(np.asarray(self.escape))[0]
        err = math.atan2(esc[1], esc[0])
        if len(pts):
            # close to an obstacle: leave it by a heading that opens the distance (nearest point abeam or
            # behind), not along its tangent, where a controller's obstacle constraint holds the speed near zero
            r = np.hypot(pts[:, 0], pts[:, 1])
            k = int(np.argmin(r))
            if r[k] < self.safe_m + c.clearance_cap_m:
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
        out = self.window.saturate(v, w, v_prev, w_prev)
        if out.v != 0.0 and len(pts):
            X, Y, _ = self.rollout.arcs(np.array([out.v]), np.array([out.w]))
            if not self.clearance(X, Y, pts)[0] > self.safe_m:
                r = np.hypot(pts[:, 0], pts[:, 1])
                if float(np.min(r)) < self.safe_m:
                    return self.brake(pts, v_prev, w_prev)
                out = self.window.saturate(0.0, w_spin, v_prev, w_prev)  # blocked ahead: only turn
        return out

    def brake(self, pts: np.ndarray, v_prev: float, w_prev: float) -> Twist:
        """Every arc collides: brake and turn toward free space; already inside the margin: back away."""
        if len(pts) == 0:
            return self.window.saturate(0.0, 0.0, v_prev, w_prev)
        r = np.hypot(pts[:, 0], pts[:, 1])
        k = int(np.argmin(r))
        ang = self.free_direction(pts, prefer_rad=0.0)
        w = math.copysign(self.robot.max_angular, ang) * min(1.0, abs(ang))
        v = 0.0
        if r[k] < self.safe_m and abs(pts[k, 0]) > 1e-6:
            v = -math.copysign(self.config.recovery_backup_m_per_s, pts[k, 0])
        return self.window.saturate(v, w, v_prev, w_prev)
