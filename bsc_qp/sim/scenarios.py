"""Declarative scenarios: frozen dataclasses loaded from JSON.

A scenario is data: a robot preset, a start pose and a goal in the **map**
frame, a finish rule, a time limit, a route (the global plan the simulated
operator follows and the agent receives), static walls and obstacles, walking
people, and optional seeded randomisation (scattered obstacles, how many
people walk). :func:`build_layout` turns a scenario plus a
``numpy.random.Generator`` into the concrete, fully placed
:class:`ScenarioLayout` an episode runs in.

Built-in scenarios (``bsc_qp/sim/scenarios/*.json``):

* ``doorway`` - the paper's first study (TurtleBot 2): drive a short distance,
  turn left, go around a bucket, pass a doorway, finish past a marker.
* ``construction`` - the second study's construction area (Jackal): open
  ~15 x 10 m area, seeded scattered boxes/barrels, 2-4 walking people.
* ``lab`` - the second study's lab (Jackal): tight 1.5 m corridors, 1-3 people.

Add your own with :func:`load_scenario` on a JSON file of the same shape
(see ``doorway.json``); problems raise :class:`ScenarioError` naming the key.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import ConfigurationError
from ..kinematics import DifferentialDrive
from ..types import Pose2D
from .geometry import box_edges, points_segments_distance, polyline_distance, resample_polyline

__all__ = [
    "ScenarioError",
    "Wall",
    "CircleObstacle",
    "BoxObstacle",
    "FinishRule",
    "PeopleSpec",
    "PersonRoute",
    "RandomObstaclesSpec",
    "Scenario",
    "ScenarioLayout",
    "ROBOT_PRESETS",
    "SCENARIO_DIR",
    "list_scenarios",
    "load_scenario",
    "build_layout",
]

SCENARIO_DIR = Path(__file__).with_name("scenarios")
ROBOT_PRESETS = ("turtlebot2", "jackal")
Point = tuple[float, float]


class ScenarioError(ConfigurationError):
    """A scenario file or dict is malformed or geometrically impossible.

    Attributes:
        source: Where the scenario came from (file path or name).
        key: The offending key (dotted path, e.g. ``"walls[2].a"``).
        problem: What is wrong.
    """

    def __init__(self, source: str, key: str, problem: str) -> None:
        self.source = source
        self.key = key
        self.problem = problem
        self.name = key
        self.value = None
        Exception.__init__(self, f"scenario {source}: {key}: {problem}")


# --------------------------------------------------------------------------- data
@dataclass(frozen=True)
class Wall:
    """A straight wall segment (centre line ``a``-``b`` [m], ``thickness_m`` [m])."""

    a: Point
    b: Point
    thickness_m: float = 0.1


@dataclass(frozen=True)
class CircleObstacle:
    """A round obstacle (bucket, barrel, bin): centre [m], radius [m]."""

    center: Point
    radius_m: float
    label: str = ""


@dataclass(frozen=True)
class BoxObstacle:
    """A rectangular obstacle: centre [m], size (w, h) [m], rotation [rad]."""

    center: Point
    size_m: Point
    angle_rad: float = 0.0
    label: str = ""

    @property
    def bounding_radius_m(self) -> float:
        """Radius of the circumscribed circle [m]."""
        return 0.5 * math.hypot(*self.size_m)


@dataclass(frozen=True)
class FinishRule:
    """When an episode counts as finished (success).

    Attributes:
        kind: ``"goal"`` (robot centre within the goal radius) or ``"line"``
            (robot centre crosses the marker segment ``line``).
        line: Marker segment [m] (map frame) for ``kind="line"``.
    """

    kind: str = "goal"
    line: tuple[Point, Point] | None = None


@dataclass(frozen=True)
class PeopleSpec:
    """Walking people: each walks a closed waypoint loop.

    Attributes:
        routes: Candidate waypoint loops [m] (map frame); a loop of two points
            paces back and forth.
        count: (min, max) number of people; the seed picks the number and which
            routes are used (distinct routes).
        speed_m_s: (min, max) walking speed [m/s], uniform per person
            (1.0-1.4 m/s is a typical indoor walking speed).
        radius_m: Body radius [m] (shoulder half-width ~0.25 m).
    """

    routes: tuple[tuple[Point, ...], ...] = ()
    count: tuple[int, int] = (0, 0)
    speed_m_s: tuple[float, float] = (1.0, 1.4)
    radius_m: float = 0.25


@dataclass(frozen=True)
class RandomObstaclesSpec:
    """Seeded scattered obstacles (re-placed every seed, like the paper's moved obstacles).

    Attributes:
        count: (min, max) number of obstacles.
        region: (x_min, y_min, x_max, y_max) [m] where centres are sampled.
        box_fraction: Probability that an obstacle is a box (else a barrel).
        barrel_radius_m: (min, max) barrel radius [m].
        box_size_m: (min, max) box side [m].
        route_clearance_m: Extra free space [m] kept between an obstacle's
            bounding circle and the robot's footprint on the route (and around
            start, goal and people's routes), so the route stays passable.
    """

    count: tuple[int, int] = (0, 0)
    region: tuple[float, float, float, float] = (0.0, 0.0, 1.0, 1.0)
    box_fraction: float = 0.5
    barrel_radius_m: tuple[float, float] = (0.2, 0.3)
    box_size_m: tuple[float, float] = (0.4, 0.8)
    route_clearance_m: float = 0.4


@dataclass(frozen=True)
class PersonRoute:
    """One placed walking person: loop waypoints [m], speed [m/s], radius [m], start offset along the loop [m]."""

    waypoints: tuple[Point, ...]
    speed_m_s: float
    radius_m: float
    phase_m: float = 0.0


@dataclass(frozen=True)
class Scenario:
    """A declarative scenario (map frame throughout).

    Attributes:
        name: Scenario name.
        robot_preset: ``"turtlebot2"`` or ``"jackal"``.
        robot_overrides: Keyword overrides for the preset (e.g. ``max_linear``).
        start: Start pose.
        goal: Goal position [m].
        goal_radius_m: Goal tolerance [m].
        finish: Finish rule.
        time_limit_s: Episode time limit [s].
        route: Global-plan waypoints [m], from near the start to the goal.
        walls, circles, boxes: Static geometry.
        people: Walking-people spec.
        random_obstacles: Seeded scattered obstacles (or None).
        description: Free text.
    """

    name: str
    robot_preset: str
    start: Pose2D
    goal: Point
    goal_radius_m: float
    time_limit_s: float
    route: tuple[Point, ...]
    finish: FinishRule = field(default_factory=FinishRule)
    robot_overrides: tuple[tuple[str, float], ...] = ()
    walls: tuple[Wall, ...] = ()
    circles: tuple[CircleObstacle, ...] = ()
    boxes: tuple[BoxObstacle, ...] = ()
    people: PeopleSpec = field(default_factory=PeopleSpec)
    random_obstacles: RandomObstaclesSpec | None = None
    description: str = ""

    def robot_model(self) -> DifferentialDrive:
        """The robot model of this scenario (preset plus overrides)."""
        return getattr(DifferentialDrive, self.robot_preset)(**dict(self.robot_overrides))

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str = "<dict>") -> Scenario:
        """Parse and validate a scenario dict (the JSON shape). Raises :class:`ScenarioError`."""
        return _parse(data, source)

    def to_dict(self) -> dict[str, Any]:
        """The JSON shape of this scenario (round-trips through :meth:`from_dict`)."""
        d: dict[str, Any] = {
            "name": self.name,
            "description": self.description,
            "robot": {"preset": self.robot_preset, "overrides": dict(self.robot_overrides)},
            "start": [self.start.x, self.start.y, self.start.theta],
            "goal": list(self.goal),
            "goal_radius_m": self.goal_radius_m,
            "finish": {"kind": self.finish.kind},
            "time_limit_s": self.time_limit_s,
            "route": [list(p) for p in self.route],
            "walls": [{"a": list(w.a), "b": list(w.b), "thickness_m": w.thickness_m} for w in self.walls],
            "circles": [{"center": list(c.center), "radius_m": c.radius_m, "label": c.label} for c in self.circles],
            "boxes": [
                {"center": list(b.center), "size_m": list(b.size_m), "angle_rad": b.angle_rad, "label": b.label}
                for b in self.boxes
            ],
            "people": {
                "routes": [[list(p) for p in r] for r in self.people.routes],
                "count": list(self.people.count),
                "speed_m_s": list(self.people.speed_m_s),
                "radius_m": self.people.radius_m,
            },
        }
        if self.finish.line is not None:
            d["finish"]["line"] = [list(p) for p in self.finish.line]
        if self.random_obstacles is not None:
            r = self.random_obstacles
            d["random_obstacles"] = {
                "count": list(r.count),
                "region": list(r.region),
                "box_fraction": r.box_fraction,
                "barrel_radius_m": list(r.barrel_radius_m),
                "box_size_m": list(r.box_size_m),
                "route_clearance_m": r.route_clearance_m,
            }
        return d


@dataclass(frozen=True)
class ScenarioLayout:
    """A scenario with every seeded choice made: the geometry an episode runs in."""

    scenario: Scenario
    walls: tuple[Wall, ...]
    circles: tuple[CircleObstacle, ...]
    boxes: tuple[BoxObstacle, ...]
    people: tuple[PersonRoute, ...]

    def geometry_dict(self) -> dict[str, Any]:
        """Static geometry as a JSON-able dict (what plots draw)."""
        s = self.scenario
        return {
            "walls": [[list(w.a), list(w.b), w.thickness_m] for w in self.walls],
            "circles": [[list(c.center), c.radius_m, c.label] for c in self.circles],
            "boxes": [[list(b.center), list(b.size_m), b.angle_rad, b.label] for b in self.boxes],
            "start": [s.start.x, s.start.y, s.start.theta],
            "goal": list(s.goal),
            "goal_radius_m": s.goal_radius_m,
            "finish_line": None if s.finish.line is None else [list(p) for p in s.finish.line],
            "route": [list(p) for p in s.route],
            "robot_radius_m": s.robot_model().radius,
        }


# --------------------------------------------------------------------------- loading
def list_scenarios() -> list[str]:
    """Names of the built-in scenarios."""
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.json"))


def load_scenario(path_or_name: str | Path | Scenario) -> Scenario:
    """Load a built-in scenario by name, or a scenario JSON file by path.

    Args:
        path_or_name: A built-in name (see :func:`list_scenarios`), a path to a
            ``.json`` file, or a :class:`Scenario` (returned unchanged).

    Raises:
        ScenarioError: Unknown name, unreadable file, bad JSON, or an invalid scenario.
    """
    if isinstance(path_or_name, Scenario):
        return path_or_name
    text = str(path_or_name)
    builtin = SCENARIO_DIR / f"{text}.json"
    path = builtin if (builtin.is_file() and "/" not in text and not text.endswith(".json")) else Path(text)
    if not path.is_file():
        raise ScenarioError(text, "name", f"no such built-in scenario or file; built-in: {list_scenarios()}")
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(str(path), "file", f"cannot read: {exc}") from exc
    except json.JSONDecodeError as exc:
        raise ScenarioError(str(path), "file", f"not valid JSON: {exc}") from exc
    return _parse(data, str(path))


# --------------------------------------------------------------------------- parsing helpers
class _P:
    """Typed accessors that raise ScenarioError with the key path."""

    def __init__(self, source: str) -> None:
        self.source = source

    def err(self, key: str, problem: str) -> ScenarioError:
        return ScenarioError(self.source, key, problem)

    def get(self, d: Any, key: str, path: str, default: Any = ...) -> Any:
        if not isinstance(d, dict):
            raise self.err(path or "<root>", f"expected an object, got {type(d).__name__}")
        if key not in d:
            if default is ...:
                raise self.err(_join(path, key), "missing required key")
            return default
        return d[key]

    def num(self, v: Any, path: str, positive: bool = False, nonneg: bool = False) -> float:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise self.err(path, f"expected a finite number, got {v!r}")
        if positive and v <= 0:
            raise self.err(path, f"must be > 0, got {v!r}")
        if nonneg and v < 0:
            raise self.err(path, f"must be >= 0, got {v!r}")
        return float(v)

    def integer(self, v: Any, path: str) -> int:
        if isinstance(v, bool) or not isinstance(v, int) or v < 0:
            raise self.err(path, f"expected a non-negative integer, got {v!r}")
        return int(v)

    def vec(self, v: Any, path: str, n: int = 2) -> tuple[float, ...]:
        if not isinstance(v, (list, tuple)) or len(v) != n:
            raise self.err(path, f"expected a list of {n} numbers, got {v!r}")
        return tuple(self.num(x, f"{path}[{i}]") for i, x in enumerate(v))

    def points(self, v: Any, path: str, min_len: int = 1) -> tuple[Point, ...]:
        if not isinstance(v, (list, tuple)) or len(v) < min_len:
            raise self.err(path, f"expected a list of at least {min_len} [x, y] points, got {v!r}")
        return tuple(self.vec(p, f"{path}[{i}]") for i, p in enumerate(v))  # type: ignore[misc]

    def range_(self, v: Any, path: str, integer: bool = False, nonneg: bool = True) -> tuple[Any, Any]:
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            v = [v, v]
        if not isinstance(v, (list, tuple)) or len(v) != 2:
            raise self.err(path, f"expected [min, max], got {v!r}")
        conv = self.integer if integer else (lambda x, p: self.num(x, p, nonneg=nonneg))
        lo, hi = conv(v[0], f"{path}[0]"), conv(v[1], f"{path}[1]")
        if lo > hi:
            raise self.err(path, f"min {lo} > max {hi}")
        return lo, hi

    def list_(self, v: Any, path: str) -> list[Any]:
        if not isinstance(v, list):
            raise self.err(path, f"expected a list, got {type(v).__name__}")
        return v


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


_TOP_KEYS = {
    "name", "description", "robot", "start", "goal", "goal_radius_m", "finish", "time_limit_s", "route",
    "walls", "circles", "boxes", "people", "random_obstacles",
}


def _parse(data: Any, source: str) -> Scenario:
    p = _P(source)
    if not isinstance(data, dict):
        raise p.err("<root>", f"expected a JSON object, got {type(data).__name__}")
    unknown = sorted(set(data) - _TOP_KEYS)
    if unknown:
        raise p.err(unknown[0], f"unknown key; allowed keys: {sorted(_TOP_KEYS)}")
    name = p.get(data, "name", "")
    if not isinstance(name, str) or not name:
        raise p.err("name", f"expected a non-empty string, got {name!r}")
    robot = p.get(data, "robot", "")
    preset = p.get(robot, "preset", "robot")
    if preset not in ROBOT_PRESETS:
        raise p.err("robot.preset", f"unknown robot preset {preset!r}; choose one of {list(ROBOT_PRESETS)}")
    overrides_raw = p.get(robot, "overrides", "robot", {})
    if not isinstance(overrides_raw, dict):
        raise p.err("robot.overrides", "expected an object of field: number")
    overrides = tuple(sorted((str(k), p.num(v, f"robot.overrides.{k}")) for k, v in overrides_raw.items()))
    try:
        robot_model = getattr(DifferentialDrive, preset)(**dict(overrides))
    except (TypeError, ConfigurationError) as exc:
        raise p.err("robot.overrides", str(exc)) from exc
    start = Pose2D(*p.vec(p.get(data, "start", ""), "start", 3))
    goal = p.vec(p.get(data, "goal", ""), "goal")
    goal_radius = p.num(p.get(data, "goal_radius_m", ""), "goal_radius_m", positive=True)
    time_limit = p.num(p.get(data, "time_limit_s", ""), "time_limit_s", positive=True)
    route = p.points(p.get(data, "route", ""), "route", 1)
    finish_raw = p.get(data, "finish", "", {"kind": "goal"})
    kind = p.get(finish_raw, "kind", "finish")
    if kind not in ("goal", "line"):
        raise p.err("finish.kind", f"expected 'goal' or 'line', got {kind!r}")
    line = None
    if kind == "line":
        line = p.points(p.get(finish_raw, "line", "finish"), "finish.line", 2)
        if len(line) != 2:
            raise p.err("finish.line", "expected exactly two points")
    walls: list[Wall] = []
    for i, w in enumerate(p.list_(p.get(data, "walls", "", []), "walls")):
        path = f"walls[{i}]"
        th = p.num(p.get(w, "thickness_m", path, 0.1), f"{path}.thickness_m", positive=True)
        if isinstance(w, dict) and "points" in w:
            pts = p.points(w["points"], f"{path}.points", 2)
            walls.extend(Wall(a, b, th) for a, b in zip(pts[:-1], pts[1:], strict=True))
        else:
            walls.append(Wall(p.vec(p.get(w, "a", path), f"{path}.a"), p.vec(p.get(w, "b", path), f"{path}.b"), th))
    circles = tuple(
        CircleObstacle(
            p.vec(p.get(c, "center", f"circles[{i}]"), f"circles[{i}].center"),
            p.num(p.get(c, "radius_m", f"circles[{i}]"), f"circles[{i}].radius_m", positive=True),
            str(p.get(c, "label", f"circles[{i}]", "")),
        )
        for i, c in enumerate(p.list_(p.get(data, "circles", "", []), "circles"))
    )
    boxes = tuple(
        BoxObstacle(
            p.vec(p.get(b, "center", f"boxes[{i}]"), f"boxes[{i}].center"),
            _positive_pair(p, p.get(b, "size_m", f"boxes[{i}]"), f"boxes[{i}].size_m"),
            p.num(p.get(b, "angle_rad", f"boxes[{i}]", 0.0), f"boxes[{i}].angle_rad"),
            str(p.get(b, "label", f"boxes[{i}]", "")),
        )
        for i, b in enumerate(p.list_(p.get(data, "boxes", "", []), "boxes"))
    )
    people_raw = p.get(data, "people", "", {})
    routes = tuple(
        p.points(r, f"people.routes[{i}]", 2) for i, r in enumerate(p.list_(p.get(people_raw, "routes", "people", []),
                                                                           "people.routes"))
    )
    people = PeopleSpec(
        routes=routes,
        count=p.range_(p.get(people_raw, "count", "people", [len(routes), len(routes)]), "people.count", integer=True),
        speed_m_s=p.range_(p.get(people_raw, "speed_m_s", "people", [1.0, 1.4]), "people.speed_m_s"),
        radius_m=p.num(p.get(people_raw, "radius_m", "people", 0.25), "people.radius_m", positive=True),
    )
    if people.count[1] > len(routes):
        raise p.err("people.count", f"max {people.count[1]} people but only {len(routes)} routes given")
    rnd = None
    if "random_obstacles" in data and data["random_obstacles"] is not None:
        r = data["random_obstacles"]
        region = p.vec(p.get(r, "region", "random_obstacles"), "random_obstacles.region", 4)
        if region[0] >= region[2] or region[1] >= region[3]:
            raise p.err("random_obstacles.region", "expected [x_min, y_min, x_max, y_max] with min < max")
        bf = p.num(p.get(r, "box_fraction", "random_obstacles", 0.5), "random_obstacles.box_fraction", nonneg=True)
        if bf > 1.0:
            raise p.err("random_obstacles.box_fraction", f"must lie in [0, 1], got {bf}")
        rnd = RandomObstaclesSpec(
            count=p.range_(p.get(r, "count", "random_obstacles"), "random_obstacles.count", integer=True),
            region=region,  # type: ignore[arg-type]
            box_fraction=bf,
            barrel_radius_m=p.range_(p.get(r, "barrel_radius_m", "random_obstacles", [0.2, 0.3]),
                                     "random_obstacles.barrel_radius_m"),
            box_size_m=p.range_(p.get(r, "box_size_m", "random_obstacles", [0.4, 0.8]), "random_obstacles.box_size_m"),
            route_clearance_m=p.num(p.get(r, "route_clearance_m", "random_obstacles", 0.4),
                                    "random_obstacles.route_clearance_m", nonneg=True),
        )
    description = p.get(data, "description", "", "")
    scenario = Scenario(
        name=name, robot_preset=preset, robot_overrides=overrides, start=start, goal=goal,  # type: ignore[arg-type]
        goal_radius_m=goal_radius, time_limit_s=time_limit, route=route, finish=FinishRule(kind, line),  # type: ignore[arg-type]
        walls=tuple(walls), circles=circles, boxes=boxes, people=people, random_obstacles=rnd,
        description=str(description),
    )
    _check_geometry(scenario, robot_model.radius, p)
    return scenario


def _positive_pair(p: _P, v: Any, path: str) -> Point:
    a, b = p.vec(v, path)
    if a <= 0 or b <= 0:
        raise p.err(path, f"sizes must be > 0, got {v!r}")
    return (a, b)


def _static_clearance(points: np.ndarray, walls: tuple[Wall, ...], circles: tuple[CircleObstacle, ...],
                      boxes: tuple[BoxObstacle, ...]) -> tuple[np.ndarray, list[str]]:
    """Per point: distance to each static item's surface (N, K) and the K item names."""
    cols: list[np.ndarray] = []
    names: list[str] = []
    if walls:
        a = np.array([w.a for w in walls])
        b = np.array([w.b for w in walls])
        half = np.array([0.5 * w.thickness_m for w in walls])
        cols.append(points_segments_distance(points, a, b) - half)
        names += [f"walls[{i}]" for i in range(len(walls))]
    for i, c in enumerate(circles):
        cols.append((np.hypot(points[:, 0] - c.center[0], points[:, 1] - c.center[1]) - c.radius_m)[:, None])
        names.append(f"circles[{i}]" + (f" ({c.label})" if c.label else ""))
    for i, bx in enumerate(boxes):
        a, b = box_edges(bx.center, bx.size_m, bx.angle_rad)
        d = points_segments_distance(points, a, b).min(axis=1)
        loc = (points - np.asarray(bx.center)) @ np.array(
            [[math.cos(bx.angle_rad), -math.sin(bx.angle_rad)], [math.sin(bx.angle_rad), math.cos(bx.angle_rad)]]
        )
        inside = (np.abs(loc[:, 0]) <= 0.5 * bx.size_m[0]) & (np.abs(loc[:, 1]) <= 0.5 * bx.size_m[1])
        cols.append(np.where(inside, -d, d)[:, None])
        names.append(f"boxes[{i}]" + (f" ({bx.label})" if bx.label else ""))
    if not cols:
        return np.full((len(points), 0), np.inf), names
    return np.hstack(cols), names


def _check_geometry(s: Scenario, robot_radius: float, p: _P) -> None:
    """Start, goal and route must leave room for the robot's footprint."""
    checks = [("start", np.array([[s.start.x, s.start.y]])), ("goal", np.array([s.goal]))]
    for key, pt in checks:
        d, names = _static_clearance(pt, s.walls, s.circles, s.boxes)
        if d.size and d.min() < robot_radius:
            j = int(np.argmin(d[0]))
            where = "inside" if d[0, j] < 0 else "too close to"
            raise p.err(key, f"({pt[0, 0]:.2f}, {pt[0, 1]:.2f}) is {where} {names[j]} "
                             f"(clearance {d[0, j]:.3f} m < robot radius {robot_radius} m)")
    route = np.vstack((np.array([[s.start.x, s.start.y]]), np.asarray(s.route, float)))
    dense = resample_polyline(route, 0.05)
    d, names = _static_clearance(dense, s.walls, s.circles, s.boxes)
    if d.size:
        bad = d.min(axis=1) < robot_radius
        if np.any(bad):
            i = int(np.argmax(bad))
            j = int(np.argmin(d[i]))
            raise p.err("route", f"the route from the start passes {names[j]} at ({dense[i, 0]:.2f}, "
                                 f"{dense[i, 1]:.2f}) with clearance {d[i, j]:.3f} m < robot radius {robot_radius} m")
    if math.hypot(s.route[-1][0] - s.goal[0], s.route[-1][1] - s.goal[1]) > s.goal_radius_m:
        raise p.err("route", f"the last waypoint {s.route[-1]} must lie within goal_radius_m of the goal {s.goal}")


# --------------------------------------------------------------------------- seeded layout
def build_layout(scenario: Scenario, rng: np.random.Generator) -> ScenarioLayout:
    """Make every seeded choice of a scenario.

    Scattered obstacles are rejection-sampled: a candidate is rejected when its
    bounding circle comes within ``robot radius + route_clearance_m`` of the
    route (start included), the goal or a person's route, or overlaps a wall,
    a fixed obstacle or an earlier sample (with a robot diameter to spare, so
    gaps are either passable or closed). People: the seed picks how many
    (``people.count``), which routes (distinct), speeds and start offsets.

    Args:
        scenario: The scenario.
        rng: Random generator (the episode's seed stream for layout).

    Returns:
        The placed layout.
    """
    robot_r = scenario.robot_model().radius
    spec = scenario.people
    n_people = int(rng.integers(spec.count[0], spec.count[1] + 1)) if spec.count[1] > 0 else 0
    chosen = sorted(rng.choice(len(spec.routes), size=n_people, replace=False).tolist()) if n_people else []
    people: list[PersonRoute] = []
    for k in chosen:
        wps = spec.routes[k]
        loop = np.vstack((np.asarray(wps, float), np.asarray(wps[:1], float)))
        length = float(np.sum(np.hypot(*np.diff(loop, axis=0).T)))
        speed = float(rng.uniform(*spec.speed_m_s))
        people.append(PersonRoute(wps, speed, spec.radius_m, float(rng.uniform(0.0, length))))
    circles = list(scenario.circles)
    boxes = list(scenario.boxes)
    r = scenario.random_obstacles
    if r is not None and r.count[1] > 0:
        n_obs = int(rng.integers(r.count[0], r.count[1] + 1))
        keep_out = [np.vstack((np.array([[scenario.start.x, scenario.start.y]]), np.asarray(scenario.route, float)))]
        keep_out_people = [np.vstack((np.asarray(p.waypoints), np.asarray(p.waypoints[:1]))) for p in people]
        placed: list[tuple[np.ndarray, float]] = [(np.asarray(c.center), c.radius_m) for c in circles]
        placed += [(np.asarray(b.center), b.bounding_radius_m) for b in boxes]
        attempts = 0
        made = 0
        while made < n_obs and attempts < 200 * max(1, n_obs):
            attempts += 1
            is_box = bool(rng.random() < r.box_fraction)
            center = np.array([rng.uniform(r.region[0], r.region[2]), rng.uniform(r.region[1], r.region[3])])
            if is_box:
                size = (float(rng.uniform(*r.box_size_m)), float(rng.uniform(*r.box_size_m)))
                angle = float(rng.uniform(-math.pi / 2, math.pi / 2))
                bound = 0.5 * math.hypot(*size)
            else:
                radius = float(rng.uniform(*r.barrel_radius_m))
                bound = radius
            c1 = center[None, :]
            if polyline_distance(c1, keep_out[0])[0] < bound + robot_r + r.route_clearance_m:
                continue
            if math.hypot(center[0] - scenario.goal[0], center[1] - scenario.goal[1]) < (
                bound + robot_r + r.route_clearance_m + scenario.goal_radius_m
            ):
                continue
            if any(polyline_distance(c1, lp)[0] < bound + spec.radius_m + 0.15 for lp in keep_out_people):
                continue
            if any(math.hypot(*(center - c)) < bound + rad + 2.0 * robot_r for c, rad in placed):
                continue
            d_static, _ = _static_clearance(c1, scenario.walls, (), ())
            if d_static.size and d_static.min() < bound + 0.05:
                continue
            placed.append((center, bound))
            made += 1
            if is_box:
                boxes.append(BoxObstacle((float(center[0]), float(center[1])), size, angle, "box"))
            else:
                circles.append(CircleObstacle((float(center[0]), float(center[1])), radius, "barrel"))
    return ScenarioLayout(scenario, scenario.walls, tuple(circles), tuple(boxes), tuple(people))
