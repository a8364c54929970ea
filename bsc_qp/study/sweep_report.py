"""The report of a sweep (``bsc-qp sweep``, ``benchmarks/bench_control.py``): tables, JSON, CSV, figures.

Sections (the sweep file's ``report.tables``):

* ``paired``: the reference controller against every other one, per scenario and metric, two-sided
  Wilcoxon signed-rank tests (:func:`bsc_qp.study.stats.paired_test`) over every (cell, seed,
  replicate) pair, Holm-corrected over the whole table (:func:`bsc_qp.study.stats.holm`). Time is
  compared on the pairs that both finished; success, robot-at-fault collisions, the longest stall
  and the operator deviation on every pair.
* ``pooled`` and ``cells``: per (scenario, controller) over the grid, and per grid cell: success
  rate, collision means (robot-at-fault = robot-approaching, and person-approaching), episodes whose
  clearance fell below the 5 cm safety distance while the robot (a person) closed in, medians of
  time, stall, deviation, clearance.
* ``faults``: robot-at-fault collisions per cell, one column per controller.
* ``clearance``: the distribution of the minimum clearance per controller (quantiles).

Figures (``report.plots``): ``box`` (the box metrics per controller, one column per scenario),
``faults`` (heat maps of robot-at-fault collisions over delay x drift, one panel per controller and
drift model) and ``clearance`` (empirical CDFs of the minimum clearance per controller, one panel
per scenario and one pooled).

Files in the report folder: ``<stem>.md``, ``<stem>.json`` (every number of the tables),
``<stem>_cells.csv`` (one row per cell and controller) and ``<stem>_<plot>.png``.
"""

from __future__ import annotations

import csv
import io
import math
import sys
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..sim.plotting import describe_disturbance
from .stats import SWEEP_STATISTICS, count_signs, pair_runs, summarise, with_holm
from .store import write_bytes_atomic, write_json_atomic
from .tables import fmt, table

if TYPE_CHECKING:
    from .sweep import Sweep

__all__ = ["PAIRED", "aggregate", "paired_table", "write_sweep_report"]

Row = Mapping[str, Any]

#: Metrics of the paired table: (metric, pairs used, lower is better).
PAIRED: tuple[tuple[str, str, bool], ...] = (
    ("success", "all", False),
    ("robot_at_fault_collisions", "all", True),
    ("time_s", "both finished", True),
    ("stalled_s", "all", True),
    ("operator_deviation", "all", True),
)
#: Paired metrics whose table shows means (rates and counts) instead of medians.
_MEAN_METRICS = ("success", "robot_at_fault_collisions")


def _value(row: Row, metric: str) -> float:
    v = row.get(metric)  # absent (an older file): unknown
    return float(v) if v is not None else math.nan


def _cell_run(r: Row) -> tuple[Any, ...]:
    """A run's place in its scenario's grid: the pair key of :func:`paired_table`."""
    return (r["condition"], r["operator"], r["replicate"])


def _operator_run(r: Row) -> tuple[Any, ...]:
    """The pair key of a study's manual run: its operator and replicate."""
    return (r["operator"], r["replicate"])


def paired_table(rows: Sequence[Row], scenarios: Sequence[str], controllers: Sequence[str], reference: str = "qp",
                 metrics: Iterable[str] | None = None) -> list[dict[str, Any]]:
    """``reference`` against every other controller, per scenario and metric (Holm over the whole table).

    Pairs are runs of the same (scenario, condition, operator, replicate) (:func:`bsc_qp.study.stats.pair_runs`);
    runs that raised are left out. Against a study's ``manual`` condition (run once per operator) a pair is an
    operator: the mean of its reference runs against its manual run. The ``qp_*`` fields hold the reference
    controller's numbers (named for the benchmark's default).
    """
    chosen = set(metrics) if metrics is not None else {m for m, _, _ in PAIRED}
    runs: dict[tuple[str, str], list[Row]] = {}
    for r in rows:
        runs.setdefault((r["scenario"], r["controller"]), []).append(r)
    out: list[dict[str, Any]] = []
    for sc in scenarios:
        ref_runs = runs.get((sc, reference), [])
        for other in controllers:
            if other == reference:
                continue
            for metric, which, lower_better in PAIRED:
                if metric not in chosen:
                    continue
                other_runs = runs.get((sc, other), [])
                per_operator = bool(other_runs) and all(r["condition"] == "manual" for r in other_runs)
                if per_operator:
                    # a study's manual condition runs once per operator: each reference run pairs with its
                    # operator's manual run, one pair per operator (the means over its conditions)
                    p = pair_runs(ref_runs, other_runs, _cell_run, metric, match=_operator_run,
                                  both_finished=which != "all", unit="operator")
                else:
                    p = pair_runs(ref_runs, other_runs, _cell_run, metric, both_finished=which != "all")
                res = p.test()  # differences other - reference
                lower, _, higher = count_signs(p.a, p.b)
                wins, losses = (higher, lower) if lower_better else (lower, higher)
                out.append({"scenario": sc, "baseline": other, "metric": metric,
                            "pairs": f"{which} (operator means)" if per_operator else which,
                            "n": res.n, "qp_median": res.median_a, "baseline_median": res.median_b,
                            "qp_mean": _mean(p.a), "baseline_mean": _mean(p.b),
                            "median_diff_baseline_minus_qp": res.median_diff, "p": res.p_value,
                            "qp_better": wins, "qp_worse": losses})
    return with_holm(out)


