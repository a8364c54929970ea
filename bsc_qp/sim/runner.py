"""Run one simulated episode: world, sensors, disturbances, agent, operator, controller.

One control tick (default 20 Hz; physics at 100 Hz):

1. the world gives the true pose; the scanner gives obstacle points in the
   robot frame; odometry gives the drifted pose (paper's drift);
2. the DWA agent plans on the odometry pose toward the goal and along the
   route, both given in **map** coordinates but read as odometry - that is
   the drift's effect;
3. the operator sees the visually delayed true pose and scan; its command
   (plus the published code's yaw-rate bias, if set) goes into the latency
   channel; the controller gets the latest *delivered* command and its age
   since arrival (watchdog);
4. ``controller.step(pose=odom, operator, autonomy, goal, obstacles=scan, dt)``
   gives the command, which the world's low-level controller tracks for the
   next ``physics_hz / control_hz`` physics steps.

Controllers (:func:`make_controller`): ``autonomy`` gets ``operator=None``
(the simulated operator still runs on its own random stream, so ``op_*``
series and ``operator_deviation`` say how far the agent was from what the
operator would have done); ``manual`` and ``operator-cbf`` run no agent (``ag_*`` are NaN); ``manual``
brakes while no operator command has arrived yet (the first ``delay_s``).

Success: the scenario's finish rule (goal radius or marker line, true pose)
is met before ``time_limit_s``. Same seed -> bit-identical record (series,
metrics, active-constraint labels, statuses, events); wall-clock timings (solver
time per tick, episode wall time) are kept apart in ``EpisodeRecord.timing``.

Random streams (all from ``numpy.random.SeedSequence(seed)``): layout, scanner
noise, operator, input latency, visual latency - independent, so every
controller sees the same layout, people and operator noise for a seed.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import ConfigurationError
from ..kinematics import RobotModel
from ..types import Twist
from .disturbances import DRIFT_MODELS, LatencyChannel, VisualDelay, YawRateBias, make_drift
from .frame import TickFrame
from .geometry import segments_cross
from .metrics import compute_metrics
from .scenarios import Scenario, build_layout, load_scenario
from .sensors import LaserScanner, Odometry, ScannerConfig
from .world import World

__all__ = [
    "Disturbance",
    "EpisodeRecord",
    "CONTROLLERS",
    "SERIES_NAMES",
    "TIMING_NAMES",
    "make_controller",
    "run_episode",
]

CONTROLLERS = ("qp", "linear", "linear-angular", "linear-stop", "operator-cbf", "manual", "autonomy")
#: Controllers that never use the agent (the simulator does not run it for them).
NO_AGENT = ("manual", "operator-cbf")
SERIES_NAMES = (
    "t", "x", "y", "theta", "odom_x", "odom_y", "odom_theta", "op_v", "op_w", "op_sent_v", "op_sent_w",
    "ag_v", "ag_w", "cmd_v", "cmd_w", "alpha", "fallback", "n_active", "obstacle_active", "clearance_m",
)
#: Wall-clock series kept in ``EpisodeRecord.timing`` (not deterministic, so not in ``series``).
TIMING_NAMES = ("solve_time_s",)
_NAN = float("nan")


@dataclass(frozen=True)
class Disturbance:
    """The faults injected into an episode.

    Attributes:
        delay_s: Fixed operator input latency [s] (published code: re-publish after ``delay_time``).
        delay_range_s: Per-message uniform input latency (min, max) [s], order kept (paper study 2: 0.5-1.5 s).
        jitter_s: Extra uniform ``[0, jitter_s]`` input latency per message [s], order kept.
        visual_delay_s: The operator sees the world this late [s].
        visual_delay_range_s: Per-frame uniform visual latency (min, max) [s].
        drift_rad_per_s: Paper's odometry drift rate [rad/s] (the odometry heading error grows at this rate).
        yaw_bias_rad_per_s: Published code's drift: bias added to the operator's yaw rate [rad/s].
        drift_model: How the odometry drifts (:data:`~bsc_qp.sim.disturbances.DRIFT_MODELS`):
            ``"gyro-bias"`` (default; dead reckoning with a biased gyro, the paper's defective IMU)
            or ``"frame-rotation"`` (the odometry frame rotates about the start).
    """

    delay_s: float = 0.0
    delay_range_s: tuple[float, float] | None = None
    jitter_s: float = 0.0
    visual_delay_s: float = 0.0
    visual_delay_range_s: tuple[float, float] | None = None
    drift_rad_per_s: float = 0.0
    yaw_bias_rad_per_s: float = 0.0
    drift_model: str = DRIFT_MODELS[0]

    def __post_init__(self) -> None:
        if self.drift_model not in DRIFT_MODELS:
            raise ConfigurationError("drift_model", self.drift_model, f"choose one of {list(DRIFT_MODELS)}")
        for name in ("delay_s", "jitter_s", "visual_delay_s"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ConfigurationError(name, v, "must be a finite number >= 0 [s]")
        for name in ("delay_range_s", "visual_delay_range_s"):
            r = getattr(self, name)
            if r is not None:
                if len(r) != 2 or not all(math.isfinite(x) for x in r) or not (0 <= r[0] <= r[1]):
                    raise ConfigurationError(name, r, "expected (min, max) with 0 <= min <= max [s]")
                object.__setattr__(self, name, (float(r[0]), float(r[1])))
        for name in ("drift_rad_per_s", "yaw_bias_rad_per_s"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v)):
                raise ConfigurationError(name, v, "must be a finite number [rad/s]")

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Disturbance:
        """Inverse of ``dataclasses.asdict`` (lists become tuples)."""
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()})


def _operator_params_cls() -> Any:
    from .operators import OperatorParams

    return OperatorParams


@dataclass
class EpisodeRecord:
    """Everything one episode produced.

    Attributes:
        scenario: Scenario name.
        controller: Controller name (one of :data:`CONTROLLERS`).
        seed: Seed.
        disturbance: Injected faults.
        operator: Operator parameters used.
        metrics: See :mod:`bsc_qp.sim.metrics` (keys exactly ``METRIC_NAMES``).
        series: Per-control-tick arrays (keys :data:`SERIES_NAMES`); poses true/map
            unless ``odom_*``; ``op_*`` is the operator command the controller received
            (NaN before the first arrives), ``op_sent_*`` the one the operator issued;
            ``n_active`` the number of active constraints of the controller's tick (float),
            ``obstacle_active`` 1.0 when one of them is an obstacle row (label ``obstacle_*``).
        geometry: Static geometry for plotting (JSON-able).
        people_paths: One (T, 2) array per person [m].
        collision_events: Dicts with ``t, x, y, impulse, robot_at_fault, other, approach_speed_m_s``.
        active: Per tick, the labels of the controller's active constraints (empty
            unless ``record_series``).
        status: Per tick, the controller's status string (empty unless ``record_series``).
        timing: Wall-clock measurements, not reproducible: ``solve_time_s`` (per-tick
            solver time [s], an array; only with ``record_series``) and ``wall_s``
            (episode wall time [s]).
    """

    scenario: str
    controller: str
    seed: int
    disturbance: Disturbance
    operator: Any
    metrics: dict[str, float | int | bool]
    series: dict[str, np.ndarray]
    geometry: dict = field(default_factory=dict)
    people_paths: list[np.ndarray] = field(default_factory=list)
    collision_events: list[dict] = field(default_factory=list)
    active: list[list[str]] = field(default_factory=list)
    status: list[str] = field(default_factory=list)
    timing: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able dict (NaN/inf become None)."""
        return {
            "scenario": self.scenario,
            "controller": self.controller,
            "seed": self.seed,
            "disturbance": dataclasses.asdict(self.disturbance),
            "operator": None if self.operator is None else dataclasses.asdict(self.operator),
            "metrics": {k: _json_num(v) for k, v in self.metrics.items()},
            "series": {k: [_json_num(x) for x in np.asarray(v, dtype=float).tolist()] for k, v in self.series.items()},
            "geometry": self.geometry,
            "people_paths": [np.asarray(p, dtype=float).tolist() for p in self.people_paths],
            "collision_events": [dict(e) for e in self.collision_events],
            "active": [list(a) for a in self.active],
            "status": list(self.status),
            "timing": {k: _json_timing(v) for k, v in self.timing.items()},
        }

    def to_json(self, path: str | Path) -> None:
        """Write :meth:`to_dict` as JSON, atomically (temporary file in the same folder, then ``os.replace``)."""
        path = Path(path)
        text = json.dumps(self.to_dict(), indent=1)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        try:
            with os.fdopen(fd, "w") as fh:
                fh.write(text)
            os.replace(tmp, path)
        except BaseException:
            try:
                os.unlink(tmp)
            except OSError:
                pass
            raise

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> EpisodeRecord:
        """Rebuild a record from :meth:`to_dict` output."""
        op = d.get("operator")
        if op is not None:
            op = _operator_params_cls()(**{k: tuple(v) if isinstance(v, list) else v for k, v in op.items()})
        metrics = {k: (_NAN if v is None else v) for k, v in d["metrics"].items()}
        return cls(
            scenario=d["scenario"],
            controller=d["controller"],
            seed=int(d["seed"]),
            disturbance=Disturbance.from_dict(d["disturbance"]),
            operator=op,
            metrics=metrics,
            series={k: np.array([_NAN if x is None else x for x in v], dtype=float) for k, v in d["series"].items()},
            geometry=d.get("geometry", {}),
            people_paths=[np.asarray(p, dtype=float).reshape(-1, 2) for p in d.get("people_paths", [])],
            collision_events=list(d.get("collision_events", [])),
            active=[[str(x) for x in a] for a in d.get("active", [])],
            status=[str(x) for x in d.get("status", [])],
            timing={k: np.array([_NAN if x is None else x for x in v], dtype=float) if isinstance(v, list) else v
                    for k, v in d.get("timing", {}).items()},
        )

    @classmethod
    def from_json(cls, path: str | Path) -> EpisodeRecord:
        """Read a record written by :meth:`to_json`."""
        return cls.from_dict(json.loads(Path(path).read_text()))


