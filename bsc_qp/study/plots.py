"""Figures of the studies: box plots (the paper's Figs. 5-7) and trajectory overlays.

All functions use matplotlib's Agg backend and write PNG files; they read only
rows of ``runs.csv`` and the saved path files, so figures can be rebuilt.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from .store import load_path

__all__ = ["box_plot", "trajectory_overlay", "draw_geometry_safe"]

_LABELS = {"time_s": "time [s]", "distance_m": "distance [m]"}


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _ordered(values: Sequence[str], preferred: Sequence[str]) -> list[str]:
    seen = list(dict.fromkeys(values))
    return [v for v in preferred if v in seen] + [v for v in seen if v not in preferred]


def box_plot(
    rows: Sequence[Mapping[str, Any]],
    study: str,
    metric: str,
    path: str | os.PathLike[str],
    controllers: Sequence[str],
    conditions: Sequence[str],
) -> bool:
    """Box plot of ``metric`` per condition, one panel per BSC controller.

    The manual condition (run once per operator) appears in every panel. For a study with
    several scenarios (dynamic), boxes are grouped per scenario.

    Returns:
        True if a figure was written (False when there is nothing to plot).
    """
    plt = _plt()
    rs = [r for r in rows if r["study"] == study and math.isfinite(float(r[metric]))]
    if not rs or not controllers:
        return False
    scenarios = list(dict.fromkeys(r["scenario"] for r in rs))
    fig, axes = plt.subplots(
        1,
        len(controllers),
        figsize=(max(4.0, 0.55 * len(conditions) * len(scenarios)) * len(controllers), 4.0),
        squeeze=False,
        sharey=True,
    )
    for ax, ctrl in zip(axes[0], controllers, strict=True):
        data, labels = [], []
        for sc in scenarios:
            for cond in conditions:
                vals = [
                    float(r[metric])
                    for r in rs
                    if r["scenario"] == sc
                    and r["condition"] == cond
                    and r["controller"] in (ctrl, "manual")
                    and (r["controller"] == "manual") == (cond == "manual")
                ]
                if vals:
                    data.append(vals)
                    labels.append(cond if len(scenarios) == 1 else f"{sc}\n{cond}")
        if data:
            ax.boxplot(data, tick_labels=labels)
        ax.set_title(f"{study}: {ctrl}")
        ax.tick_params(axis="x", labelrotation=45 if len(scenarios) == 1 else 0, labelsize=8)
        ax.grid(axis="y", alpha=0.3)
    axes[0][0].set_ylabel(_LABELS.get(metric, metric))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


def _draw_geometry_basic(ax: Any, geometry: Mapping[str, Any]) -> None:
    """Minimal drawer for ``ScenarioLayout.geometry_dict()`` (walls, circles, boxes, start, goal)."""
    import matplotlib.patches as mpatches

    for a, b, *_ in geometry.get("walls", []):
        ax.plot([a[0], b[0]], [a[1], b[1]], "k-", lw=1.5)
    for center, radius_m, *_ in geometry.get("circles", []):
        ax.add_patch(mpatches.Circle(center, radius_m, color="0.5", alpha=0.6))
    for center, size_m, angle_rad, *_ in geometry.get("boxes", []):
        w, h = size_m
        c, s = math.cos(angle_rad), math.sin(angle_rad)
        corner = (center[0] - (c * w - s * h) / 2.0, center[1] - (s * w + c * h) / 2.0)
        ax.add_patch(mpatches.Rectangle(corner, w, h, angle=math.degrees(angle_rad), color="0.5", alpha=0.6))
    if geometry.get("start"):
        ax.plot(geometry["start"][0], geometry["start"][1], "go", ms=4)
    if geometry.get("goal"):
        ax.add_patch(mpatches.Circle(geometry["goal"], geometry.get("goal_radius_m", 0.2), fill=False, color="r"))


def draw_geometry_safe(ax: Any, geometry: Any) -> None:
    """Draw scenario geometry: the simulator's ``draw_geometry`` if available, else a basic drawer.

    Never raises (a figure must not fail the report).
    """
    if not geometry:
        return
    try:
        from bsc_qp.sim.plotting import draw_geometry
    except ImportError:
        draw_geometry = _draw_geometry_basic
    try:
        draw_geometry(ax, geometry)
    except Exception:  # noqa: BLE001
        return


def trajectory_overlay(
    rows: Sequence[Mapping[str, Any]],
    out_dir: str | os.PathLike[str],
    study: str,
    scenario: str,
    path: str | os.PathLike[str],
    controllers: Sequence[str],
    conditions: Sequence[str],
) -> bool:
    """Overlay all operators' true paths, one panel per (controller, condition).

    Rows of panels are controllers, columns conditions; the manual column repeats the
    manual runs. The geometry drawn is the first run's (in randomised scenarios each
    run's obstacles differ; only the first is shown).

    Returns:
        True if a figure was written.
    """
    plt = _plt()
    out = Path(out_dir)
    rs = [r for r in rows if r["study"] == study and r["scenario"] == scenario and r["path_file"]]
    if not rs or not controllers:
        return False
    conds = _ordered([r["condition"] for r in rs], conditions)
    fig, axes = plt.subplots(
        len(controllers), len(conds), figsize=(2.6 * len(conds), 2.6 * len(controllers)), squeeze=False
    )
    cache: dict[str, dict[str, Any] | None] = {}
    for i, ctrl in enumerate(controllers):
        for j, cond in enumerate(conds):
            ax = axes[i][j]
            want = "manual" if cond == "manual" else ctrl
            sel = [r for r in rs if r["condition"] == cond and r["controller"] == want]
            drawn_geometry = False
            for r in sel:
                pf = r["path_file"]
                if pf not in cache:
                    cache[pf] = load_path(out / pf)
                p = cache[pf]
                if p is None:
                    continue
                if not drawn_geometry:
                    draw_geometry_safe(ax, p["geometry"])
                    drawn_geometry = True
                ls = "-" if r["success"] else ":"
                color = f"C{int(r['operator']) % 10}"  # same operator, same colour in every panel
                ax.plot(p["x"], p["y"], ls, color=color, lw=0.9, alpha=0.8)
            ax.set_aspect("equal", adjustable="datalim")
            ax.set_title(f"{want} / {cond}", fontsize=8)
            ax.tick_params(labelsize=6)
    fig.suptitle(f"{study} - {scenario}: true paths, colour = operator (dotted = goal not reached)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return True
