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
* **Adapting to latency.** Given the round-trip latency it perceives,
  :math:`L` = ``perceived_latency_s`` (input latency plus visual delay, a
  constructor argument; 0 = no adaptation, the behaviour above exactly), it
  drives the way teleoperators learn to under delay:

  - *internal forward model* (a Smith predictor of its own commands): it
    remembers what it sent and integrates those commands (``robot.integrate``,
    exact arcs) forward from the pose it sees over :math:`cL`,
    :math:`c` = ``latency_compensation`` in [0, 1]. With fixed delays and
    :math:`c = 1` that is the pose at which a command sent now takes effect
    (the commands sent during the last :math:`L` seconds are exactly those the
    robot executes between the seen instant and then). It steers from the
    predicted pose, with the scan points moved into the predicted robot frame;
  - *caution*: speed :math:`v / (1 + k_v L)` and steering gain / turn rate
    :math:`g / (1 + k_w L)`, ``caution_speed_per_s`` :math:`k_v`,
    ``caution_steer_per_s`` :math:`k_w` [1/s];
  - *model-mismatch check*: it compares what it sees with what it predicted
    for that view; when they disagree (the robot is blocked, or the agent
    overrules it) it trusts the model less and steers more from the view
    (``model_trust_tolerance_m``);
  - *move and wait*: while turning on the spot it stops and waits for the view
    to catch up once the rotation it has sent but not yet seen (the last
    :math:`L` seconds of its commands) exceeds ``wait_fraction`` of the heading
    error it sees (0 disables).

  Users in the paper completed every run under 0.5-2 s of delay, more slowly
  (time differed significantly for every delay, distance only at 2 s; paper,
  Study 1 results).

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

#: Time step of the operator's internal forward model [s]: its sent commands are averaged over chunks of
#: this length and each chunk is integrated as one exact arc (a coarse mental model, and a cheap one:
#: about 13 arcs per tick at 2.5 s of latency instead of 50).
_MODEL_STEP_S = 0.2


