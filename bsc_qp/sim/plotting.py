"""Plots of episodes: a labelled map with the path and time marks, and a timeline of what the controller did.

* :func:`plot_episode` - one episode: the map (every object labelled, the path
  coloured by alpha with time marks, people's paths, collisions, the goal ring
  and the final footprint; the legend below the map, off it) beside a
  timeline: alpha, v and w of operator / agent / command, clearance, active
  constraints and fallbacks against time.
* :func:`plot_overlay` - several episodes of one scenario: every path visible
  (own colour, dash pattern and width; no red, which is the goal's colour).
* :func:`draw_geometry` - the map alone, for other figures (study grids, replays).

Matplotlib is imported inside the functions with the Agg backend, so importing
this module never needs a display.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .geometry import box_corners

__all__ = ["draw_geometry", "plot_episode", "plot_overlay", "episode_figure", "overlay_figure", "plot_format",
           "describe_disturbance", "PLOT_FORMATS", "time_step_s"]

#: Image formats the plots write (by file suffix; no suffix = PNG).
PLOT_FORMATS = ("png", "pdf", "svg", "jpg", "jpeg", "webp")
#: Colours of the three commands in every figure (operator, agent, command sent to the robot).
COMMAND_COLOURS = {"operator": "tab:green", "agent": "tab:purple", "command": "black"}
#: Colours and dash patterns of the paths of an overlay (never red: red marks the goal).
OVERLAY_STYLES = (("tab:blue", "-", 3.2), ("tab:orange", "--", 2.4), ("tab:purple", "-.", 2.0),
                  ("tab:olive", ":", 2.6), ("tab:cyan", "-", 1.4), ("tab:brown", "--", 1.4))
_OBJECT_COLOURS = {"bucket": "0.3", "marker bin": "tab:cyan", "barrel": "0.45"}


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_format(path: str | Path) -> str:
    """The image format for ``path`` (its suffix; PNG without one).

    Raises:
        ValueError: A suffix the plots cannot write (names the path and the formats).
    """
    suffix = Path(path).suffix.lower().lstrip(".")
    if not suffix:
        return "png"
    if suffix not in PLOT_FORMATS:
        raise ValueError(f"{path}: cannot write a .{suffix} image; use one of {', '.join(PLOT_FORMATS)}")
    return suffix


def _save(fig: Any, path: str | Path) -> Path:
    out = Path(path)
    fig.savefig(out, format=plot_format(out), bbox_inches="tight", pad_inches=0.08)
    return out


def time_step_s(duration_s: float) -> float:
    """Spacing of the time marks on a path [s]: 1, 2, 5, 10, 20, 30 or 60 s, at most ~12 marks."""
    for step in (1.0, 2.0, 5.0, 10.0, 20.0, 30.0, 60.0):
        if duration_s / step <= 12:
            return step
    return 120.0


def draw_geometry(ax: Any, geometry: dict, labels: bool = True, label_size: float = 6.5) -> None:
    """Draw walls, obstacles, route, start, goal and finish line of ``EpisodeRecord.geometry`` on ``ax``.

    With ``labels`` every object is named on the map (bucket, marker bin, barrels,
    boxes; font size ``label_size`` [pt]) and the legend gets the route, start, goal ring and finish line.
    """
    from matplotlib.patches import Circle, Polygon

    for a, b, thickness in geometry.get("walls", []):
        ax.plot([a[0], b[0]], [a[1], b[1]], color="0.2", lw=max(1.0, 40.0 * thickness), solid_capstyle="round",
                zorder=2)
    text_kw = {"fontsize": label_size, "ha": "center", "va": "bottom", "zorder": 9, "color": "0.15"}
    for center, radius, label in geometry.get("circles", []):
        ax.add_patch(Circle(center, radius, color=_OBJECT_COLOURS.get(label, "0.45"), zorder=2))
        if labels and label:
            ax.text(center[0], center[1] + radius + 0.04, label, **text_kw)
    for center, size, angle, label in geometry.get("boxes", []):
        ax.add_patch(Polygon(box_corners(center, size, angle), closed=True, color="tab:brown", zorder=2))
        if labels and label:
            ax.text(center[0], center[1] + 0.5 * math.hypot(*size) + 0.04, label, **text_kw)
    route = np.asarray(geometry.get("route", []), dtype=float).reshape(-1, 2)
    start = geometry.get("start")
    if len(route) and start is not None:
        route = np.vstack(([start[:2]], route))
        ax.plot(route[:, 0], route[:, 1], ls="--", color="tab:green", lw=1.0, alpha=0.7, zorder=3,
                label="route (operator's plan)" if labels else None)
    if start is not None:
        ax.plot(start[0], start[1], marker="o", color="tab:green", ms=7, ls="", zorder=5,
                label="start" if labels else None)
        ax.arrow(start[0], start[1], 0.4 * math.cos(start[2]), 0.4 * math.sin(start[2]), color="tab:green",
                 width=0.02, zorder=5)
    goal = geometry.get("goal")
    if goal is not None:
        ax.add_patch(Circle(goal, geometry.get("goal_radius_m", 0.3), fill=False, ec="tab:red", lw=1.5, zorder=4,
                            label="goal radius" if labels else None))
        ax.plot(goal[0], goal[1], marker="*", color="tab:red", ms=11, ls="", zorder=5,
                label="goal" if labels else None)
    line = geometry.get("finish_line")
    if line is not None:
        ax.plot([line[0][0], line[1][0]], [line[0][1], line[1][1]], color="tab:red", ls=":", lw=1.5, zorder=4,
                label="finish line" if labels else None)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m] (map)")
    ax.set_ylabel("y [m] (map)")


def _limits(ax: Any, geometry: dict, xy: Sequence[np.ndarray]) -> None:
    """Axis limits around the walls, the paths and the landmarks (no room cut off, little margin)."""
    xs: list[float] = []
    ys: list[float] = []
    for a, b, th in geometry.get("walls", []):
        xs += [a[0] - th, a[0] + th, b[0] - th, b[0] + th]
        ys += [a[1] - th, a[1] + th, b[1] - th, b[1] + th]
    for key in ("start", "goal"):
        if geometry.get(key) is not None:
            xs.append(geometry[key][0])
            ys.append(geometry[key][1])
    for p in xy:
        p = np.asarray(p, float).reshape(-1, 2)
        p = p[np.isfinite(p).all(axis=1)]
        if len(p):
            xs += [float(p[:, 0].min()), float(p[:, 0].max())]
            ys += [float(p[:, 1].min()), float(p[:, 1].max())]
    if not xs:
        return
    m = 0.04 * max(max(xs) - min(xs), max(ys) - min(ys), 1.0) + 0.1
    ax.set_xlim(min(xs) - m, max(xs) + m)
    ax.set_ylim(min(ys) - m, max(ys) + m)


def _path_xy(record: Any) -> np.ndarray:
    s = record.series
    return np.column_stack((np.asarray(s.get("x", []), float), np.asarray(s.get("y", []), float)))


def _draw_people(ax: Any, record: Any, labels: bool = True) -> None:
    for i, path in enumerate(record.people_paths):
        p = np.asarray(path, float).reshape(-1, 2)
        if len(p):
            ax.plot(p[:, 0], p[:, 1], color="tab:orange", lw=0.8, alpha=0.6, zorder=3,
                    label="people's paths (o = end)" if (i == 0 and labels) else None)
            ax.plot(p[-1, 0], p[-1, 1], marker="o", color="tab:orange", ms=6, zorder=3)
            if labels:
                ax.text(p[0, 0], p[0, 1] + 0.08, f"person {i + 1}", fontsize=6.5, ha="center", color="tab:orange",
                        zorder=9)


def _draw_collisions(ax: Any, record: Any) -> None:
    ev = record.collision_events
    fault = [e for e in ev if e["robot_at_fault"]]
    other = [e for e in ev if not e["robot_at_fault"]]
    if fault:
        ax.scatter([e["x"] for e in fault], [e["y"] for e in fault], marker="x", s=80, color="red", zorder=8,
                   label="collision (robot at fault)")
    if other:
        ax.scatter([e["x"] for e in other], [e["y"] for e in other], marker="x", s=80, color="magenta", zorder=8,
                   label="collision (other)")


def _draw_path_alpha(ax: Any, record: Any) -> Any:
    """The true path coloured by alpha, time marks, and the final footprint; returns the colour mappable."""
    from matplotlib.collections import LineCollection
    from matplotlib.colors import Normalize
    from matplotlib.patches import Circle

    s = record.series
    xy = _path_xy(record)
    if len(xy) < 2:
        return None
    seg = np.stack((xy[:-1], xy[1:]), axis=1)
    lc = LineCollection(list(seg), cmap="viridis", norm=Normalize(0.0, 1.0), lw=2.5, zorder=6)
    lc.set_array(np.asarray(s["alpha"], float)[:-1])
    mappable = ax.add_collection(lc)
    t = np.asarray(s["t"], float)
    step = time_step_s(float(t[-1]))
    idx = [int(np.searchsorted(t, k * step - 1e-9)) for k in range(1, int(t[-1] // step) + 1)]
    idx = [i for i in idx if i < len(t)]
    if idx:
        ax.plot(xy[idx, 0], xy[idx, 1], ls="", marker="o", ms=3.5, mfc="white", mec="k", mew=0.8, zorder=7,
                label=f"time marks (every {step:g} s)")
        for i in idx:
            ax.annotate(f"{t[i]:.0f} s", xy[i], xytext=(3, 3), textcoords="offset points", fontsize=6, zorder=9)
    r = record.geometry.get("robot_radius_m", 0.2)
    ax.add_patch(Circle((xy[-1, 0], xy[-1, 1]), r, fill=False, ec="k", lw=1.0, zorder=7,
                        label=f"robot at the end (t = {t[-1]:.1f} s)"))
    return mappable


def _spans(ax: Any, t: np.ndarray, mask: np.ndarray, colour: str, label: str) -> None:
    """Shade the time intervals where ``mask`` holds."""
    if not mask.any():
        return
    dt = float(t[1] - t[0]) if len(t) > 1 else 0.05
    edges = np.flatnonzero(np.diff(np.concatenate(([0], mask.astype(int), [0]))))
    for k, (a, b) in enumerate(zip(edges[::2], edges[1::2], strict=True)):
        ax.axvspan(t[a], t[b - 1] + dt, color=colour, alpha=0.25, lw=0, label=label if k == 0 else None)


def _timeline(axes: Sequence[Any], record: Any) -> None:
    """alpha; v and w of operator / agent / command; clearance, active constraints and fallbacks."""
    s = record.series
    t = np.asarray(s["t"], float)
    a_alpha, a_v, a_w, a_c = axes
    a_alpha.plot(t, s["alpha"], color="tab:blue", lw=1.2)
    a_alpha.set_ylim(-0.05, 1.05)
    a_alpha.set_ylabel("alpha\n(agent share)", fontsize=7)
    for ax, key, unit in ((a_v, "v", "v [m/s]"), (a_w, "w", "w [rad/s]")):
        ax.plot(t, s[f"op_{key}"], color=COMMAND_COLOURS["operator"], lw=1.0, label="operator (received)")
        ax.plot(t, s[f"ag_{key}"], color=COMMAND_COLOURS["agent"], lw=1.0, label="agent")
        ax.plot(t, s[f"cmd_{key}"], color=COMMAND_COLOURS["command"], lw=1.0, ls="--", label="command")
        ax.set_ylabel(unit, fontsize=7)
    a_v.legend(fontsize=6, loc="upper right", ncol=3, framealpha=0.8)
    clear = np.asarray(s["clearance_m"], float)
    a_c.plot(t, np.minimum(clear, 2.0), color="tab:brown", lw=1.0, label="clearance [m] (cut at 2)")
    a_c.set_ylabel("clearance [m]", fontsize=7)
    a_c.set_ylim(bottom=0.0)
    _spans(a_c, t, np.asarray(s["fallback"], float) > 0.5, "tab:red", "fallback (braking)")
    _spans(a_c, t, np.asarray(s["obstacle_active"], float) > 0.5, "tab:orange", "obstacle constraint active")
    tw = a_c.twinx()
    tw.step(t, s["n_active"], where="post", color="0.4", lw=0.8, label="active constraints (right)")
    tw.set_ylabel("active", fontsize=7)
    tw.tick_params(labelsize=6)
    h1, l1 = a_c.get_legend_handles_labels()
    h2, l2 = tw.get_legend_handles_labels()
    a_c.legend(h1 + h2, l1 + l2, fontsize=6, loc="upper right", framealpha=0.8)
    a_c.set_xlabel("t [s]")
    for ax in axes:
        ax.tick_params(labelsize=6)
        ax.grid(alpha=0.3)
        ax.set_xlim(0.0, max(float(t[-1]) if len(t) else 1.0, 1e-3))


def describe_disturbance(d: Any) -> str:
    """The faults of a :class:`~bsc_qp.sim.disturbances.Disturbance` (or a study's
    :class:`~bsc_qp.study.design.Condition`) in a few words (only those present)."""
    parts = []
    if d.delay_range_s is not None:
        parts.append(f"delay {d.delay_range_s[0]:g}-{d.delay_range_s[1]:g} s")
    elif d.delay_s:
        parts.append(f"delay {d.delay_s:g} s")
    if getattr(d, "jitter_s", 0.0):
        parts.append(f"jitter {d.jitter_s:g} s")
    if d.visual_delay_range_s is not None:
        parts.append(f"visual delay {d.visual_delay_range_s[0]:g}-{d.visual_delay_range_s[1]:g} s")
    elif d.visual_delay_s:
        parts.append(f"visual delay {d.visual_delay_s:g} s")
    if d.drift_rad_per_s:
        parts.append(f"drift {d.drift_rad_per_s:g} rad/s ({getattr(d, 'drift_model', 'frame-rotation')})")
    if getattr(d, "yaw_bias_rad_per_s", 0.0):
        parts.append(f"yaw bias {d.yaw_bias_rad_per_s:g} rad/s")
    return ", ".join(parts) or "no delay, no drift"


def _title(record: Any) -> str:
    m = record.metrics
    return (f"{record.scenario} / {record.controller} / seed {record.seed} / {describe_disturbance(record.disturbance)}"
            f"\nsuccess={m['success']}  time {m['time_s']:.1f} s  "
            f"distance {m['distance_m']:.2f} m  collisions {m['collisions']} (robot at fault "
            f"{m['robot_at_fault_collisions']})  min clearance {m['min_clearance_m']:.2f} m  "
            f"fallbacks {m['fallback_count']}")


def plot_episode(record: Any, path: str | Path, title: str | None = None) -> Path:
    """Plot one episode to an image file: the labelled map beside the timeline (see the module docstring).

    Args:
        record: An :class:`~bsc_qp.sim.record.EpisodeRecord` (with series).
        path: Output file (``.png``, ``.pdf``, ``.svg``; no suffix writes PNG to exactly that path).
        title: Figure title (default: scenario, controller, disturbance, metrics).

    Returns:
        The written path.
    """
    plt = _plt()
    fig = episode_figure(record, title)
    out = _save(fig, path)
    plt.close(fig)
    return out


def episode_figure(record: Any, title: str | None = None) -> Any:
    """The figure of :func:`plot_episode` (axes: the map first, then alpha, v, w, clearance)."""
    plt = _plt()
    fig = plt.figure(figsize=(12.5, 6.2), dpi=110)
    grid = fig.add_gridspec(4, 2, width_ratios=(1.0, 1.05), wspace=0.3, hspace=0.12)
    ax = fig.add_subplot(grid[:, 0])
    draw_geometry(ax, record.geometry)
    _draw_people(ax, record)
    mappable = _draw_path_alpha(ax, record)
    _draw_collisions(ax, record)
    _limits(ax, record.geometry, [_path_xy(record), *record.people_paths])
    if mappable is not None:
        from mpl_toolkits.axes_grid1 import make_axes_locatable

        cax = make_axes_locatable(ax).append_axes("right", size="3.5%", pad=0.08)
        fig.colorbar(mappable, cax=cax, label="alpha on the path")
    handles, names = ax.get_legend_handles_labels()
    ax.legend(handles, names, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=3, fontsize=7, frameon=False)
    if record.series and len(record.series.get("t", [])):
        first = fig.add_subplot(grid[0, 1])
        rest = [fig.add_subplot(grid[k, 1], sharex=first) for k in (1, 2, 3)]
        for a in (first, *rest[:-1]):
            a.tick_params(labelbottom=False)
        _timeline([first, *rest], record)
    fig.suptitle(title if title is not None else _title(record), fontsize=9)
    return fig


def plot_overlay(records: Sequence[Any], path: str | Path, labels: Sequence[str] | None = None,
                 title: str | None = None) -> Path:
    """Overlay the paths of several episodes of the same scenario, each in its own style (all visible).

    Args:
        records: Episode records (the first one's geometry is drawn).
        path: Output file.
        labels: Legend labels (default: controller names, with the outcome).
        title: Figure title.

    Returns:
        The written path.
    """
    plt = _plt()
    fig = overlay_figure(records, labels, title)
    out = _save(fig, path)
    plt.close(fig)
    return out


def overlay_figure(records: Sequence[Any], labels: Sequence[str] | None = None, title: str | None = None) -> Any:
    """The figure of :func:`plot_overlay`."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 6.5), dpi=110)
    if records:
        draw_geometry(ax, records[0].geometry)
        _draw_people(ax, records[0], labels=False)
    for i, rec in enumerate(records):
        colour, ls, lw = OVERLAY_STYLES[i % len(OVERLAY_STYLES)]
        m = rec.metrics
        outcome = f"{m['time_s']:.1f} s" if m["success"] else "not finished"
        lab = labels[i] if labels is not None else f"{rec.controller} ({outcome})"
        xy = _path_xy(rec)
        # later paths drawn on top and thinner, so an identical earlier path still shows around them
        ax.plot(xy[:, 0], xy[:, 1], color=colour, ls=ls, lw=lw, zorder=6 + i, label=lab, alpha=0.9)
        if len(xy):
            ax.plot(xy[-1, 0], xy[-1, 1], marker="o", ms=5, color=colour, zorder=6 + i)
    for rec in records:
        _draw_collisions(ax, rec)
    _limits(ax, records[0].geometry if records else {}, [_path_xy(r) for r in records])
    ax.set_title(title or "paths", fontsize=9)
    handles, names = ax.get_legend_handles_labels()
    unique = dict(zip(names, handles, strict=True))  # one legend entry per label
    ax.legend(unique.values(), unique.keys(), loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=3, fontsize=7,
              frameon=False)
    return fig