def _mean(values: Sequence[float] | np.ndarray) -> float:
    """Mean of the finite values; NaN without any."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    return float(v.mean()) if v.size else math.nan


def _finite(rows: Sequence[Row], key: str) -> np.ndarray:
    v = np.array([_value(r, key) for r in rows], dtype=float)
    return v[np.isfinite(v)]


def aggregate(rows: Sequence[Row]) -> dict[str, Any]:
    """Counts, rates, means and medians of a group of runs: :func:`bsc_qp.study.stats.summarise` with
    :data:`~bsc_qp.study.stats.SWEEP_STATISTICS` (None where no run has the value)."""
    return summarise(rows, SWEEP_STATISTICS, missing=None)


def _cells(sweep: Sweep, rows: Sequence[Row]) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Pooled (scenario, controller) groups and per-cell groups, in the sweep's order."""
    groups: dict[tuple, list[Row]] = {}
    for r in rows:
        groups.setdefault((r["scenario"], r["controller"]), []).append(r)
        groups.setdefault((r["scenario"], r["controller"], r["drift_model"], r["delay_s"], r["visual_delay_s"],
                           r["drift_rad_per_s"]), []).append(r)
        groups.setdefault((r["scenario"], r["controller"], r["condition"]), []).append(r)
    pooled, cells = [], []
    for sc in sweep.labels:
        for ctrl in sweep.run_controllers:
            if (sc, ctrl) in groups:
                pooled.append({"scenario": sc, "controller": ctrl, **aggregate(groups[(sc, ctrl)])})
            if sweep.conditions:  # named conditions: a cell is one (its runs' name may carry the scenario's)
                for label, c in sweep.cells:
                    sel = groups.get((sc, ctrl, c.name)) if label == sc else None
                    if sel:
                        cells.append({"scenario": sc, "controller": ctrl, "condition": c.name,
                                      "drift_model": c.drift_model, "delay_s": c.delay_s,
                                      "delay_range_s": list(c.delay_range_s) if c.delay_range_s else None,
                                      "visual_delay_s": c.visual_delay_s, "drift_rad_per_s": c.drift_rad_per_s,
                                      **aggregate(sel)})
                continue
            for model in sweep.drift_models:
                for delay in sweep.delays_s:
                    for vis in sweep.visual_delays_s:
                        for drift in sweep.drifts_rad_per_s:
                            sel = groups.get((sc, ctrl, model, delay, vis, drift))
                            if sel:
                                cells.append({"scenario": sc, "controller": ctrl, "drift_model": model,
                                              "delay_s": delay, "visual_delay_s": vis, "drift_rad_per_s": drift,
                                              **aggregate(sel)})
    return pooled, cells


def clearance_quantiles(sweep: Sweep, rows: Sequence[Row]) -> list[dict[str, Any]]:
    """Minimum-clearance quantiles per (scenario or ``all``, controller) [m]."""
    out = []
    for sc in [*sweep.labels, "all"]:
        for ctrl in sweep.run_controllers:
            v = _finite([r for r in rows if r["controller"] == ctrl and sc in ("all", r["scenario"])],
                        "min_clearance_m")
            if v.size:
                q = np.quantile(v, [0.0, 0.05, 0.25, 0.5])
                out.append({"scenario": sc, "controller": ctrl, "n": int(v.size), "min": float(q[0]),
                            "p05": float(q[1]), "p25": float(q[2]), "median": float(q[3])})
    return out