@dataclass(frozen=True)
class OperatorParams:
    """One simulated operator's traits (defaults: an attentive, average driver).

    Attributes:
        reaction_time_s: Delay from percept to command [s]. Young adults'
            simple visual reaction time is about 0.2 s (mean ~0.19 s for
            college-age adults in R. J. Kosinski, "A literature review on
            reaction time", Clemson University, 2008/2013; A. T. Welford,
            "Reaction Times", Academic Press, 1980); steering a vehicle adds
            decision time, so 0.3 s by default - an illustrative modelling
            choice, not a measured value of the paper's volunteers.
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
        latency_compensation: Fraction of the perceived latency its internal
            forward model covers: 0 = steers from what it sees, 1 = full
            Smith predictor [-].
        caution_speed_per_s: Speed scaling with perceived latency ``L``:
            ``v / (1 + caution_speed_per_s * L)`` [1/s].
        caution_steer_per_s: Steering gain and turn rate scaling with ``L``:
            ``/ (1 + caution_steer_per_s * L)`` [1/s].
        wait_fraction: Move and wait: when turning on the spot, stop once the
            sent-but-unseen rotation exceeds this fraction of the seen heading
            error, until the view catches up (0 = never waits) [-].
        model_trust_tolerance_m: Model-mismatch check of the forward model: when
            the pose it now sees differs from what it predicted for this view
            by ``e`` = position error [m] + 0.3 m/rad x heading error [rad], its
            trust in the model drops to ``clip(2 - e / tolerance, 0, 1)``
            (full trust below the tolerance, none at twice it), scaling the
            prediction horizon; trust recovers at 0.5 per second. Models a
            driver who notices the robot is not doing what was sent (blocked,
            or overruled by the agent) and goes back to what it sees [m].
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
    latency_compensation: float = 0.8
    caution_speed_per_s: float = 0.3
    caution_steer_per_s: float = 0.3
    wait_fraction: float = 0.0
    model_trust_tolerance_m: float = 0.3

    def __post_init__(self) -> None:
        nonneg = (
            "reaction_time_s",
            "steering_noise_rad_per_s",
            "deadzone_fraction",
            "stop_distance_m",
            "avoid_gain",
            "linear_steps",
            "angular_steps",
            "latency_compensation",
            "caution_speed_per_s",
            "caution_steer_per_s",
            "wait_fraction",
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
            "model_trust_tolerance_m",
        )
        for name in nonneg + pos:
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value)):
                raise ConfigurationError(name, value, "must be a finite number")
            if value < 0.0 or (name in pos and value == 0.0):
                raise ConfigurationError(name, value, "must be > 0" if name in pos else "must be >= 0")
        for name in (
            "linear_saturation", "angular_saturation", "max_turn_rate_fraction", "latency_compensation", "wait_fraction"
        ):
            if getattr(self, name) > 1.0:
                raise ConfigurationError(name, getattr(self, name), "is a fraction, must be <= 1")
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
    Latency adaptation (drawn from a second stream, ``default_rng([seed, 1])``,
    so the traits above are unchanged by it): latency compensation
    U(0.8, 1.0); caution on speed U(0.15, 0.45) 1/s and on steering
    U(0.15, 0.45) 1/s; one in two uses move and wait with a wait fraction
    U(0.6, 1.0); model-mismatch tolerance U(0.3, 0.6) m.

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
    rng_lat = np.random.default_rng([seed, 1])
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
        compensation = float(rng_lat.uniform(0.8, 1.0))
        caution_v = float(rng_lat.uniform(0.15, 0.45))
        caution_w = float(rng_lat.uniform(0.15, 0.45))
        waits = bool(rng_lat.uniform() < 0.5)
        wait_fraction = float(rng_lat.uniform(0.6, 1.0))
        trust_tol = float(rng_lat.uniform(0.3, 0.6))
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
                latency_compensation=compensation,
                caution_speed_per_s=caution_v,
                caution_steer_per_s=caution_w,
                wait_fraction=wait_fraction if waits else 0.0,
                model_trust_tolerance_m=trust_tol,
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
        perceived_latency_s: Round-trip latency the operator perceives and
            adapts to: nominal input latency plus visual delay [s]. 0 (default)
            = no adaptation (no forward model, no caution, no waiting).

    Raises:
        ConfigurationError: The route is empty or not finite, or the latency is negative.
    """

    def __init__(
        self,
        params: OperatorParams,
        robot: RobotModel,
        route: Sequence[tuple[float, float]],
        rng: np.random.Generator,
        *,
        perceived_latency_s: float = 0.0,
    ) -> None:
        wps = np.asarray(route, dtype=float).reshape(-1, 2)
        if len(wps) == 0 or not np.isfinite(wps).all():
            raise ConfigurationError("route", route, "needs at least one finite (x, y) waypoint")
        lat = perceived_latency_s
        if not (isinstance(lat, (int, float)) and math.isfinite(lat) and lat >= 0.0):
            raise ConfigurationError("perceived_latency_s", lat, "must be a finite number >= 0 [s]")
        self.perceived_latency_s = float(lat)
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
        # commands sent (time [s], Twist), newest last, kept for perceived_latency_s (forward model)
        self._sent: deque[tuple[float, Twist]] = deque()
        # forward-model predictions (time [s] at which that view is due, predicted pose), and the trust in them
        self._predictions: deque[tuple[float, Pose2D]] = deque()
        self._trust = 1.0
        self._t_trust: float | None = None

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
        lat = self.perceived_latency_s
        if seen_pose.is_finite() and math.isfinite(t):
            pts = np.asarray(seen_obstacles_in_robot, dtype=float).reshape(-1, 2)
            if lat > 0.0:
                pose, unseen_rad = self._predict(t, seen_pose)
                v_int, w_int = self._intent(pose, self._move_points(pts, seen_pose, pose), seen_pose, unseen_rad)
            else:
                v_int, w_int = self._intent(seen_pose, pts)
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
        out = self._hands(v, w)
        if lat > 0.0 and math.isfinite(t):
            sent = self._sent
            sent.append((float(t), out))
            while len(sent) > 1 and sent[1][0] <= t - lat:
                sent.popleft()
        return out

    # ------------------------------------------------------------------ helpers
    def _predict(self, t: float, seen_pose: Pose2D) -> tuple[Pose2D, float]:
        """Internal forward model: the pose ``c * L`` ahead of the seen one, and the unseen rotation.

        The commands sent during ``[t - L, t]`` are the ones the robot executes
        from the seen instant until a command sent now takes effect (fixed
        delays); the model integrates those of ``[t - L, t - L + c L]`` from
        ``seen_pose`` (each held until the next one; zero before the first),
        averaged over chunks of ``_MODEL_STEP_S``.

        Returns:
            (predicted map pose, rotation sent during the last ``L`` seconds [rad]).
        """
        lat = self.perceived_latency_s
        t0 = t - lat
        horizon = self._update_trust(t, seen_pose) * self.params.latency_compensation * lat
        t_pred = t0 + horizon
        pose = seen_pose
        unseen_rad = 0.0
        sent = self._sent
        n = len(sent)
        # a coarse internal model: commands averaged over chunks of _MODEL_STEP_S, one exact arc per chunk
        sum_v = sum_w = sum_s = 0.0
        for k in range(n):
            tk, cmd = sent[k]
            tk1 = sent[k + 1][0] if k + 1 < n else t
            lo = max(tk, t0)
            if tk1 <= lo:
                continue
            unseen_rad += cmd.w * (tk1 - lo)
            dur = min(tk1, t_pred) - lo
            if dur <= 0.0:
                continue
            sum_v += cmd.v * dur
            sum_w += cmd.w * dur
            sum_s += dur
            if sum_s >= _MODEL_STEP_S:
                pose = self.robot.integrate(pose, Twist(sum_v / sum_s, sum_w / sum_s), sum_s)
                sum_v = sum_w = sum_s = 0.0
        if sum_s > 0.0:
            pose = self.robot.integrate(pose, Twist(sum_v / sum_s, sum_w / sum_s), sum_s)
        self._predictions.append((t + horizon, pose))
        return pose, unseen_rad

    def _update_trust(self, t: float, seen_pose: Pose2D) -> float:
        """Compare the seen pose with the prediction made for this view; return the trust in [0, 1]."""
        preds = self._predictions
        while len(preds) > 1 and preds[1][0] <= t + 1e-9:
            preds.popleft()
        target = 1.0
        if preds and preds[0][0] <= t + 1e-9:
            _, old = preds.popleft()
            err = math.hypot(old.x - seen_pose.x, old.y - seen_pose.y)
            err += 0.3 * abs(math.remainder(old.theta - seen_pose.theta, math.tau))
            target = min(1.0, max(0.0, 2.0 - err / self.params.model_trust_tolerance_m))
        dt = 0.0 if self._t_trust is None else max(0.0, t - self._t_trust)
        self._t_trust = t
        self._trust = min(target, self._trust + 0.5 * dt)
        return self._trust

    @staticmethod
    def _move_points(pts: np.ndarray, seen_pose: Pose2D, pose: Pose2D) -> np.ndarray:
        """Scan points in the frame of ``seen_pose`` re-expressed in the frame of ``pose`` [m]."""
        if len(pts) == 0:
            return pts
        dth = seen_pose.theta - pose.theta
        c, s = math.cos(dth), math.sin(dth)
        cp, sp = math.cos(pose.theta), math.sin(pose.theta)
        dx, dy = seen_pose.x - pose.x, seen_pose.y - pose.y
        ox, oy = cp * dx + sp * dy, -sp * dx + cp * dy
        out = np.empty_like(pts)
        out[:, 0] = c * pts[:, 0] - s * pts[:, 1] + ox
        out[:, 1] = s * pts[:, 0] + c * pts[:, 1] + oy
        return out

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

    def _intent(
        self, pose: Pose2D, pts: np.ndarray, seen_pose: Pose2D | None = None, unseen_rad: float = 0.0
    ) -> tuple[float, float]:
        """What the operator wants to send, from one percept: (v [m/s], w [rad/s]).

        Args:
            pose: Pose it steers from (seen, or predicted by the forward model), map frame.
            pts: Scan points in the frame of ``pose`` [m].
            seen_pose: The pose it actually sees (None: ``pose``, no latency adaptation).
            unseen_rad: Rotation it sent that the view does not show yet [rad] (move and wait).
        """
        p = self.params
        lat = self.perceived_latency_s if seen_pose is not None else 0.0
        steer_scale = 1.0 / (1.0 + p.caution_steer_per_s * lat)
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
        if lat > 0.0:
            turn_rate *= steer_scale
            v /= 1.0 + p.caution_speed_per_s * lat
        if on_last or d_end < p.arrival_slowdown_m:
            v *= min(1.0, max(0.25, d_end / p.arrival_slowdown_m))
        waiting = False
        if seen_pose is not None and p.wait_fraction > 0.0:
            # move and wait: enough rotation is on its way to close the heading error it sees
            c0, s0 = math.cos(seen_pose.theta), math.sin(seen_pose.theta)
            ex, ey = cx - seen_pose.x, cy - seen_pose.y
            seen_err = math.atan2(-s0 * ex + c0 * ey, c0 * ex + s0 * ey)
            waiting = unseen_rad * heading_err > 0.0 and abs(unseen_rad) >= p.wait_fraction * abs(seen_err)
        if abs(heading_err) > p.turn_in_place_rad:
            v = 0.0
            w = 0.0 if waiting else math.copysign(turn_rate, heading_err)
        else:
            kappa = 2.0 * yl / max(ell2, 1e-6)
            w = p.steering_gain * steer_scale * v * kappa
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
                        w = math.copysign(min(turn_rate, (0.3 + 1.5 * abs(heading_err)) * steer_scale), heading_err)
                        w = 0.0 if waiting else w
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
