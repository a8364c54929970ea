"""Plots of episodes: map, obstacles, people's paths, the robot's path coloured by alpha.

Matplotlib is imported inside the functions with the Agg backend, so importing
this module never needs a display.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["draw_geometry", "plot_episode", "plot_overlay"]


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def draw_geometry(ax: Any, geometry: dict) -> None:
    """Draw walls, obstacles, route, start, goal and finish line of ``EpisodeRecord.geometry`` on ``ax``."""
    from matplotlib.patches import Circle, Polygon

    for a, b, thickness in geometry.get("walls", []):
        ax.plot([a[0], b[0]], [a[1], b[1]], color="0.2", lw=max(1.0, 40.0 * thickness), solid_capstyle="round",
                zorder=2)
    for center, radius, label in geometry.get("circles", []):
        ax.add_patch(Circle(center, radius, color="tab:blue" if label == "bucket" else "0.45", zorder=2))
    for center, size, angle, _label in geometry.get("boxes", []):
        w, h = 0.5 * size[0], 0.5 * size[1]
        c, s = math.cos(angle), math.sin(angle)
        pts = [(center[0] + c * x - s * y, center[1] + s * x + c * y) for x, y in ((-w, -h), (w, -h), (w, h), (-w, h))]
        ax.add_patch(Polygon(pts, closed=True, color="tab:brown", zorder=2))
    route = np.asarray(geometry.get("route", []), dtype=float).reshape(-1, 2)
    start = geometry.get("start")
    if len(route) and start is not None:
        route = np.vstack(([start[:2]], route))
        ax.plot(route[:, 0], route[:, 1], ls="--", color="tab:green", lw=1.0, alpha=0.7, label="route", zorder=3)
    if start is not None:
        ax.plot(start[0], start[1], marker="o", color="tab:green", ms=8, zorder=5, label="start")
        ax.arrow(start[0], start[1], 0.4 * math.cos(start[2]), 0.4 * math.sin(start[2]), color="tab:green",
                 width=0.02, zorder=5)
    goal = geometry.get("goal")
    if goal is not None:
        ax.add_patch(Circle(goal, geometry.get("goal_radius_m", 0.3), fill=False, ec="tab:red", lw=1.5, zorder=4))
        ax.plot(goal[0], goal[1], marker="*", color="tab:red", ms=12, zorder=5, label="goal")
    line = geometry.get("finish_line")
    if line is not None:
        ax.plot([line[0][0], line[1][0]], [line[0][1], line[1][1]], color="tab:red", ls=":", lw=1.5, zorder=4,
                label="finish line")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m] (map)")
    ax.set_ylabel("y [m] (map)")


def _draw_record(ax: Any, record: Any, colour_by_alpha: bool, colour: str | None = None, label: str | None = None,
                 ) -> Any:
    from matplotlib.collections import LineCollection

    s = record.series
    x, y = np.asarray(s.get("x", []), float), np.asarray(s.get("y", []), float)
    mappable = None
    if len(x) > 1:
        if colour_by_alpha:
            seg = np.stack((np.column_stack((x[:-1], y[:-1])), np.column_stack((x[1:], y[1:]))), axis=1)
            lc = LineCollection(seg, cmap="viridis", norm=_norm(), lw=2.5, zorder=6)
            lc.set_array(np.asarray(s["alpha"], float)[:-1])
            mappable = ax.add_collection(lc)
            # footprint at the end
            from matplotlib.patches import Circle

            r = record.geometry.get("robot_radius_m", 0.2)
            ax.add_patch(Circle((x[-1], y[-1]), r, fill=False, ec="k", lw=1.0, zorder=7))
        else:
            ax.plot(x, y, color=colour, lw=2.0, zorder=6, label=label)
    for i, path in enumerate(record.people_paths):
        p = np.asarray(path, float).reshape(-1, 2)
        if len(p):
            ax.plot(p[:, 0], p[:, 1], color="tab:orange", lw=0.8, alpha=0.6, zorder=3,
                    label="people" if (i == 0 and colour_by_alpha) else None)
            ax.plot(p[-1, 0], p[-1, 1], marker="o", color="tab:orange", ms=6, zorder=3)
    ev = record.collision_events
    if ev:
        fault = [e for e in ev if e["robot_at_fault"]]
        other = [e for e in ev if not e["robot_at_fault"]]
        if fault:
            ax.scatter([e["x"] for e in fault], [e["y"] for e in fault], marker="x", s=80, color="red", zorder=8,
                       label="collision (robot at fault)")
        if other:
            ax.scatter([e["x"] for e in other], [e["y"] for e in other], marker="x", s=80, color="magenta",
                       zorder=8, label="collision (other)")
    return mappable


def _norm() -> Any:
    from matplotlib.colors import Normalize

    return Normalize(0.0, 1.0)


def plot_episode(record: Any, path: str | Path, title: str | None = None) -> Path:
    """Plot one episode to an image file.

    Draws the map, obstacles, people's paths, the robot's true path coloured
    by alpha (agent authority), collisions (red x: robot at fault), start, goal.

    Args:
        record: An :class:`~bsc_qp.sim.runner.EpisodeRecord`.
        path: Output file (``.png``, ``.pdf``, ...).
        title: Figure title (default: scenario, controller, disturbance, metrics).

    Returns:
        The written path.
    """
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 6), dpi=110)
    draw_geometry(ax, record.geometry)
    mappable = _draw_record(ax, record, colour_by_alpha=True)
    if mappable is not None:
        fig.colorbar(mappable, ax=ax, label="alpha (agent authority)")
    if title is None:
        d = record.disturbance
        m = record.metrics
        title = (f"{record.scenario} / {record.controller} / delay {d.delay_s:g} s, drift {d.drift_rad_per_s:g} rad/s"
                 f"\nsuccess={m['success']} time={m['time_s']:.1f} s dist={m['distance_m']:.2f} m "
                 f"collisions={m['collisions']} (at fault {m['robot_at_fault_collisions']})")
    ax.set_title(title, fontsize=9)
    ax.legend(loc="best", fontsize=7)
    ax.autoscale_view()
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out)
    plt.close(fig)
    return out


def plot_overlay(records: Sequence[Any], path: str | Path, labels: Sequence[str] | None = None,
                 title: str | None = None) -> Path:
    """Overlay the paths of several episodes of the same scenario (one colour each).

    Args:
        records: Episode records (the first one's geometry is drawn).
        path: Output file.
        labels: Legend labels (default: controller names).
        title: Figure title.

    Returns:
        The written path.
    """
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 6), dpi=110)
    if records:
        draw_geometry(ax, records[0].geometry)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, rec in enumerate(records):
        lab = labels[i] if labels is not None else rec.controller
        _draw_record(ax, rec, colour_by_alpha=False, colour=colours[(i + 3) % len(colours)], label=lab)
    ax.set_title(title or "paths", fontsize=9)
    handles, names = ax.get_legend_handles_labels()
    unique = dict(zip(names, handles, strict=True))  # one legend entry per label
    ax.legend(unique.values(), unique.keys(), loc="best", fontsize=7)
    ax.autoscale_view()
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out)
    plt.close(fig)
    return out
