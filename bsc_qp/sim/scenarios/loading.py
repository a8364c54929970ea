"""Loading scenarios: built-in names and JSON files, parsed key by key (every key checked, at every level)."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from ...exceptions import ConfigurationError
from ...kinematics import DifferentialDrive
from ...types import Pose2D
from .model import (
    ROBOT_PRESETS,
    BoxObstacle,
    CircleObstacle,
    FinishRule,
    PeopleSpec,
    RandomObstaclesSpec,
    Scenario,
    ScenarioError,
    Wall,
)
from .reader import Reader
from .validation import check_scenario

__all__ = ["SCENARIO_DIR", "list_scenarios", "load_scenario", "parse_scenario", "MAX_TIME_LIMIT_S"]

#: Folder of the built-in scenarios (package data).
SCENARIO_DIR = Path(__file__).resolve().parent
#: Longest episode accepted [s] (an hour of simulated time: 72,000 ticks at 20 Hz).
MAX_TIME_LIMIT_S = 3600.0

_TOP_KEYS = ("name", "description", "robot", "start", "goal", "goal_radius_m", "finish", "time_limit_s", "route",
             "walls", "circles", "boxes", "people", "random_obstacles")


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
    except RecursionError:
        raise ScenarioError(str(path), "file", "not a scenario: JSON nested too deeply") from None
    except ValueError as exc:  # e.g. an integer literal beyond Python's digit limit
        raise ScenarioError(str(path), "file", f"not a scenario: {exc}") from None
    return parse_scenario(data, str(path))


def parse_scenario(data: Any, source: str) -> Scenario:
    """Parse and validate the JSON shape of a scenario; every key is checked, unknown keys are errors.

    Raises:
        ScenarioError: The first problem found, naming its key path (``walls[2].thickness_m``).
    """
    r = Reader(source)
    data = r.obj(data, "", _TOP_KEYS)
    name = r.get(data, "name", "")
    if not isinstance(name, str) or not name:
        raise r.err("name", f"expected a non-empty string, got {name!r}"[:120])
    preset, overrides, robot_model = _robot(r, r.obj(r.get(data, "robot", ""), "robot", ("preset", "overrides")))
    start_raw = r.get(data, "start", "")
    if not isinstance(start_raw, list) or len(start_raw) != 3:
        raise r.err("start", f"expected [x, y, heading], got {start_raw!r}"[:120])
    x, y = r.point(start_raw[:2], "start")
    theta = r.num(start_raw[2], "start[2]", max_abs=math.inf)
    if abs(theta) > 2.0 * math.pi:
        raise r.err("start[2]", f"heading must lie in [-2 pi, 2 pi] rad, got {theta!r}")
    time_limit = r.num(r.get(data, "time_limit_s", ""), "time_limit_s", positive=True, max_abs=math.inf,
                       maximum=MAX_TIME_LIMIT_S)
    random_raw = r.get(data, "random_obstacles", "", None)
    scenario = Scenario(
        name=name,
        robot_preset=preset,
        robot_overrides=overrides,
        start=Pose2D(x, y, theta),
        goal=r.point(r.get(data, "goal", ""), "goal"),
        goal_radius_m=r.num(r.get(data, "goal_radius_m", ""), "goal_radius_m", positive=True),
        time_limit_s=time_limit,
        route=r.points(r.get(data, "route", ""), "route", 1),
        finish=_finish(r, r.get(data, "finish", "", {"kind": "goal"})),
        walls=_walls(r, r.list_(r.get(data, "walls", "", []), "walls")),
        circles=tuple(_circle(r, c, f"circles[{i}]") for i, c in enumerate(r.list_(r.get(data, "circles", "", []),
                                                                                     "circles"))),
        boxes=tuple(_box(r, b, f"boxes[{i}]") for i, b in enumerate(r.list_(r.get(data, "boxes", "", []), "boxes"))),
        people=_people(r, r.get(data, "people", "", {})),
        random_obstacles=None if random_raw is None else _random(r, random_raw),
        description=r.text(r.get(data, "description", "", ""), "description"),
    )
    check_scenario(scenario, robot_model.radius, r)
    return scenario


def _robot(r: Reader, robot: dict[str, Any]) -> tuple[str, tuple[tuple[str, float], ...], DifferentialDrive]:
    preset = r.get(robot, "preset", "robot")
    if preset not in ROBOT_PRESETS:
        raise r.err("robot.preset", f"unknown robot preset {preset!r}; choose one of {list(ROBOT_PRESETS)}"[:200])
    overrides_raw = r.get(robot, "overrides", "robot", {})
    if not isinstance(overrides_raw, dict):
        raise r.err("robot.overrides", "expected an object of field: number")
    overrides = tuple(sorted((str(k), r.num(v, f"robot.overrides.{k}")) for k, v in overrides_raw.items()))
    try:
        model = getattr(DifferentialDrive, preset)(**dict(overrides))
    except TypeError as exc:
        raise r.err("robot.overrides", f"{exc}") from None
    except ConfigurationError as exc:
        raise r.err(f"robot.overrides.{exc.name}", str(exc)) from None
    return preset, overrides, model


def _finish(r: Reader, raw: Any) -> FinishRule:
    d = r.obj(raw, "finish", ("kind", "line"))
    kind = r.get(d, "kind", "finish")
    if kind not in ("goal", "line"):
        raise r.err("finish.kind", f"expected 'goal' or 'line', got {kind!r}"[:120])
    if kind == "goal":
        if "line" in d:
            raise r.err("finish.line", "only with kind 'line'")
        return FinishRule("goal", None)
    line = r.points(r.get(d, "line", "finish"), "finish.line", 2)
    if len(line) != 2:
        raise r.err("finish.line", "expected exactly two points")
    if math.dist(line[0], line[1]) <= 0.0:
        raise r.err("finish.line", "the two points must differ")
    return FinishRule("line", (line[0], line[1]))


def _walls(r: Reader, raw: list[Any]) -> tuple[Wall, ...]:
    walls: list[Wall] = []
    for i, w in enumerate(raw):
        path = f"walls[{i}]"
        if isinstance(w, dict) and "points" in w:
            d = r.obj(w, path, ("points", "thickness_m"))
        else:
            d = r.obj(w, path, ("a", "b", "thickness_m"))
        th = r.num(r.get(d, "thickness_m", path, 0.1), f"{path}.thickness_m", positive=True, maximum=10.0)
        if "points" in d:
            pts = r.points(d["points"], f"{path}.points", 2)
            walls.extend(Wall(a, b, th, f"{path}.points[{j}]-[{j + 1}]")
                         for j, (a, b) in enumerate(zip(pts[:-1], pts[1:], strict=True)))
        else:
            walls.append(Wall(r.point(r.get(d, "a", path), f"{path}.a"), r.point(r.get(d, "b", path), f"{path}.b"),
                              th, path))
    return tuple(walls)


def _circle(r: Reader, raw: Any, path: str) -> CircleObstacle:
    d = r.obj(raw, path, ("center", "radius_m", "label"))
    return CircleObstacle(r.point(r.get(d, "center", path), f"{path}.center"),
                          r.num(r.get(d, "radius_m", path), f"{path}.radius_m", positive=True),
                          r.text(r.get(d, "label", path, ""), f"{path}.label"))


def _box(r: Reader, raw: Any, path: str) -> BoxObstacle:
    d = r.obj(raw, path, ("center", "size_m", "angle_rad", "label"))
    size = r.point(r.get(d, "size_m", path), f"{path}.size_m")
    if size[0] <= 0 or size[1] <= 0:
        raise r.err(f"{path}.size_m", f"sizes must be > 0, got {list(size)}")
    return BoxObstacle(r.point(r.get(d, "center", path), f"{path}.center"), size,
                       r.num(r.get(d, "angle_rad", path, 0.0), f"{path}.angle_rad", max_abs=2.0 * math.pi),
                       r.text(r.get(d, "label", path, ""), f"{path}.label"))


def _people(r: Reader, raw: Any) -> PeopleSpec:
    d = r.obj(raw, "people", ("routes", "count", "speed_m_s", "radius_m"))
    routes = tuple(r.points(x, f"people.routes[{i}]", 2)
                   for i, x in enumerate(r.list_(r.get(d, "routes", "people", []), "people.routes")))
    people = PeopleSpec(
        routes=routes,
        count=r.range_(r.get(d, "count", "people", [len(routes), len(routes)]), "people.count", integer=True),
        speed_m_s=r.range_(r.get(d, "speed_m_s", "people", [1.0, 1.4]), "people.speed_m_s", positive=True),
        radius_m=r.num(r.get(d, "radius_m", "people", 0.25), "people.radius_m", positive=True, maximum=2.0),
    )
    if people.count[1] > len(routes):
        raise r.err("people.count", f"max {people.count[1]} people but only {len(routes)} routes given")
    return people


def _random(r: Reader, raw: Any) -> RandomObstaclesSpec:
    path = "random_obstacles"
    d = r.obj(raw, path, ("count", "region", "box_fraction", "barrel_radius_m", "box_size_m", "route_clearance_m"))
    x0, y0, x1, y1 = r.vec(r.get(d, "region", path), f"{path}.region", 4)
    if x0 >= x1 or y0 >= y1:
        raise r.err(f"{path}.region", "expected [x_min, y_min, x_max, y_max] with min < max")
    bf = r.num(r.get(d, "box_fraction", path, 0.5), f"{path}.box_fraction", nonneg=True)
    if bf > 1.0:
        raise r.err(f"{path}.box_fraction", f"must lie in [0, 1], got {bf}")
    return RandomObstaclesSpec(
        count=r.range_(r.get(d, "count", path), f"{path}.count", integer=True),
        region=(x0, y0, x1, y1),
        box_fraction=bf,
        barrel_radius_m=r.range_(r.get(d, "barrel_radius_m", path, [0.2, 0.3]), f"{path}.barrel_radius_m",
                                 positive=True),
        box_size_m=r.range_(r.get(d, "box_size_m", path, [0.4, 0.8]), f"{path}.box_size_m", positive=True),
        route_clearance_m=r.num(r.get(d, "route_clearance_m", path, 0.4), f"{path}.route_clearance_m", nonneg=True),
    )