_HEAD = ["n", "success", "collisions", "robot-at-fault", "person-appr. contacts", "robot-appr. < 5 cm",
         "person-appr. < 5 cm", "time [s]", "time finished [s]", "no stall", "longest stall [s]", "op. deviation",
         "min clearance [m]", "errors"]


def _agg_cells(d: Mapping[str, Any]) -> list[str]:
    return [str(d["n"]), fmt(d["success_rate"], ".0%"), fmt(d["collisions_mean"]),
            fmt(d["robot_at_fault_collisions_mean"]), fmt(d.get("person_approaching_collisions_mean")),
            fmt(d.get("robot_approaching_close_rate"), ".1%"), fmt(d.get("person_approaching_close_rate"), ".1%"),
            fmt(d["time_s_median"], ".1f"),
            fmt(d["time_s_finished_median"], ".1f"), fmt(d["no_stall_rate"], ".0%"), fmt(d["stalled_s_max"], ".1f"),
            fmt(d["operator_deviation_median"], ".3f"), fmt(d["min_clearance_m_median"], ".3f"), str(d["errors"])]


def _cell_label(d: Mapping[str, Any]) -> list[str]:
    rng = d.get("delay_range_s")
    delay = f"{rng[0]:g}-{rng[1]:g}" if rng else f"{d['delay_s']:g}"
    return [*([d["condition"]] if "condition" in d else []), d["drift_model"], delay, f"{d['visual_delay_s']:g}",
            f"{d['drift_rad_per_s']:g}"]


def _paired_section(paired: Sequence[Mapping[str, Any]], ref: str) -> list[str]:
    head = ["scenario", "baseline", "metric", "pairs", "n", ref, "baseline", f"baseline - {ref} (median)",
            f"{ref} better / worse", "p", "p (Holm)"]
    body = []
    for d in paired:
        use_mean = d["metric"] in _MEAN_METRICS
        qa, qb = (d["qp_mean"], d["baseline_mean"]) if use_mean else (d["qp_median"], d["baseline_median"])
        f = ".2f" if use_mean else ".3g"
        body.append([d["scenario"], d["baseline"], d["metric"] + (" (mean)" if use_mean else " (median)"),
                     d["pairs"], str(d["n"]), fmt(qa, f), fmt(qb, f), fmt(d["median_diff_baseline_minus_qp"], ".3g"),
                     f"{d['qp_better']} / {d['qp_worse']}", fmt(d["p"], ".2g"), fmt(d["p_holm"], ".2g")])
    return [
        f"## {ref} against each controller (paired over cells x seeds)", "",
        "Two-sided Wilcoxon signed-rank tests on the paired (cell, seed) episodes; `p (Holm)` is corrected over "
        f"every row of this table. \"{ref} better / worse\" counts pairs where `{ref}` was strictly better / worse.",
        "", *table(head, body), "",
    ]


def _faults_section(sweep: Sweep, cells: Sequence[Mapping[str, Any]]) -> list[str]:
    by = {(c["scenario"], c["drift_model"], c["delay_s"], c["visual_delay_s"], c["drift_rad_per_s"],
           c["controller"]): c for c in cells}
    body = []
    if sweep.conditions:  # one line per named condition, a column per controller
        named = {(c["scenario"], c["condition"], c["controller"]): c for c in cells}
        for label, cond in sweep.cells:
            line = [label, cond.name]
            for ctrl in sweep.run_controllers:
                c = named.get((label, cond.name, ctrl))
                line.append("-" if c is None else
                            f"{fmt(c['robot_at_fault_collisions_mean'])} ({c['robot_at_fault_runs']}/{c['n']})")
            body.append(line)
        return ["## Robot-at-fault collisions per cell", "",
                "Mean robot-at-fault collisions per episode, and (episodes with at least one / episodes).", "",
                *table(["scenario", "condition", *sweep.run_controllers], body), ""]
    for sc in sweep.labels:
        for model in sweep.drift_models:
            for delay in sweep.delays_s:
                for vis in sweep.visual_delays_s:
                    for drift in sweep.drifts_rad_per_s:
                        line = [sc, model, f"{delay:g}", f"{vis:g}", f"{drift:g}"]
                        for ctrl in sweep.controllers:
                            c = by.get((sc, model, delay, vis, drift, ctrl))
                            line.append("-" if c is None else
                                        f"{fmt(c['robot_at_fault_collisions_mean'])} ({c['robot_at_fault_runs']}/"
                                        f"{c['n']})")
                        body.append(line)
    head = ["scenario", "drift model", "delay [s]", "visual delay [s]", "drift [rad/s]", *sweep.controllers]
    return ["## Robot-at-fault collisions per cell", "",
            "Mean robot-at-fault collisions per episode, and (episodes with at least one / episodes).", "",
            *table(head, body), ""]


