"""Whether a parsed scenario can be driven: room for the robot at the start, the goal and along the route.

Checks, each raising :class:`ScenarioError` naming the file's key:

* the start and the goal leave room for the robot's footprint (static geometry);
* the route, from the start through every waypoint, keeps the footprint clear;
* the route begins near the start (within :data:`MAX_FIRST_WAYPOINT_M`: the
  simulated operator and the agent steer for the route from where they stand)
  and ends within ``goal_radius_m`` of the goal;
* no walking person's route comes within a body of the start (a collision at t = 0).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from ...types import Pose2D
from ..geometry import box_edges, points_segments_distance, polyline_distance, resample_polyline
from .model import BoxObstacle, CircleObstacle, Scenario, Wall

if TYPE_CHECKING:
    from .reader import Reader

__all__ = ["check_scenario", "static_clearance", "MAX_FIRST_WAYPOINT_M"]

#: Farthest the first route waypoint may lie from the start [m] (the built-in scenarios use 1.8-2.7 m).
MAX_FIRST_WAYPOINT_M = 3.0


def static_clearance(points: np.ndarray, walls: tuple[Wall, ...], circles: tuple[CircleObstacle, ...],
                     boxes: tuple[BoxObstacle, ...]) -> tuple[np.ndarray, list[str]]:
    """Per point: distance to each static item's surface (N, K) [m] and the K item names (the file's keys)."""
    cols: list[np.ndarray] = []
    names: list[str] = []
    if walls:
        a = np.array([w.a for w in walls])
        b = np.array([w.b for w in walls])
        half = np.array([0.5 * w.thickness_m for w in walls])
        cols.append(points_segments_distance(points, a, b) - half)
        names += [w.source or f"walls[{i}]" for i, w in enumerate(walls)]
    for i, c in enumerate(circles):
        cols.append((np.hypot(points[:, 0] - c.center[0], points[:, 1] - c.center[1]) - c.radius_m)[:, None])
        names.append(f"circles[{i}]" + (f" ({c.label})" if c.label else ""))
    for i, bx in enumerate(boxes):
        a, b = box_edges(bx.center, bx.size_m, bx.angle_rad)
        d = points_segments_distance(points, a, b).min(axis=1)
        loc = Pose2D(bx.center[0], bx.center[1], bx.angle_rad).to_local(points)  # points in the box's frame
        inside = (np.abs(loc[:, 0]) <= 0.5 * bx.size_m[0]) & (np.abs(loc[:, 1]) <= 0.5 * bx.size_m[1])
        cols.append(np.where(inside, -d, d)[:, None])
        names.append(f"boxes[{i}]" + (f" ({bx.label})" if bx.label else ""))
    if not cols:
        return np.full((len(points), 0), np.inf), names
    return np.hstack(cols), names


def check_scenario(s: Scenario, robot_radius: float, r: Reader) -> None:
    """Start, goal and route must leave room for the robot's footprint; see the module docstring."""
    start = np.array([[s.start.x, s.start.y]])
    for key, pt in (("start", start), ("goal", np.array([s.goal]))):
        d, names = static_clearance(pt, s.walls, s.circles, s.boxes)
        if d.size and d.min() < robot_radius:
            j = int(np.argmin(d[0]))
            where = "inside" if d[0, j] < 0 else "too close to"
            raise r.err(key, f"({pt[0, 0]:.2f}, {pt[0, 1]:.2f}) is {where} {names[j]} "
                             f"(clearance {d[0, j]:.3f} m < robot radius {robot_radius} m)")
    route = np.vstack((start, np.asarray(s.route, float)))
    dense = resample_polyline(route, 0.05)
    d, names = static_clearance(dense, s.walls, s.circles, s.boxes)
    if d.size:
        bad = d.min(axis=1) < robot_radius
        if np.any(bad):
            i = int(np.argmax(bad))
            j = int(np.argmin(d[i]))
            raise r.err("route", f"the route from the start passes {names[j]} at ({dense[i, 0]:.2f}, "
                                 f"{dense[i, 1]:.2f}) with clearance {d[i, j]:.3f} m < robot radius {robot_radius} m")
    first = math.hypot(s.route[0][0] - s.start.x, s.route[0][1] - s.start.y)
    if first > MAX_FIRST_WAYPOINT_M:
        raise r.err("route[0]", f"{s.route[0]} is {first:.2f} m from the start; the route must begin within "
                                f"{MAX_FIRST_WAYPOINT_M:g} m of it (the operator and the agent steer for the route "
                                "from where they stand)")
    if math.hypot(s.route[-1][0] - s.goal[0], s.route[-1][1] - s.goal[1]) > s.goal_radius_m:
        raise r.err("route", f"the last waypoint {s.route[-1]} must lie within goal_radius_m of the goal {s.goal}")
    body = robot_radius + s.people.radius_m
    for i, loop in enumerate(s.people.routes):
        closed = np.vstack((np.asarray(loop, float), np.asarray(loop[:1], float)))
        gap = float(polyline_distance(start, closed)[0])
        if gap < body:
            raise r.err(f"people.routes[{i}]", f"passes {gap:.2f} m from the start: a person there collides with "
                                               f"the robot at t = 0 (needs >= robot + person radius = {body:.2f} m)")
