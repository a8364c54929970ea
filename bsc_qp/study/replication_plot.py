"""Figure of a replicated study: rejection rate per test and controller beside the paper's decision.

Reads only the ``replication`` records of ``summary.json`` (see
:func:`bsc_qp.study.replication.replication_records`), so ``bsc-qp report`` redraws it.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

__all__ = ["rejection_heatmap"]


def _label(r: Mapping[str, Any]) -> str:
    where = f"{r['scenario']} " if r["scenario"] else ""
    cond = f"{r['condition']} " if r["baseline"] != "manual" else ""
    pairs = {"all": "", "finished_both": " (finished both)"}.get(r["pairs"], f" ({r['pairs']})")
    return f"{r['hypothesis'].split(' ')[0]} {where}{cond}{r['metric'].split('_')[0]}{pairs}"


def rejection_heatmap(records: Sequence[Mapping[str, Any]], path: str | os.PathLike[str]) -> bool:
    """Draw one study's rejection rates (rows: tests, columns: controllers, then the paper's decision).

    Each cell shows the share of replicates whose test rejects at 5 % (raw p); the last column
    is the paper's decision (1 = rejected). A cell is hatched when no replicate had enough pairs
    to reject at all.

    Args:
        records: The study's replication records.
        path: PNG file to write.

    Returns:
        False (nothing written) when there are no records.
    """
    if not records:
        return False
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    tests = list(dict.fromkeys(_label(r) for r in records))
    ctrls = list(dict.fromkeys(str(r["controller"]) for r in records))
    cell = {(_label(r), str(r["controller"])): r for r in records}
    grid = np.full((len(tests), len(ctrls) + 1), np.nan)
    blocked = np.zeros_like(grid, dtype=bool)
    for i, t in enumerate(tests):
        for j, c in enumerate(ctrls):
            r = cell.get((t, c))
            if r is not None and r["rejection_rate"] is not None:
                grid[i, j] = float(r["rejection_rate"])
                blocked[i, j] = not r["replicates_can_reject"]
        grid[i, -1] = 1.0 if next(r for r in records if _label(r) == t)["paper_rejects"] else 0.0
    n_rep = max(int(r["replicates"]) for r in records)
    fig, ax = plt.subplots(figsize=(max(6.0, 2.4 + 1.2 * (len(ctrls) + 1)), 1.6 + 0.38 * len(tests)))
    im = ax.imshow(grid, cmap="viridis", vmin=0.0, vmax=1.0, aspect="auto")
    for i in range(len(tests)):
        for j in range(len(ctrls) + 1):
            v = grid[i, j]
            if np.isfinite(v):
                text = ("rej." if v else "not") if j == len(ctrls) else f"{v:.0%}"
                ax.text(j, i, text, ha="center", va="center", color="white" if v < 0.6 else "black", fontsize=8)
            if blocked[i, j]:
                ax.add_patch(plt.Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, hatch="///", edgecolor="red"))
    ax.axvline(len(ctrls) - 0.5, color="white", linewidth=3)
    ax.set_xticks(range(len(ctrls) + 1), [*ctrls, "paper"], rotation=30, ha="right")
    ax.set_yticks(range(len(tests)), tests, fontsize=8)
    title = f"{records[0]['study']}: rejection rate (raw p < 0.05), {n_rep} replicates"
    if blocked.any():
        title += "\nhatched: too few pairs for any test to reject"
    ax.set_title(title, fontsize=10)
    fig.colorbar(im, ax=ax, fraction=0.04, label="rejection rate")
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True