def _clearance_section(quantiles: Sequence[Mapping[str, Any]]) -> list[str]:
    body = [[q["scenario"], q["controller"], str(q["n"]), fmt(q["min"], ".3f"), fmt(q["p05"], ".3f"),
             fmt(q["p25"], ".3f"), fmt(q["median"], ".3f")] for q in quantiles]
    return ["## Minimum clearance per controller", "",
            "Quantiles of each episode's minimum clearance [m] (distance from the robot's outline to the nearest "
            "obstacle or person).", "",
            *table(["scenario", "controller", "n", "min", "5 %", "25 %", "median"], body), ""]


def _markdown(sweep: Sweep, summary: Mapping[str, Any], command: str) -> str:
    rep = sweep.report
    n_planned = summary["n_planned"]
    wall = summary["wall_s"]
    grid = _conditions_text(sweep) if sweep.conditions else (
            f"scenarios {', '.join(sweep.labels)}; controllers {', '.join(sweep.controllers)}; delay "
            f"{{{', '.join(f'{x:g}' for x in sweep.delays_s)}}} s; visual delay "
            f"{{{', '.join(f'{x:g}' for x in sweep.visual_delays_s)}}} s; drift "
            f"{{{', '.join(f'{x:g}' for x in sweep.drifts_rad_per_s)}}} rad/s; drift model(s) "
            f"{', '.join(sweep.drift_models)}")
    seeds = "seed(s) per cell" if not sweep.operator_scenarios else "operator(s), each in its group's scenario"
    md = [
        f"# {rep.title}", "",
        *([sweep.description, ""] if sweep.description else []),
        f"{summary['n_runs']} of {n_planned} episodes; {grid}; {len(sweep.operators)} {seeds} (operators "
        f"{_ranges(sweep.operators)} of `sample_operators({sweep.n_population}, {sweep.seed_base})` with run-to-run "
        f"variability), {sweep.replicates} replicate(s)"
        + (f"; this run executed {summary['counts'].get('done', 0)} of them in {wall:.0f} s wall "
           + (f"with {summary['jobs']} job(s)" if summary["executor"] == "local" else f"on {summary['executor']}")
           if wall is not None else "")
        + ". Collisions and success rate are means, time / distance / min clearance medians; \"time\" counts a "
        "timeout as the time limit, \"time finished\" is over finished runs only; \"no stall\" is the share of runs "
        "whose longest stall is 0; the operator deviation is the mean distance between the sent and the operator's "
        "command (`bsc_qp.sim.metrics`)." + (f" Command: `{command}`." if command else ""),
        "",
    ]
    if summary["n_runs"] < n_planned:
        md += [f"**Incomplete:** {n_planned - summary['n_runs']} planned episodes are not in `runs.csv` yet; rerun "
               "the sweep to finish them.", ""]
    if "paired" in rep.tables:
        md += _paired_section(summary["paired"], rep.reference)
    if "pooled" in rep.tables:
        md += ["## Pooled over the grid", "",
               *table(["scenario", "controller", *_HEAD], [[d["scenario"], d["controller"], *_agg_cells(d)]
                                                          for d in summary["pooled"]]), ""]
    if "faults" in rep.tables:
        md += _faults_section(sweep, summary["cells"])
    if "clearance" in rep.tables:
        md += _clearance_section(summary["clearance"])
    if "cells" in rep.tables:
        head = ["scenario", "controller", *(["condition"] if sweep.conditions else []), "drift model", "delay [s]",
                "visual delay [s]", "drift [rad/s]", *_HEAD]
        md += ["## Per cell", "",
               *table(head, [[d["scenario"], d["controller"], *_cell_label(d), *_agg_cells(d)]
                             for d in summary["cells"]]), ""]
    md += [f"![{p}]({rep.stem}_{p}.png)" for p in summary["figures"]]
    return "\n".join(md) + "\n"