def _json_timing(v: Any) -> Any:
    if isinstance(v, (np.ndarray, list, tuple)):
        return [_json_num(x) for x in np.asarray(v, dtype=float).tolist()]
    return _json_num(v)


def _json_num(v: Any) -> Any:
    if isinstance(v, bool) or v is None:
        return v
    if isinstance(v, (int, np.integer)):
        return int(v)
    f = float(v)
    return f if math.isfinite(f) else None


# ---------------------------------------------------------------------- factories
def make_controller(name: str, robot: RobotModel) -> Any:
    """The controller behind a name in :data:`CONTROLLERS` (imported lazily).

    * ``qp``: ``BlendedQPController(robot, alpha=EnesBookAlpha())``
    * ``linear``: ``LinearBlendController(robot, alpha=EnesBookAlpha())`` (paper: all task components)
    * ``linear-angular``: ``LinearBlendController(..., variant="angular")`` (published code: yaw only)
    * ``linear-stop``: ``CollisionMonitorBlend(robot, alpha=EnesBookAlpha())``: the linear blend behind
      a Nav2-style collision monitor (:mod:`bsc_qp.baselines`)
    * ``operator-cbf``: ``OperatorCBFFilter(robot)``: the operator alone through the QP's barrier and limits
    * ``manual``: operator straight through, clipped (``ConstantAlpha(0.0)``; brakes without input)
    * ``autonomy``: agent only (``ConstantAlpha(1.0)``)

    Raises:
        ConfigurationError: Unknown name (the message lists the valid ones).
    """
    from ..arbitration import ConstantAlpha, EnesBookAlpha

    if name == "qp":
        from ..blend_qp import BlendedQPController

        return BlendedQPController(robot, alpha=EnesBookAlpha())
    if name == "linear-stop":
        from ..baselines import CollisionMonitorBlend

        return CollisionMonitorBlend(robot, alpha=EnesBookAlpha())
    if name == "operator-cbf":
        from ..baselines import OperatorCBFFilter

        return OperatorCBFFilter(robot)
    from ..linear_blend import LinearBlendController

    if name == "linear":
        return LinearBlendController(robot, alpha=EnesBookAlpha())
    if name == "linear-angular":
        return LinearBlendController(robot, alpha=EnesBookAlpha(), variant="angular")
    if name == "manual":
        return LinearBlendController(robot, alpha=ConstantAlpha(0.0), on_operator_loss="brake")
    if name == "autonomy":
        return LinearBlendController(robot, alpha=ConstantAlpha(1.0))
    raise ConfigurationError("controller", name, f"choose one of {list(CONTROLLERS)}")


