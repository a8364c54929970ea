r"""Simulated human operators: the stand-ins for the paper's volunteers.

The paper's studies had 12 (doorway, TurtleBot) and 14 (construction and lab,
Jackal) volunteers aged 18-24 driving by joystick/GUI (paper, Sec.
"Experiments"). :class:`SimulatedOperator` is a simple, human-like driver:

* **Route following by pure pursuit.** It follows map-frame waypoints
  (e.g. through a doorway) by steering toward a carrot ``lookahead_m`` ahead
  along the route: curvature :math:`\kappa = 2 y_c / \ell^2` for a carrot at
  :math:`(x_c, y_c)` in the robot frame, :math:`\ell = |(x_c, y_c)|`, so
  :math:`w = g\,v\,\kappa` with the over/under-steer gain :math:`g`. A carrot
  far off to the side or behind makes it turn on the spot first.
* **What it sees.** Its percept is the pose and the scan points as they were
  ``visual_delay_s`` ago (the runner supplies them).
* **Reaction time.** The command at time ``t`` is the intent it formed from
  the percept at ``t - reaction_time_s`` (an internal buffer keyed by ``t``);
  before it has reacted to anything it sends zero.
* **Obstacles.** Points ahead closer than ``slowdown_distance_m`` (clearance
  beyond the footprint) scale its speed down linearly, to zero at
  ``stop_distance_m``, and make it steer away from the side whose nearest
  point is more urgent (closer and more in front; walls alongside do not
  push, so a corridor centres the robot). When blocked it turns on the spot,
  toward the route if that lies to a side, else toward the freer side; closer
  than half the stop distance it backs off slowly.
* **Imperfect hands.** Yaw-rate noise (an Ornstein-Uhlenbeck process with
  standard deviation ``steering_noise_rad_per_s`` and correlation time
  ``noise_correlation_s``, drawn from the given generator), a joystick dead
  zone, saturation at a fraction of the robot's limits and optional
  quantisation into discrete steps (keyboard-like teleoperation).
* **Arriving.** It slows down over the last ``arrival_slowdown_m`` and stops
  within ``goal_tolerance_m`` of the final waypoint.

:func:`sample_operators` draws a seeded population with plausible spreads.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..exceptions import ConfigurationError
from ..kinematics import RobotModel
from ..types import Pose2D, Twist

__all__ = ["OperatorParams", "sample_operators", "SimulatedOperator"]


@dataclass(frozen=True)
class OperatorParams:
    """One simulated operator's traits (defaults: an attentive, average driver).

    Attributes:
        reaction_time_s: Delay from percept to command [s]. Young adults'
            simple visual reaction time is about 0.2-0.25 s; steering a
            vehicle adds decision time, so 0.3 s by default.
        steering_noise_rad_per_s: Standard deviation of the yaw-rate noise
            added to the intended command [rad/s].
        noise_correlation_s: Correlation time of that noise [s] (a human's
            steering error drifts rather than jitters).
        steering_gain: Multiplier on the pure-pursuit yaw rate: 1 = ideal,
            > 1 over-steers, < 1 under-steers [-].
        cruise_speed_m_per_s: Speed the operator drives at on a free path
            [m/s]; the paper set the teleoperation speed to a constant 1.0 m/s
            in both studies (Sec. "Study 2"), capped by the robot's limit.
        lookahead_m: Pure-pursuit carrot distance along the route [m].
        turn_in_place_rad: Above this heading error to the carrot the
            operator stops and turns on the spot [rad].
        max_turn_rate_fraction: Largest yaw rate used for turning on the spot
            and for avoidance, as a fraction of the robot's limit [-].
        linear_saturation: Joystick saturation: largest |v| as a fraction of
            the robot's ``max_linear`` [-].
        angular_saturation: Largest |w| as a fraction of ``max_angular`` [-].
        deadzone_fraction: Joystick dead zone as a fraction of full scale;
            smaller deflections are sent as zero [-].
        linear_steps: Quantisation of v into this many steps per direction
            (0 = continuous stick) [-].
        angular_steps: Quantisation of w into this many steps per direction
            (0 = continuous) [-].
        slowdown_distance_m: Clearance (beyond the footprint) ahead at which
            the operator starts slowing down [m].
        stop_distance_m: Clearance ahead at which forward speed reaches zero [m].
        avoid_gain: Yaw rate away from the nearest obstacle ahead, as a
            fraction of ``max_turn_rate_fraction * max_angular``, at zero clearance [-].
        arrival_slowdown_m: Distance to the final waypoint over which the
            operator slows down [m].
        goal_tolerance_m: The operator stops within this distance of the
            final waypoint [m].
    """

    reaction_time_s: float = 0.3
    steering_noise_rad_per_s: float = 0.1
    noise_correlation_s: float = 0.5
    steering_gain: float = 1.0
    cruise_speed_m_per_s: float = 1.0
    lookahead_m: float = 0.8
    turn_in_place_rad: float = 1.2
    max_turn_rate_fraction: float = 0.6
    linear_saturation: float = 1.0
    angular_saturation: float = 1.0
    deadzone_fraction: float = 0.03
    linear_steps: int = 0
    angular_steps: int = 0
    slowdown_distance_m: float = 0.8
    stop_distance_m: float = 0.15
    avoid_gain: float = 0.8
    arrival_slowdown_m: float = 0.8
    goal_tolerance_m: float = 0.15

    def __post_init__(self) -> None:
        nonneg = (
            "reaction_time_s",
            "steering_noise_rad_per_s",
            "deadzone_fraction",
            "stop_distance_m",
            "avoid_gain",
            "linear_steps",
            "angular_steps",
        )
        pos = (
            "noise_correlation_s",
            "steering_gain",
            "cruise_speed_m_per_s",
            "lookahead_m",
            "turn_in_place_rad",
            "max_turn_rate_fraction",
            "linear_saturation",
            "angular_saturation",
            "slowdown_distance_m",
            "arrival_slowdown_m",
            "goal_tolerance_m",
        )
        for name in nonneg + pos:
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value)):
                raise ConfigurationError(name, value, "must be a finite number")
            if value < 0.0 or (name in pos and value == 0.0):
                raise ConfigurationError(name, value, "must be > 0" if name in pos else "must be >= 0")
        for name in ("linear_saturation", "angular_saturation", "max_turn_rate_fraction"):
            if getattr(self, name) > 1.0:
                raise ConfigurationError(name, getattr(self, name), "is a fraction of the robot's limit, must be <= 1")
        if self.deadzone_fraction >= 1.0:
            raise ConfigurationError("deadzone_fraction", self.deadzone_fraction, "must be < 1")
        if self.stop_distance_m >= self.slowdown_distance_m:
            raise ConfigurationError("stop_distance_m", self.stop_distance_m, "must be < slowdown_distance_m")


def sample_operators(n: int, seed: int) -> list[OperatorParams]:
    """Draw a seeded population of operators.

    Stands in for the paper's 12 (study 1) and 14 (study 2) volunteers aged
    18-24. The spreads are plausible, not measured: reaction time
    N(0.30, 0.07) s clipped to [0.18, 0.6]; steering noise U(0.03, 0.25) rad/s;
    gain N(1.0, 0.15) clipped to [0.65, 1.4]; cruise speed U(0.6, 1.0) m/s;
    lookahead U(0.5, 1.2) m; angular saturation U(0.5, 1.0); dead zone
    U(0, 0.08); one in four uses a quantised (keyboard-like) input with 5-10
    steps; slowdown distance U(0.5, 1.2) m, stop distance U(0.08, 0.3) m.

    Args:
        n: Number of operators (>= 0).
        seed: Seed of ``numpy.random.default_rng``; same seed, same list.

    Returns:
        ``n`` OperatorParams (distinct with probability one).

    Raises:
        ConfigurationError: ``n`` is negative.
    """
    if int(n) != n or n < 0:
        raise ConfigurationError("n", n, "must be an integer >= 0")
    rng = np.random.default_rng(seed)
    out: list[OperatorParams] = []
    for _ in range(int(n)):
        reaction = float(np.clip(rng.normal(0.30, 0.07), 0.18, 0.6))
        noise = float(rng.uniform(0.03, 0.25))
        corr = float(rng.uniform(0.3, 1.0))
        gain = float(np.clip(rng.normal(1.0, 0.15), 0.65, 1.4))
        cruise = float(rng.uniform(0.6, 1.0))
        lookahead = float(rng.uniform(0.5, 1.2))
        turn_in_place = float(rng.uniform(0.9, 1.6))
        turn_rate = float(rng.uniform(0.4, 0.8))
        ang_sat = float(rng.uniform(0.5, 1.0))
        deadzone = float(rng.uniform(0.0, 0.08))
        quantised = bool(rng.uniform() < 0.25)
        steps = int(rng.integers(5, 11))
        slowdown = float(rng.uniform(0.5, 1.2))
        stop = float(rng.uniform(0.08, 0.3))
        avoid = float(rng.uniform(0.4, 1.0))
        arrival = float(rng.uniform(0.5, 1.2))
        out.append(
            OperatorParams(
                reaction_time_s=reaction,
                steering_noise_rad_per_s=noise,
                noise_correlation_s=corr,
                steering_gain=gain,
                cruise_speed_m_per_s=cruise,
                lookahead_m=lookahead,
                turn_in_place_rad=turn_in_place,
                max_turn_rate_fraction=turn_rate,
                linear_saturation=1.0,
                angular_saturation=ang_sat,
                deadzone_fraction=deadzone,
                linear_steps=steps if quantised else 0,
                angular_steps=steps if quantised else 0,
                slowdown_distance_m=slowdown,
                stop_distance_m=stop,
                avoid_gain=avoid,
                arrival_slowdown_m=arrival,
                goal_tolerance_m=0.15,
            )
        )
    return out


class SimulatedOperator:
    """A human-like teleoperator following a route on a (delayed) view of the world.

    Args:
        params: The operator's traits.
        robot: Robot model (limits, footprint radius).
        route: Waypoints in the MAP frame; the last one is where it stops.
        rng: Generator for the steering noise (the caller seeds it; :meth:`reset`
            does not rewind it).

    Raises:
        ConfigurationError: The route is empty or not finite.
    """

    def __init__(
        self, params: OperatorParams, robot: RobotModel, route: Sequence[tuple[float, float]], rng: np.random.Generator
    ) -> None:
        wps = np.asarray(route, dtype=float).reshape(-1, 2)
        if len(wps) == 0 or not np.isfinite(wps).all():
            raise ConfigurationError("route", route, "needs at least one finite (x, y) waypoint")
        self.params = params
        self.robot = robot
        self.route = wps
        self.rng = rng
        self._seg_len = np.hypot(*np.diff(wps, axis=0).T) if len(wps) > 1 else np.zeros(0)
        self.reset()

    def reset(self) -> None:
        """Forget route progress, the reaction buffer and the noise state."""
        self._seg = 0
        self._buffer: deque[tuple[float, float, float]] = deque()
        self._noise = 0.0
        self._t_last: float | None = None
        self.arrived = False

    # ------------------------------------------------------------------ public
    def command(self, t: float, seen_pose: Pose2D, seen_obstacles_in_robot: np.ndarray) -> Twist:
        """The operator's command at time ``t``.

        Args:
            t: Current simulation time [s] (non-decreasing between calls).
            seen_pose: The robot's true map pose as the operator sees it now
                (i.e. as it was ``visual_delay_s`` ago).
            seen_obstacles_in_robot: (N, 2) scan points in the robot frame of
                that pose [m]; (0, 2) for none.

        Returns:
            A finite Twist (``vy = 0``) within the robot's speed and
            wheel-speed limits.
        """
        p = self.params
        if seen_pose.is_finite() and math.isfinite(t):
            v_int, w_int = self._intent(seen_pose, np.asarray(seen_obstacles_in_robot, dtype=float).reshape(-1, 2))
            self._buffer.append((float(t), v_int, w_int))
        # the newest intent that is at least reaction_time_s old
        t_react = t - p.reaction_time_s
        while len(self._buffer) > 1 and self._buffer[1][0] <= t_react + 1e-12:
            self._buffer.popleft()
        if self._buffer and self._buffer[0][0] <= t_react + 1e-12:
            v, w = self._buffer[0][1], self._buffer[0][2]
        else:
            v, w = 0.0, 0.0
        w += self._step_noise(t) if (v != 0.0 or w != 0.0) else 0.0
        return self._hands(v, w)

    # ------------------------------------------------------------------ helpers
    def _step_noise(self, t: float) -> float:
        """Advance the Ornstein-Uhlenbeck steering noise to time ``t`` and return it [rad/s]."""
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

    def _hands(self, v: float, w: float) -> Twist:
        """Dead zone, saturation and quantisation of the stick, then the robot's limits."""
        p = self.params
        robot = self.robot
        full_v = robot.max_linear
        full_w = robot.max_angular
        fv = float(np.clip(v / full_v, -p.linear_saturation, p.linear_saturation))
        fw = float(np.clip(w / full_w, -p.angular_saturation, p.angular_saturation))
        if abs(fv) < p.deadzone_fraction:
            fv = 0.0
        if abs(fw) < p.deadzone_fraction:
            fw = 0.0
        if p.linear_steps:
            fv = round(fv * p.linear_steps) / p.linear_steps
            fv = float(np.clip(fv, -p.linear_saturation, p.linear_saturation))
        if p.angular_steps:
            fw = round(fw * p.angular_steps) / p.angular_steps
            fw = float(np.clip(fw, -p.angular_saturation, p.angular_saturation))
        names = robot.actuator_names()
        u = np.zeros(robot.n_u)
        u[names.index("v")] = fv * full_v
        u[names.index("w")] = fw * full_w
        u = robot.clamp_to_velocity_limits(u)
        return Twist(float(u[names.index("v")]), float(u[names.index("w")]), 0.0)

    def _progress(self, x: float, y: float) -> tuple[int, float]:
        """Segment index and arc position on it [m] of the robot's projection (never goes back)."""
        wps = self.route
        if len(wps) == 1:
            return 0, 0.0
        best_i, best_s, best_d = self._seg, 0.0, math.inf
        for i in range(self._seg, min(self._seg + 3, len(wps) - 1)):
            ax, ay = wps[i]
            L = self._seg_len[i]
            if L < 1e-9:
                s, d = 0.0, math.hypot(x - ax, y - ay)
            else:
                ux, uy = (wps[i + 1, 0] - ax) / L, (wps[i + 1, 1] - ay) / L
                s = min(max((x - ax) * ux + (y - ay) * uy, 0.0), L)
                d = math.hypot(x - ax - s * ux, y - ay - s * uy)
            if d < best_d - 1e-9:
                best_i, best_s, best_d = i, s, d
        # a segment whose end has been reached is done
        while best_i < len(wps) - 2 and best_s >= self._seg_len[best_i] - 1e-9:
            best_i, best_s = best_i + 1, 0.0
        self._seg = best_i
        return best_i, best_s

    def _carrot(self, i: int, s: float) -> tuple[float, float]:
        """Point ``lookahead_m`` along the route from segment ``i`` at ``s`` (the last waypoint at most)."""
        wps = self.route
        if len(wps) == 1:
            return float(wps[0, 0]), float(wps[0, 1])
        left = self.params.lookahead_m
        while i < len(wps) - 1:
            L = self._seg_len[i]
            if s + left <= L or i == len(wps) - 2:
                f = min(s + left, L) / L if L > 1e-9 else 1.0
                a, b = wps[i], wps[i + 1]
                return float(a[0] + f * (b[0] - a[0])), float(a[1] + f * (b[1] - a[1]))
            left -= L - s
            i, s = i + 1, 0.0
        return float(wps[-1, 0]), float(wps[-1, 1])

    def _intent(self, pose: Pose2D, pts: np.ndarray) -> tuple[float, float]:
        """What the operator wants to send, from one percept: (v [m/s], w [rad/s])."""
        p = self.params
        robot = self.robot
        end = self.route[-1]
        d_end = math.hypot(end[0] - pose.x, end[1] - pose.y)
        i, s = self._progress(pose.x, pose.y)
        on_last = i >= len(self.route) - 2
        if d_end < p.goal_tolerance_m or (self.arrived and d_end < 2.0 * p.goal_tolerance_m):
            self.arrived = True
            return 0.0, 0.0
        self.arrived = False
        cx, cy = self._carrot(i, s)
        c, sn = math.cos(pose.theta), math.sin(pose.theta)
        dx, dy = cx - pose.x, cy - pose.y
        xl, yl = c * dx + sn * dy, -sn * dx + c * dy
        ell2 = xl * xl + yl * yl
        heading_err = math.atan2(yl, xl)
        turn_rate = p.max_turn_rate_fraction * robot.max_angular
        v = min(p.cruise_speed_m_per_s, robot.max_linear)
        if on_last or d_end < p.arrival_slowdown_m:
            v *= min(1.0, max(0.25, d_end / p.arrival_slowdown_m))
        if abs(heading_err) > p.turn_in_place_rad:
            v = 0.0
            w = math.copysign(turn_rate, heading_err)
        else:
            kappa = 2.0 * yl / max(ell2, 1e-6)
            w = p.steering_gain * v * kappa
            w = min(max(w, -robot.max_angular), robot.max_angular)
        # obstacles close ahead: slow down, and steer away from the more urgent side
        if len(pts):
            fin = np.isfinite(pts).all(axis=1)
            ahead = pts[fin & (pts[:, 0] > 0.0)]
            if len(ahead):
                ahead = ahead[np.abs(ahead[:, 1]) < robot.radius + p.slowdown_distance_m]
            if len(ahead):
                rng_m = np.hypot(ahead[:, 0], ahead[:, 1])
                clear = rng_m - robot.radius
                # urgency: 1 at contact, 0 at the slowdown distance, times cos(bearing) so that walls
                # alongside do not push (a corridor centres the robot instead of bouncing it)
                urgency = np.clip(1.0 - clear / p.slowdown_distance_m, 0.0, 1.0) * ahead[:, 0] / np.maximum(rng_m, 1e-9)
                left = ahead[:, 1] > 0.0
                u_left = float(urgency[left].max()) if left.any() else 0.0
                u_right = float(urgency[~left].max()) if (~left).any() else 0.0
                # speed scaling only for points in the swept corridor (footprint + 5 cm): gap ahead of the
                # footprint's front edge at that lateral offset
                half_w = robot.radius + 0.05
                corridor = np.abs(ahead[:, 1]) < half_w
                f = 1.0
                front = math.inf
                if corridor.any():
                    a = ahead[corridor]
                    front = float(np.min(a[:, 0] - np.sqrt(np.maximum(half_w * half_w - a[:, 1] ** 2, 0.0))))
                    f = min(1.0, max(0.0, (front - p.stop_distance_m) / (p.slowdown_distance_m - p.stop_distance_m)))
                    v *= f
                if f < 0.2:
                    # blocked ahead: turn on the spot toward the route if it is off to a side (slowing the turn
                    # as the heading comes round), else toward the freer side
                    if abs(heading_err) > 0.3:
                        w = math.copysign(min(turn_rate, 0.3 + 1.5 * abs(heading_err)), heading_err)
                    else:
                        side = u_right - u_left
                        if abs(side) < 0.05:
                            side = heading_err if heading_err != 0.0 else 1.0
                        w = math.copysign(0.5 * turn_rate, side)
                else:
                    w += p.avoid_gain * turn_rate * (u_right - u_left)
                if front < 0.5 * p.stop_distance_m:
                    v = -min(0.15, 0.2 * robot.max_linear)  # too close: back off a little
        return v, w
