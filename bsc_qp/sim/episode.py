"""One simulated episode as an object: set up once, then :meth:`Episode.tick` until :attr:`Episode.finished`.

One control tick (default 20 Hz; physics at 100 Hz):

1. the world gives the true pose; the scanner gives obstacle points in the
   robot frame (and each point's velocity, what a people tracker would give);
   odometry gives the drifted pose (paper's drift). Scan and odometry go into
   the core tick loop (:class:`~bsc_qp.loop.ControlLoop`) stamped with the
   tick's time, as a robot's messages would; the loop's pose filter (the
   recipe's ``+estimator``, else none) gives the pose the robot navigates on;
2. the operator sees the visually delayed true pose and scan; its command
   (plus the published code's yaw-rate bias, if set) goes into the latency
   channel; the latest *delivered* command goes into the loop with the time
   it was sent and the time it arrived (so the loop computes its watchdog
   age and its latency exactly as on a robot);
3. the DWA agent plans on the loop's pose toward the goal and along the
   route, both given in **map** coordinates but read as odometry - that is
   the drift's effect; its command goes into the loop;
4. ``loop.tick(t)`` runs the controller and gives the command, which the
   world's low-level controller tracks for the next ``physics_hz / control_hz``
   physics steps; then the finish rule is checked on the true pose.

Random streams (all from ``numpy.random.SeedSequence(seed)``): layout, scanner
noise, operator, input latency, visual latency - independent, so every
controller sees the same layout, people and operator noise for a seed.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict
from typing import Any, Protocol

import numpy as np

from .._checks import number
from ..exceptions import ConfigurationError
from ..kinematics import RobotModel
from ..loop import ControlLoop
from ..recipes import Recipe, RecipeOptions, parse
from ..types import Pose2D, Twist
from .agent import DWAAgent, DWAConfig
from .disturbances import Disturbance, LatencyChannel, VisualDelay, YawRateBias, make_drift
from .frame import TickFrame
from .geometry import segments_cross
from .metrics import compute_metrics
from .operators import OperatorParams
from .operators.latency import make_operator
from .record import EpisodeRecord
from .recorder import SeriesRecorder, Tick
from .scenarios import MAX_TIME_LIMIT_S, Scenario, build_layout, load_scenario
from .sensors import LaserScanner, Odometry, ScannerConfig
from .world import World

__all__ = ["CommandSource", "Episode", "PROFILE_STAGES"]


class CommandSource(Protocol):
    """Who drives: the simulated operator (:class:`~bsc_qp.sim.operators.SimulatedOperator`), or a person
    through a UI. Each tick it is given the (visually delayed) view and returns the command it sends."""

    def reset(self) -> None:
        """Start of an episode."""

    def command(self, t: float, seen_pose: Pose2D, seen_scan: np.ndarray) -> Twist:
        """The command sent at time ``t`` [s] on the view it sees (true pose and scan, visually delayed)."""
        ...


def _callable_name(factory: Callable[..., Any]) -> str:
    mod = getattr(factory, "__module__", None) or "?"
    return f"{mod}:{getattr(factory, '__qualname__', type(factory).__name__)}"

#: Stages of :attr:`Episode.profile` (wall time [s] per stage).
PROFILE_STAGES = ("physics", "scanner", "dwa", "operator", "controller", "other")


class Episode:
    """A running episode (arguments as :func:`~bsc_qp.sim.runner.run_episode`).

    Attributes:
        scenario: The loaded scenario.
        world: The physics world.
        n_ticks: Ticks until the time limit.
        k: Ticks done so far.
        success: The finish rule was met.
        end_t: Simulated time at the end of the last tick [s].
        profile: Wall time [s] per stage (keys :data:`PROFILE_STAGES`).
        setup_s: Wall time of building the episode [s] (its own time is this plus the sum of ``profile``).
    """

    def __init__(
        self,
        scenario: str | Scenario,
        controller: str | Recipe | Callable[[RobotModel], Any],
        *,
        operator: OperatorParams | CommandSource | None = None,
        disturbance: Disturbance = Disturbance(),  # noqa: B008 - frozen, immutable default
        seed: int = 0,
        control_hz: float = 20.0,
        physics_hz: float = 100.0,
        record_series: bool = True,
        scanner: ScannerConfig | None = None,
        observers: Sequence[Callable[[TickFrame], None]] = (),
        pose_filter: Any = None,
    ) -> None:
        setup_t0 = time.perf_counter()
        recipe = None if callable(controller) and not isinstance(controller, (str, Recipe)) else parse(controller)
        number("control_hz", control_hz, minimum=0.0, strict=True, unit="Hz")
        number("physics_hz", physics_hz, minimum=0.0, strict=True, unit="Hz")
        substeps = physics_hz / control_hz
        if abs(substeps - round(substeps)) > 1e-9 or round(substeps) < 1:
            requirement = f"must be an integer multiple of control_hz={control_hz}"
            raise ConfigurationError("physics_hz", physics_hz, requirement)
        self.substeps = int(round(substeps))
        self.scenario = scen = load_scenario(scenario)
        number("time_limit_s", scen.time_limit_s, minimum=0.0, strict=True, maximum=MAX_TIME_LIMIT_S, unit="s")
        if recipe is not None:
            self.controller_name = recipe.spec
        else:
            self.controller_name = _callable_name(controller)  # type: ignore[arg-type]
        self._uses_operator = recipe is None or recipe.uses_operator
        self.seed = int(seed)
        self.disturbance = disturbance
        self.robot = robot = scen.robot_model()
        self.dt = dt = 1.0 / control_hz
        self.n_ticks = int(math.ceil(scen.time_limit_s * control_hz - 1e-9))

        ss = np.random.SeedSequence(seed)
        rng_layout, self._rng_scan, rng_op, rng_lat, rng_vis = (np.random.default_rng(s) for s in ss.spawn(5))
        self.layout = build_layout(scen, rng_layout)
        self.world = world = World(self.layout, robot, scen.start)
        self.laser = LaserScanner(world, scanner)
        self.odometry = Odometry(make_drift(disturbance.drift_model, disturbance.drift_rad_per_s, scen.start))
        self.latency = LatencyChannel(disturbance.delay_s, disturbance.delay_range_s, disturbance.jitter_s, rng_lat)
        self.visual = VisualDelay(disturbance.visual_delay_s, disturbance.visual_delay_range_s, rng_vis)
        self.bias = YawRateBias(disturbance.yaw_bias_rad_per_s)
        self.human: CommandSource
        if operator is None or isinstance(operator, OperatorParams):
            self.operator_params: OperatorParams | None = operator if operator is not None else OperatorParams()
            self.human = make_operator(self.operator_params, robot, scen.route, rng_op, disturbance, dt)
        elif callable(getattr(operator, "command", None)) and callable(getattr(operator, "reset", None)):
            self.operator_params = None  # a person (or the caller's own model) drives: no simulated traits
            self.human = operator
        else:
            raise ConfigurationError("operator", operator, "expected OperatorParams, None, or an object with "
                                     "reset() and command(t, seen_pose, seen_scan) -> Twist")
        self.human.reset()
        # the agent plans with the control period it is called at
        self.agent = DWAAgent(robot, DWAConfig(dt=dt)) if recipe is None or recipe.uses_agent else None
        if self.agent is not None:
            self.agent.reset()
        if recipe is not None:  # the robot's odometry integrator is the drift model's (the estimator's model)
            built = recipe.build(robot, RecipeOptions(odometry_model=disturbance.drift_model))
            self.ctrl, self.pose_filter = built.controller, built.pose_filter
        else:
            self.ctrl, self.pose_filter = controller(robot), None  # type: ignore[operator]
        if pose_filter is not None:
            self.pose_filter = pose_filter
        self.ctrl.reset()
        # THE tick loop (bsc_qp.loop), fed as a robot feeds it: each input with its sent and arrival time
        self.loop = ControlLoop(self.ctrl, rate_hz=control_hz, pose_filter=self.pose_filter)
        self.goal = (float(scen.goal[0]), float(scen.goal[1]))  # map coordinates, read as odometry by the robot
        self.route = tuple((float(x), float(y)) for x, y in scen.route)
        line = scen.finish.line
        self._line = None if line is None else ((float(line[0][0]), float(line[0][1])),
                                                 (float(line[1][0]), float(line[1][1])))
        self.loop.receive("goal", self.goal, arrival_s=0.0)
        self.observers = tuple(observers)
        self.recorder = SeriesRecorder(len(world.people), record_series)
        self.profile = dict.fromkeys(PROFILE_STAGES, 0.0)
        self.min_clearance_m = world.clearance()
        self.k = 0
        self.success = False
        self.end_t = 0.0
        self._prev_xy = (scen.start.x, scen.start.y)
        self._wall_t0 = time.perf_counter()
        self.setup_s = self._wall_t0 - setup_t0

    @property
    def finished(self) -> bool:
        """True once the finish rule was met or the time limit reached."""
        return self.success or self.k >= self.n_ticks

    def tick(self) -> Tick:
        """Run one control tick (sense, operator, agent, controller, physics, finish rule) and record it."""
        return self._tick(None, None)

    def _tick(self, true_pose: Pose2D | None, cast: np.ndarray | None) -> Tick:
        """:meth:`tick`; a lockstep batch (:mod:`bsc_qp.sim.batch`) passes the true pose it read and this
        pose's noise-free ray cast [m] (one kernel call for the batch), else both are None."""
        clock = time.perf_counter
        k, dt, world = self.k, self.dt, self.world
        t = k * dt
        t0 = clock()
        if true_pose is None:
            true_pose = world.robot_pose()
        ranges = self.laser.ranges(true_pose, self._rng_scan, cast)
        scan = self.laser.points_from_ranges(ranges)
        scan_velocity = self.laser.point_velocities(true_pose, scan)  # people move: what a tracker would give
        t1 = clock()
        loop = self.loop
        loop.receive_scan(scan, t, t, scan_velocity)
        odom = self.odometry.read(true_pose, t)
        loop.receive("odom", odom, t, t)
        nav = loop.pose(t)
        assert nav is not None  # odometry was received just now; the pose filter's output (else the odometry)
        self.visual.push(t, (true_pose, scan))
        t2 = clock()
        op_sent, op_cmd, op_age = self._operator(t)
        t3 = clock()
        true_twist = world.robot_twist()
        ag = self.agent.plan(nav, self.goal, scan, true_twist, self.route) if self.agent is not None else None
        if ag is not None:
            loop.receive("agent", ag, t, t)
        t4 = clock()
        res = loop.tick(t).result
        if res is None:  # odometry and scan arrive every tick here, so the loop's safety stop cannot happen
            raise RuntimeError("the tick loop stopped the simulated robot (odometry or scan lost)")
        t5 = clock()
        if self.observers:
            self._observe(TickFrame(
                k=k, t=t, dt=dt, true_pose=true_pose, true_twist=true_twist, odom_pose=odom,
                scan_angles_rad=self.laser.angles_rad, scan_ranges_m=ranges,
                scan_max_range_m=self.laser.config.max_range_m, scan_points=scan, operator_sent=op_sent,
                operator_received=op_cmd, operator_age_s=op_age, agent=ag, result=res,
                people_xy=world.people_positions(), people_velocity=world.people_velocities(),
                people_radius_m=world.people_radius_m,
            ))
        world.set_command(res.command)
        clear_tick = world.advance(dt, self.substeps)
        t6 = clock()
        done = self._finish(clear_tick)
        tick = Tick(k, t, true_pose, odom, op_sent, op_cmd, ag, res, clear_tick, done)
        self.recorder.record(tick, lambda: [(pb.position.x, pb.position.y) for pb in world.people_bodies])
        t7 = clock()
        self._account(t0, t1, t2, t3, t4, t5, t6, t7)
        return tick

    def _operator(self, t: float) -> tuple[Any, Any, float]:
        """The operator's command on its delayed view, through the latency channel; the latest delivered one
        goes into the tick loop with the time it was sent and the time it arrived.

        Returns:
            (command it sent, latest delivered command or None, that command's age since arrival [s]).
        """
        seen_pose, seen_scan = self.visual.view(t)
        op_sent = self.bias.apply(self.human.command(t, seen_pose, seen_scan))
        self.latency.send(t, op_sent)
        got = self.latency.receive(t)
        if got is None:
            return op_sent, None, 0.0
        if self._uses_operator:
            self.loop.receive("operator", got[0], arrival_s=got[1], sent_s=self.latency.latest_sent_s)
        return op_sent, got[0], max(0.0, t - got[1])

    def _observe(self, frame: TickFrame) -> None:
        for observe in self.observers:
            observe(frame)

    def _finish(self, clear_tick: float) -> bool:
        """After the physics: clearance, the finish rule on the true position, the clock; True when finished."""
        self.min_clearance_m = min(self.min_clearance_m, clear_tick)
        p = self.world.robot_body.position
        xy = (float(p.x), float(p.y))
        done = self._reached(xy)
        self._prev_xy = xy
        self.end_t = (self.k + 1) * self.dt
        self.k += 1
        self.success = done
        return done

    def _account(self, *stamps: float) -> None:
        """Add one tick's wall time per stage to :attr:`profile` (clock stamps between the stages)."""
        t0, t1, t2, t3, t4, t5, t6, t7 = stamps
        prof = self.profile
        prof["scanner"] += t1 - t0
        prof["operator"] += t3 - t2
        prof["dwa"] += t4 - t3
        prof["controller"] += t5 - t4
        prof["physics"] += t6 - t5
        prof["other"] += (t2 - t1) + (t7 - t6)

    def _reached(self, xy: tuple[float, float]) -> bool:
        """The scenario's finish rule on the true position after this tick's physics."""
        if self.scenario.finish.kind == "line" and self._line is not None:
            return segments_cross(self._prev_xy, xy, self._line[0], self._line[1])
        return math.hypot(xy[0] - self.goal[0], xy[1] - self.goal[1]) <= self.scenario.goal_radius_m

    def record(self) -> EpisodeRecord:
        """The episode's record so far (metrics over the ticks run)."""
        rec = self.recorder
        series = rec.series()
        events = [e.to_dict() for e in self.world.collision_events]
        robot = self.robot
        metrics = compute_metrics(
            series, events, success=self.success, time_s=self.end_t, max_linear=robot.max_linear,
            max_angular=robot.max_angular, min_clearance_m=self.min_clearance_m,
            approach=asdict(self.world.approach),
        )
        timing: dict[str, Any] = {"wall_s": time.perf_counter() - self._wall_t0}
        if rec.detail:
            timing["solve_time_s"] = np.asarray(rec.solve_times, dtype=float)
        return EpisodeRecord(
            scenario=self.scenario.name,
            controller=self.controller_name,
            seed=self.seed,
            disturbance=self.disturbance,
            operator=self.operator_params,
            metrics=metrics,
            series=series if rec.detail else {},
            geometry=self.layout.geometry_dict(),
            people_paths=rec.people_paths(),
            collision_events=events,
            active=rec.active,
            status=rec.status,
            timing=timing,
        )
