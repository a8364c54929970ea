"""The seeded layout: a scenario with every random choice made (scattered obstacles, which people walk)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..geometry import polyline_distance
from .model import BoxObstacle, CircleObstacle, PersonRoute, Scenario, Wall
from .validation import static_clearance

__all__ = ["ScenarioLayout", "build_layout"]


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
            d_static, _ = static_clearance(c1, scenario.walls, (), ())
            if d_static.size and d_static.min() < bound + 0.05:
                continue
            placed.append((center, bound))
            made += 1
            if is_box:
                boxes.append(BoxObstacle((float(center[0]), float(center[1])), size, angle, "box"))
            else:
                circles.append(CircleObstacle((float(center[0]), float(center[1])), radius, "barrel"))
    return ScenarioLayout(scenario, scenario.walls, tuple(circles), tuple(boxes), tuple(people))