def _make_agent(robot: RobotModel, dt_s: float) -> Any:
    """The DWA agent, planning with the control period it is called at (``dt_s`` [s])."""
    from .autonomy import DWAAgent, DWAConfig

    return DWAAgent(robot, DWAConfig(dt=dt_s))


def _make_operator(
    params: Any,
    robot: RobotModel,
    route: Any,
    rng: np.random.Generator,
    disturbance: Disturbance | None = None,
    dt_s: float = 0.05,
) -> Any:
    """The simulated operator; it adapts to the latency of ``disturbance`` that it perceives.

    Perceived latency [s] = expected input latency + expected visual delay, each the
    latency a message of the order-keeping channel actually has: ``delay_s`` for a
    fixed delay; for a per-message range (or jitter) the expectation of
    ``max_j (X_{n-j} - j dt_s)`` - messages sent every ``dt_s`` that may not overtake -
    which exceeds the range's mean (0.5-1.5 s at 20 Hz: 1.26 s, not 1.0 s).
    """
    from .operators import SimulatedOperator

    def order_kept(lo: float, hi: float) -> float:
        # E[max_j (lo + U_{n-j} - j dt)], U ~ uniform(0, hi - lo): lo + int_0^w (1 - prod_j F(x + j dt)) dx
        w = hi - lo
        if w <= 1e-12 or dt_s <= 0.0:
            return lo + 0.5 * max(w, 0.0)
        xs = np.linspace(0.0, w, 201)
        cdf = np.ones_like(xs)
        for j in range(int(math.ceil(w / dt_s)) + 1):
            cdf *= np.clip((xs + j * dt_s) / w, 0.0, 1.0)
        return lo + float(np.sum(0.5 * (2.0 - cdf[1:] - cdf[:-1]) * np.diff(xs)))

    lat = 0.0
    if disturbance is not None:
        d = disturbance
        lo, hi = d.delay_range_s if d.delay_range_s is not None else (d.delay_s, d.delay_s)
        lat = order_kept(lo, hi + d.jitter_s)  # range plus jitter: approximated by one wider uniform range
        vlo, vhi = d.visual_delay_range_s if d.visual_delay_range_s is not None else (d.visual_delay_s,) * 2
        lat += order_kept(vlo, vhi)
    return SimulatedOperator(params, robot, route, rng, perceived_latency_s=lat)


