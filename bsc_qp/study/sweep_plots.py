"""Figures of a sweep report (:mod:`bsc_qp.study.sweep_report`): box plots, fault heat maps, clearance ECDFs.

Each plotter takes ``(sweep, rows, path)``, writes one PNG and returns True, or returns False
when there is nothing to draw. matplotlib is imported only here (Agg backend).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .plots import METRIC_LABELS, _plt

if TYPE_CHECKING:
    from .sweep import Sweep

__all__ = ["PLOTTERS", "box_png", "clearance_png", "faults_png"]

Row = Mapping[str, Any]


def _values(rows: Sequence[Row], metric: str) -> list[float]:
    out = []
    for r in rows:
        v = r[metric]
        if v is not None and math.isfinite(float(v)):
            out.append(float(v))
    return out


def box_png(sweep: Sweep, rows: Sequence[Row], path: Path) -> bool:
    """The report's box metrics per controller, one column per scenario (all grid cells pooled)."""
    metrics = sweep.report.box_metrics
    if not metrics:
        return False
    plt = _plt()
    labels = sweep.labels
    fig, axes = plt.subplots(len(metrics), len(labels), figsize=(4.2 * len(labels), 3.25 * len(metrics)),
                             squeeze=False)
    for j, sc in enumerate(labels):
        for i, m in enumerate(metrics):
            data, names = [], []
            for ctrl in sweep.run_controllers:
                v = _values([r for r in rows if r["scenario"] == sc and r["controller"] == ctrl], m)
                if v:
                    data.append(v)
                    names.append(ctrl)
            ax = axes[i][j]
            if data:
                ax.boxplot(data, tick_labels=names)
            ax.set_title(sc if i == 0 else "")
            ax.set_ylabel(METRIC_LABELS.get(m, m))
            ax.tick_params(axis="x", labelsize=8, labelrotation=30)
            ax.grid(axis="y", alpha=0.3)
    fig.suptitle(f"{sweep.report.title}: all grid cells pooled")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


def faults_png(sweep: Sweep, rows: Sequence[Row], path: Path) -> bool:
    """Mean robot-at-fault collisions over delay (rows) x drift (columns), one panel per controller and
    drift model, scenarios, visual delays and seeds pooled; the cell text is the mean and the episode count."""
    plt = _plt()
    models, ctrls = sweep.drift_models, sweep.controllers
    delays, drifts = sweep.delays_s, sweep.drifts_rad_per_s
    grids: dict[tuple[str, str], tuple[np.ndarray, np.ndarray]] = {}
    top = 0.0
    for model in models:
        for ctrl in ctrls:
            mean = np.full((len(delays), len(drifts)), math.nan)
            count = np.zeros_like(mean)
            for a, d in enumerate(delays):
                for b, r in enumerate(drifts):
                    v = _values([x for x in rows if x["controller"] == ctrl and x["drift_model"] == model
                                 and x["delay_s"] == d and x["drift_rad_per_s"] == r], "robot_at_fault_collisions")
                    if v:
                        mean[a, b], count[a, b] = float(np.mean(v)), len(v)
            grids[(model, ctrl)] = (mean, count)
            if np.isfinite(mean).any():
                top = max(top, float(np.nanmax(mean)))
    if not any(np.isfinite(m).any() for m, _ in grids.values()):
        return False
    fig, axes = plt.subplots(len(models), len(ctrls), figsize=(2.6 * len(ctrls) + 1.2, 2.5 * len(models) + 0.8),
                             squeeze=False, layout="constrained")  # the layout makes room for the colour bar
    image = None
    for i, model in enumerate(models):
        for j, ctrl in enumerate(ctrls):
            mean, count = grids[(model, ctrl)]
            ax = axes[i][j]
            image = ax.imshow(np.ma.masked_invalid(mean), cmap="Reds", vmin=0.0, vmax=top if top > 0 else 1.0,
                              origin="lower", aspect="auto")
            for a in range(len(delays)):
                for b in range(len(drifts)):
                    if count[a, b]:
                        text = f"{mean[a, b]:.2f}\nn={int(count[a, b])}"
                        ax.text(b, a, text, ha="center", va="center", fontsize=6,
                                color="white" if top and mean[a, b] > 0.6 * top else "black")
            ax.set_xticks(range(len(drifts)), [f"{x:g}" for x in drifts], fontsize=7)
            ax.set_yticks(range(len(delays)), [f"{x:g}" for x in delays], fontsize=7)
            ax.set_title(f"{ctrl}\n{model}", fontsize=8)
            if i == len(models) - 1:
                ax.set_xlabel("drift [rad/s]", fontsize=8)
            if j == 0:
                ax.set_ylabel("delay [s]", fontsize=8)
    fig.suptitle("Robot-at-fault collisions per episode (mean over scenarios and seeds)", fontsize=10)
    if image is not None:
        fig.colorbar(image, ax=axes, shrink=0.85, label="collisions / episode")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


def clearance_png(sweep: Sweep, rows: Sequence[Row], path: Path) -> bool:
    """Empirical CDF of each episode's minimum clearance per controller: one panel per scenario, one pooled."""
    panels = [*sweep.labels, "all"]
    if not _values(rows, "min_clearance_m"):
        return False
    plt = _plt()
    fig, axes = plt.subplots(1, len(panels), figsize=(3.6 * len(panels), 3.4), squeeze=False, sharey=True)
    for ax, sc in zip(axes[0], panels, strict=True):
        for ctrl in sweep.run_controllers:
            v = np.sort(_values([r for r in rows if r["controller"] == ctrl and sc in ("all", r["scenario"])],
                                "min_clearance_m"))
            if v.size:
                share = np.arange(v.size + 1) / v.size  # 0 left of the smallest value
                ax.step(np.r_[v[0], v], share, where="post", label=ctrl, lw=1.2)
        ax.set_title(sc if sc != "all" else "all scenarios", fontsize=9)
        ax.set_xlabel("min clearance [m]", fontsize=8)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("share of episodes <= x")
    axes[0][-1].legend(fontsize=7, loc="lower right")
    fig.suptitle("Minimum clearance per episode (empirical CDF; left = closer to obstacles)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


#: Plot name (the sweep file's ``report.plots``) -> plotter.
PLOTTERS: dict[str, Callable[[Any, Sequence[Row], Path], bool]] = {
    "box": box_png, "faults": faults_png, "clearance": clearance_png,
}