def _conditions_text(sweep: Sweep) -> str:
    """The header's grid of a sweep with named conditions: scenarios, every controller, each condition's values."""
    def one(c: Any) -> str:
        faults = describe_disturbance(c)
        return f"`{c.name}` ({'manual, ' if c.manual else ''}{faults})"

    session = "; a shuffled session order per operator" if sweep.session == "shuffled" else ""
    manual = " (`manual` only in its manual condition)" if any(c.manual for c in sweep.conditions) else ""
    return (f"scenarios {', '.join(sweep.labels)}; controllers {', '.join(sweep.run_controllers)}{manual}; "
            f"conditions {', '.join(one(c) for c in sweep.conditions)}{session}")


def _ranges(values: Sequence[int]) -> str:
    """``0-2, 5`` for ``(0, 1, 2, 5)``."""
    parts, start = [], None
    for k, v in enumerate(values):
        if start is None:
            start = v
        if k + 1 == len(values) or values[k + 1] != v + 1:
            parts.append(f"{start}" if start == v else f"{start}-{v}")
            start = None
    return ", ".join(parts)


def _cells_csv(cells: Sequence[Mapping[str, Any]]) -> bytes:
    buf = io.StringIO()
    if cells:
        w = csv.DictWriter(buf, fieldnames=list(cells[0]), lineterminator="\n")
        w.writeheader()
        for c in cells:
            w.writerow({k: ("" if v is None else repr(v) if isinstance(v, float) else v) for k, v in c.items()})
    return buf.getvalue().encode()


def write_sweep_report(sweep: Sweep, rows: Sequence[Row], out_dir: Path, *, wall_s: float | None = None,
                       n_done: int | None = None, jobs: int = 1, command: str = "", figures: bool = True,
                       counts: Mapping[str, int] | None = None, executor: str = "local") -> dict[str, Any]:
    """Write ``<stem>.md``, ``<stem>.json``, ``<stem>_cells.csv`` and the chosen PNGs; return the summary.

    Args:
        sweep: The sweep (grid, order, report choices).
        rows: Its runs (``runs.csv`` rows of the planned runs).
        out_dir: Report folder (created).
        wall_s: Wall time of the run that just happened [s] (None: a report-only rebuild).
        n_done: Episodes that run executed (for the episodes/s figure).
        jobs: Worker processes it used.
        command: Command line quoted in the report.
        figures: Write the PNGs.
        counts: ``execute_runs``'s counts, kept in the JSON.
        executor: Where the episodes ran (``"local"`` or the cluster's address).
    """
    rep = sweep.report
    pooled, cells = _cells(sweep, rows)
    paired = (paired_table(rows, sweep.labels, sweep.run_controllers, rep.reference, rep.paired)
              if "paired" in rep.tables and rep.paired else [])
    rate = n_done / wall_s if wall_s and n_done else None
    summary: dict[str, Any] = {
        "name": sweep.name, "executor": executor,
        "seeds": len(sweep.operators), "seed": sweep.seed_base, "operators": list(sweep.operators),
        "drift_models": list(sweep.drift_models), "replicates": sweep.replicates, "jobs": jobs, "wall_s": wall_s,
        "episodes_per_s": rate, "n_runs": len(rows), "n_planned": sweep.n_runs, "command": command,
        "paired": paired, "pooled": pooled, "cells": cells, "clearance": clearance_quantiles(sweep, rows),
        "counts": dict(counts or {}), "figures": [],
    }
    out_dir.mkdir(parents=True, exist_ok=True)
    if figures and rows:
        from .sweep_plots import PLOTTERS

        for name in rep.plots:
            print(f"sweep report: figure {name}", file=sys.stderr, flush=True)
            if PLOTTERS[name](sweep, rows, out_dir / f"{rep.stem}_{name}.png"):
                summary["figures"].append(name)
    write_json_atomic(out_dir / f"{rep.stem}.json", summary)
    write_bytes_atomic(out_dir / f"{rep.stem}_cells.csv", _cells_csv(cells))
    write_bytes_atomic(out_dir / f"{rep.stem}.md", _markdown(sweep, summary, command).encode())
    return summary