# ---------------------------------------------------------------------- the episode
def run_episode(
    scenario: str | Scenario,
    controller: str,
    *,
    operator: Any = None,
    disturbance: Disturbance = Disturbance(),  # noqa: B008 - frozen, immutable default
    seed: int = 0,
    control_hz: float = 20.0,
    physics_hz: float = 100.0,
    record_series: bool = True,
    scanner: ScannerConfig | None = None,
    profile: dict[str, float] | None = None,
    observers: Sequence[Callable[[TickFrame], None]] = (),
) -> EpisodeRecord:
    """Simulate one episode.

    Args:
        scenario: Built-in name, JSON path, or a :class:`Scenario`.
        controller: One of :data:`CONTROLLERS`.
        operator: ``OperatorParams`` of the simulated operator (None: defaults).
        disturbance: Latency, visual delay and drift to inject.
        seed: Seed of every random stream (layout, people, noise, operator, latency).
        control_hz: Control rate [Hz].
        physics_hz: Physics rate [Hz]; must be an integer multiple of ``control_hz``.
        record_series: Keep the per-tick series (False: ``series`` and
            ``people_paths`` are empty, metrics are still computed).
        scanner: Laser scanner settings (default :class:`ScannerConfig`).
        profile: If a dict is given, wall time [s] per stage is accumulated into
            it (keys ``physics, scanner, dwa, operator, controller, other``) plus
            ``ticks``.
        observers: Callables given a :class:`~bsc_qp.sim.frame.TickFrame` after every
            control tick (e.g. a bag writer); they do not change the record.

    Returns:
        The :class:`EpisodeRecord`.

    Raises:
        ConfigurationError: Unknown controller, bad rates; ScenarioError for a bad scenario.
    """
    if controller not in CONTROLLERS:
        raise ConfigurationError("controller", controller, f"choose one of {list(CONTROLLERS)}")
    for rate_name, rate in (("control_hz", control_hz), ("physics_hz", physics_hz)):
        if not (isinstance(rate, (int, float)) and math.isfinite(rate) and rate > 0):
            raise ConfigurationError(rate_name, rate, "must be a finite rate > 0 [Hz]")
    substeps = physics_hz / control_hz
    if abs(substeps - round(substeps)) > 1e-9 or round(substeps) < 1:
        raise ConfigurationError("physics_hz", physics_hz, f"must be an integer multiple of control_hz={control_hz}")
    substeps = int(round(substeps))
    scen = load_scenario(scenario)
    robot = scen.robot_model()
    dt = 1.0 / control_hz
    n_ticks = int(math.ceil(scen.time_limit_s * control_hz - 1e-9))

    ss = np.random.SeedSequence(seed)
    rng_layout, rng_scan, rng_op, rng_lat, rng_vis = (np.random.default_rng(s) for s in ss.spawn(5))
    layout = build_layout(scen, rng_layout)
    world = World(layout, robot, scen.start)
    laser = LaserScanner(world, scanner)
    odometry = Odometry(make_drift(disturbance.drift_model, disturbance.drift_rad_per_s, scen.start))
    latency = LatencyChannel(disturbance.delay_s, disturbance.delay_range_s, disturbance.jitter_s, rng_lat)
    visual = VisualDelay(disturbance.visual_delay_s, disturbance.visual_delay_range_s, rng_vis)
    bias = YawRateBias(disturbance.yaw_bias_rad_per_s)
    if operator is None:
        operator = _operator_params_cls()()
    human = _make_operator(operator, robot, scen.route, rng_op, disturbance, dt)
    human.reset()
    use_agent = controller not in NO_AGENT
    agent = _make_agent(robot, dt) if use_agent else None
    if agent is not None:
        agent.reset()
    ctrl = make_controller(controller, robot)
    ctrl.reset()
    goal = (float(scen.goal[0]), float(scen.goal[1]))  # map coordinates, read as odometry by the robot
    route = tuple((float(x), float(y)) for x, y in scen.route)
    finish = scen.finish
    line = None if finish.line is None else (np.asarray(finish.line[0]), np.asarray(finish.line[1]))

    rows: dict[str, list[float]] = {k: [] for k in SERIES_NAMES}
    solve_times: list[float] = []
    active_rows: list[list[str]] = []
    status_rows: list[str] = []
    wall_t0 = time.perf_counter()
    people_rows: list[list[tuple[float, float]]] = [[] for _ in world.people]
    prof = {k: 0.0 for k in ("physics", "scanner", "dwa", "operator", "controller", "other")}
    clock = time.perf_counter
    min_clear = world.clearance()
    success = False
    t = 0.0
    end_t = 0.0
    prev_xy = (scen.start.x, scen.start.y)
    for k in range(n_ticks):
        t = k * dt
        t0 = clock()
        true_pose = world.robot_pose()
        ranges = laser.ranges(true_pose, rng_scan)
        scan = laser.points_from_ranges(ranges)
        t1 = clock()
        odom = odometry.read(true_pose, t)
        visual.push(t, (true_pose, scan))
        seen_pose, seen_scan = visual.view(t)
        t2 = clock()
        op_sent = bias.apply(human.command(t, seen_pose, seen_scan))
        latency.send(t, op_sent)
        got = latency.receive(t)
        t3 = clock()
        true_twist = world.robot_twist()
        if agent is not None:
            ag = agent.plan(odom, goal, scan, true_twist, route)
        else:
            ag = None
        t4 = clock()
        if got is None:
            op_cmd, op_age = None, 0.0
        else:
            op_cmd, op_age = got[0], max(0.0, t - got[1])
        res = ctrl.step(
            pose=odom,
            operator=None if controller == "autonomy" else op_cmd,
            autonomy=ag,
            goal=goal,
            obstacles=scan,
            dt=dt,
            operator_age_s=op_age,
        )
        cmd: Twist = res.command
        t5 = clock()
        if observers:
            frame = TickFrame(
                k=k, t=t, dt=dt, true_pose=true_pose, true_twist=true_twist, odom_pose=odom,
                scan_angles_rad=laser.angles_rad, scan_ranges_m=ranges, scan_max_range_m=laser.config.max_range_m,
                scan_points=scan, operator_sent=op_sent, operator_received=op_cmd, operator_age_s=op_age,
                agent=ag, result=res, people_xy=world.people_positions(), people_velocity=world.people_velocities(),
                people_radius_m=world.people_radius_m,
            )
            for observe in observers:
                observe(frame)
        world.set_command(cmd)
        clear_tick = world.advance(dt, substeps)
        t6 = clock()
        min_clear = min(min_clear, clear_tick)
        rows["t"].append(t)
        rows["x"].append(true_pose.x)
        rows["y"].append(true_pose.y)
        rows["theta"].append(true_pose.theta)
        rows["odom_x"].append(odom.x)
        rows["odom_y"].append(odom.y)
        rows["odom_theta"].append(odom.theta)
        rows["op_v"].append(_NAN if op_cmd is None else op_cmd.v)
        rows["op_w"].append(_NAN if op_cmd is None else op_cmd.w)
        rows["op_sent_v"].append(op_sent.v)
        rows["op_sent_w"].append(op_sent.w)
        rows["ag_v"].append(_NAN if ag is None else ag.v)
        rows["ag_w"].append(_NAN if ag is None else ag.w)
        rows["cmd_v"].append(cmd.v)
        rows["cmd_w"].append(cmd.w)
        rows["alpha"].append(float(res.alpha))
        rows["fallback"].append(1.0 if res.fallback else 0.0)
        active = tuple(res.active)
        rows["n_active"].append(float(len(active)))
        rows["obstacle_active"].append(1.0 if any(str(a).startswith("obstacle_") for a in active) else 0.0)
        solve_times.append(float(res.solve_time_s))
        rows["clearance_m"].append(clear_tick)
        if record_series:
            active_rows.append([str(a) for a in active])
            status_rows.append(str(res.status))
            for i, pb in enumerate(world.people_bodies):
                people_rows[i].append((pb.position.x, pb.position.y))
        # finish rule on the true pose after this tick's physics
        p = world.robot_body.position
        xy = (float(p.x), float(p.y))
        end_t = (k + 1) * dt
        if finish.kind == "line" and line is not None:
            done = segments_cross(np.asarray(prev_xy), np.asarray(xy), line[0], line[1])
        else:
            done = math.hypot(xy[0] - goal[0], xy[1] - goal[1]) <= scen.goal_radius_m
        prev_xy = xy
        t7 = clock()
        prof["scanner"] += t1 - t0
        prof["operator"] += t3 - t2
        prof["dwa"] += t4 - t3
        prof["controller"] += t5 - t4
        prof["physics"] += t6 - t5
        prof["other"] += (t2 - t1) + (t7 - t6)
        if done:
            success = True
            break

    series = {k: np.asarray(v, dtype=float) for k, v in rows.items()}
    events = [e.to_dict() for e in world.collision_events]
    metrics = compute_metrics(
        series, events, success=success, time_s=end_t, max_linear=robot.max_linear,
        max_angular=robot.max_angular, min_clearance_m=min_clear,
    )
    timing: dict[str, Any] = {"wall_s": time.perf_counter() - wall_t0}
    if record_series:
        timing["solve_time_s"] = np.asarray(solve_times, dtype=float)
    if profile is not None:
        for key, val in prof.items():
            profile[key] = profile.get(key, 0.0) + val
        profile["ticks"] = profile.get("ticks", 0.0) + len(series["t"])
        profile["sim_s"] = profile.get("sim_s", 0.0) + end_t
    if not record_series:
        series = {}
    return EpisodeRecord(
        scenario=scen.name,
        controller=controller,
        seed=int(seed),
        disturbance=disturbance,
        operator=operator,
        metrics=metrics,
        series=series,
        geometry=layout.geometry_dict(),
        people_paths=[np.asarray(r, dtype=float).reshape(-1, 2) for r in people_rows] if record_series else [],
        collision_events=events,
        active=active_rows,
        status=status_rows,
        timing=timing,
    )
