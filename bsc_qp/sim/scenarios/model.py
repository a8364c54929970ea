"""The scenario's data: frozen dataclasses in the map frame, and their JSON form (:meth:`Scenario.to_dict`)."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

from ...exceptions import ConfigurationError
from ...kinematics import DifferentialDrive
from ...types import Pose2D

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
    "ROBOT_PRESETS",
    "Point",
]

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
    """A straight wall segment (centre line ``a``-``b`` [m], ``thickness_m`` [m]).

    ``source`` says where it came from in the scenario file (``walls[2]``, or
    ``walls[0].points[1]-[2]`` for a segment of a polyline), for error messages.
    """

    a: Point
    b: Point
    thickness_m: float = 0.1
    source: str = field(default="", compare=False, metadata={"json": False})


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

    def to_dict(self) -> dict[str, Any]:
        """The JSON shape of this scenario (round-trips through :func:`~bsc_qp.sim.scenarios.parse_scenario`).

        The JSON shape is the dataclasses' own, field by field, except ``robot``
        (``{"preset", "overrides"}``) and the start pose (``[x, y, theta]``).
        """
        d = {k: v for k, v in _encode(self).items() if k not in ("robot_preset", "robot_overrides")}
        d["robot"] = {"preset": self.robot_preset, "overrides": dict(self.robot_overrides)}
        if d.get("random_obstacles") is None:
            d.pop("random_obstacles", None)
        if d["finish"].get("line") is None:
            d["finish"].pop("line")
        return d


def _encode(value: Any) -> Any:
    """JSON form of a scenario value: dataclass -> dict of its JSON fields, tuple -> list, Pose2D -> [x, y, theta]."""
    if isinstance(value, Pose2D):
        return [value.x, value.y, value.theta]
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _encode(getattr(value, f.name)) for f in dataclasses.fields(value)
                if f.metadata.get("json", True)}
    if isinstance(value, (tuple, list)):
        return [_encode(v) for v in value]
    return value
