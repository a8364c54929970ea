"""Control benchmark: delay x drift x scenario x controller grid in the simulator.

Grid: input delay {0, 0.5, 1, 2} s (paper Table I plus none) x odometry drift
{0, 0.1, 0.3, 0.5} rad/s (paper Table I plus none) x drift model (gyro-bias by
default; ``--drift-models gyro-bias,frame-rotation`` for the sensitivity run) x
scenarios (doorway, construction, lab) x controllers (qp and the fair baselines
linear-stop, operator-cbf, plus linear, linear-angular, manual), N seeds each.
Seed i uses simulated operator i of ``sample_operators(N, seed)`` with its
run-to-run variability (:mod:`bsc_qp.sim.population`, practised level: no
learning or fatigue in a benchmark); the episode seed derives from (scenario,
base seed, i, cell), not from the controller, so controllers are compared on
identical episodes.

Paired comparisons: per scenario, the first controller listed (``qp`` by default) against each other over all
(cell, seed) pairs, two-sided Wilcoxon signed-rank tests
(:func:`bsc_qp.study.stats.paired_test`), Holm-corrected over the whole table.
Time is compared on the pairs that both finished; success, robot-at-fault
collisions, the longest stall and operator deviation on every pair.

Reuses the study machinery (:func:`bsc_qp.study.runner.execute_runs`): parallel,
resumable when ``--runs-dir`` is given (default: a fresh temporary folder), a raising
episode is recorded, not fatal.

Writes ``benchmarks/results/control.md`` (Markdown tables), ``control.json`` and
``control_box.png``.

Usage::

    python benchmarks/bench_control.py --seeds 3 --jobs 2
    python benchmarks/bench_control.py --seeds 1 --scenarios doorway --controllers qp,manual   # quick look
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from bsc_qp.study.design import Condition, RunSpec, derive_seed
from bsc_qp.study.runner import execute_runs
from bsc_qp.study.store import read_rows, write_bytes_atomic, write_json_atomic

#: Default output folder (git-ignored); the committed numbers the README quotes are in benchmarks/results/,
#: refreshed only on purpose with --out benchmarks/results/...
OUT = Path(__file__).resolve().parents[1] / "out" / "benchmarks"

DELAYS_S = (0.0, 0.5, 1.0, 2.0)
DRIFTS_RAD_PER_S = (0.0, 0.1, 0.3, 0.5)
SCENARIOS = ("doorway", "construction", "lab")
CONTROLLERS = ("qp", "linear-stop", "operator-cbf", "linear", "linear-angular", "manual")
DRIFT_MODELS = ("gyro-bias",)
METRICS = ("success", "collisions", "robot_at_fault_collisions", "time_s", "distance_m", "min_clearance_m",
           "stalled_s", "operator_deviation")
#: Metrics of the paired qp-vs-baseline table: (metric, pairs used, lower is better).
PAIRED = (("success", "all", False), ("robot_at_fault_collisions", "all", True), ("time_s", "both finished", True),
          ("stalled_s", "all", True), ("operator_deviation", "all", True))


def plan(scenarios, controllers, n_seeds: int, seed: int, delays, drifts,
         drift_models=DRIFT_MODELS) -> list[RunSpec]:
    """All runs of the grid."""
    from bsc_qp.sim.operators import sample_operators
    from bsc_qp.sim.population import sample_session_effects, session_operator

    ops = list(sample_operators(n_seeds, seed))
    effects = sample_session_effects(n_seeds, seed)
    specs = []
    for sc in scenarios:
        for model in drift_models:
            for delay in delays:
                for drift in drifts:
                    tag = "" if model == "gyro-bias" else f"_{model}"
                    cond = Condition(f"{sc}_d{delay:g}_r{drift:g}{tag}", delay_s=delay, drift_rad_per_s=drift,
                                     drift_model=model)
                    for i in range(n_seeds):
                        run_seed = derive_seed("bench_control", seed, i, cond.name)
                        person = session_operator(ops[i], effects[i], 0, 1, run_seed)  # run-to-run variability
                        for ctrl in controllers:
                            specs.append(RunSpec("bench_control", i, sc, cond, ctrl, run_seed, 0, person))
    return specs


def paired_table(rows: list[dict[str, Any]], scenarios, controllers, reference: str = "qp") -> list[dict[str, Any]]:
    """``reference`` against every other controller, per scenario and metric (Holm over the whole table)."""
    from bsc_qp.study.stats import paired_test

    by_key = {(r["scenario"], r["condition"], r["operator"], r["controller"]): r for r in rows if not r["error"]}
    out = []
    for sc in scenarios:
        keys = sorted({(c, o) for (s, c, o, k) in by_key if s == sc and k == reference})
        for other in controllers:
            if other == reference:
                continue
            pairs = [(by_key[(sc, c, o, reference)], by_key[(sc, c, o, other)]) for c, o in keys
                     if (sc, c, o, other) in by_key]
            for metric, which, lower_better in PAIRED:
                sel = pairs if which == "all" else [(a, b) for a, b in pairs if a["success"] and b["success"]]
                a = [float(x[metric]) if x[metric] is not None else math.nan for x, _ in sel]
                b = [float(y[metric]) if y[metric] is not None else math.nan for _, y in sel]
                res = paired_test(a, b)  # differences other - qp
                wins = sum(1 for x, y in zip(a, b, strict=True) if (x < y if lower_better else x > y))
                losses = sum(1 for x, y in zip(a, b, strict=True) if (x > y if lower_better else x < y))
                out.append({"scenario": sc, "baseline": other, "metric": metric, "pairs": which,
                            "n": res.n, "qp_median": res.median_a, "baseline_median": res.median_b,
                            "qp_mean": float(np.nanmean(a)) if a else math.nan,
                            "baseline_mean": float(np.nanmean(b)) if b else math.nan,
                            "median_diff_baseline_minus_qp": res.median_diff, "p": res.p_value,
                            "qp_better": wins, "qp_worse": losses})
    ps = [r["p"] for r in out]
    for r, ph in zip(out, _holm(ps), strict=True):
        r["p_holm"] = ph
    return out


def _holm(ps: list[float]) -> list[float]:
    """Holm-Bonferroni adjusted p-values (NaN stays NaN)."""
    idx = [i for i, p in enumerate(ps) if p == p]
    order = sorted(idx, key=lambda i: ps[i])
    m = len(order)
    adj = [math.nan] * len(ps)
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * ps[i]))
        adj[i] = running
    return adj


def _agg(rows: list[dict[str, Any]]) -> dict[str, Any]:
    def vals(k: str) -> np.ndarray:
        v = np.array([float(r[k]) for r in rows], dtype=float)
        return v[np.isfinite(v)]

    def med(k: str) -> float | None:
        v = vals(k)
        return float(np.median(v)) if v.size else None

    def mean(k: str) -> float | None:
        v = vals(k)
        return float(v.mean()) if v.size else None

    return {
        "n": len(rows),
        "errors": sum(1 for r in rows if r["error"]),
        "success_rate": sum(1 for r in rows if r["success"]) / len(rows) if rows else None,
        "collisions_mean": mean("collisions"),
        "robot_at_fault_collisions_mean": mean("robot_at_fault_collisions"),
        "time_s_median": med("time_s"),
        "time_s_finished_median": (float(np.median([float(r["time_s"]) for r in rows if r["success"]]))
                                   if any(r["success"] for r in rows) else None),
        "stalled_s_median": med("stalled_s"),
        "stalled_s_max": float(vals("stalled_s").max()) if vals("stalled_s").size else None,
        "no_stall_rate": (sum(1 for r in rows if r["stalled_s"] is not None and float(r["stalled_s"]) == 0.0)
                          / len(rows) if rows else None),
        "operator_deviation_median": med("operator_deviation"),
        "distance_m_median": med("distance_m"),
        "min_clearance_m_median": med("min_clearance_m"),
    }


def _fmt(v: Any, f: str = ".2f") -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return format(v, f)


def summarise(rows: list[dict[str, Any]], args: argparse.Namespace, wall_s: float) -> tuple[dict, str]:
    """Aggregate per cell and per (scenario, controller); render Markdown."""
    cells, pooled = [], []
    for sc in args.scenarios:
        for ctrl in args.controllers:
            sel = [r for r in rows if r["scenario"] == sc and r["controller"] == ctrl]
            if sel:
                pooled.append({"scenario": sc, "controller": ctrl, **_agg(sel)})
            for model in args.drift_models:
                for delay in args.delays:
                    for drift in args.drifts:
                        cell = [r for r in sel if r["delay_s"] == delay and r["drift_rad_per_s"] == drift
                                and r["drift_model"] == model]
                        if cell:
                            cells.append({"scenario": sc, "controller": ctrl, "drift_model": model,
                                          "delay_s": delay, "drift_rad_per_s": drift, **_agg(cell)})
    ref = args.controllers[0]
    paired = paired_table(rows, args.scenarios, args.controllers, reference=ref)
    summary = {
        "seeds": args.seeds,
        "drift_models": list(args.drift_models),
        "paired": paired,
        "seed": args.seed,
        "jobs": args.jobs,
        "wall_s": wall_s,
        "n_runs": len(rows),
        "pooled": pooled,
        "cells": cells,
    }
    head = [
        "scenario",
        "controller",
        "n",
        "success",
        "collisions",
        "robot-at-fault",
        "time [s]",
        "time finished [s]",
        "no stall",
        "longest stall [s]",
        "op. deviation",
        "min clearance [m]",
        "errors",
    ]

    def line(d: dict, extra: list[str]) -> str:
        vals = [
            d["scenario"],
            d["controller"],
            *extra,
            str(d["n"]),
            _fmt(d["success_rate"], ".0%"),
            _fmt(d["collisions_mean"]),
            _fmt(d["robot_at_fault_collisions_mean"]),
            _fmt(d["time_s_median"], ".1f"),
            _fmt(d["time_s_finished_median"], ".1f"),
            _fmt(d["no_stall_rate"], ".0%"),
            _fmt(d["stalled_s_max"], ".1f"),
            _fmt(d["operator_deviation_median"], ".3f"),
            _fmt(d["min_clearance_m_median"], ".3f"),
            str(d["errors"]),
        ]
        return "| " + " | ".join(vals) + " |"

    ph = ["scenario", "baseline", "metric", "pairs", "n", "qp", "baseline", "baseline - qp (median)",
          "qp better / worse", "p", "p (Holm)"]
    mean_metrics = ("success", "robot_at_fault_collisions")

    def pline(d: dict) -> str:
        use_mean = d["metric"] in mean_metrics
        qa = d["qp_mean"] if use_mean else d["qp_median"]
        qb = d["baseline_mean"] if use_mean else d["baseline_median"]
        f = ".2f" if use_mean else ".3g"
        vals = [d["scenario"], d["baseline"], d["metric"] + (" (mean)" if use_mean else " (median)"), d["pairs"],
                str(d["n"]), _fmt(qa, f), _fmt(qb, f), _fmt(d["median_diff_baseline_minus_qp"], ".3g"),
                f"{d['qp_better']} / {d['qp_worse']}", _fmt(d["p"], ".2g"), _fmt(d["p_holm"], ".2g")]
        return "| " + " | ".join(vals) + " |"

    md = [
        "# Control benchmark: delay x drift x scenario x controller",
        "",
        f"{len(rows)} episodes, {args.seeds} seed(s) per cell (operator i of `sample_operators({args.seeds}, "
        f"{args.seed})` with run-to-run variability), drift model(s) {', '.join(args.drift_models)}, "
        f"{args.jobs} job(s), {wall_s:.0f} s wall. Collisions and success rate are means, "
        "time / distance / min clearance medians; \"time\" counts a timeout as the time limit, \"time finished\" "
        "is over finished runs only; \"no stall\" is the share of runs whose longest stall is 0; the operator "
        "deviation is the mean distance between the sent and the operator's command (`bsc_qp.sim.metrics`). "
        f"Command: `python benchmarks/bench_control.py {args.argv}`.",
        "",
        f"## {ref} against each controller (paired over cells x seeds)",
        "",
        "Two-sided Wilcoxon signed-rank tests on the paired (cell, seed) episodes; `p (Holm)` is corrected over "
        "every row of this table. \"qp better / worse\" counts pairs where the first controller "
        f"(`{ref}`, the \"qp\" columns) was strictly better / worse.",
        "",
        "| " + " | ".join(ph) + " |",
        "|" + "|".join("---" for _ in ph) + "|",
        *[pline(d) for d in paired],
        "",
        "## Pooled over the delay x drift grid",
        "",
        "| " + " | ".join(head) + " |",
        "|" + "|".join("---" for _ in head) + "|",
        *[line(d, []) for d in pooled],
        "",
        "## Per cell",
        "",
        "| " + " | ".join(head[:2] + ["drift model", "delay [s]", "drift [rad/s]"] + head[2:]) + " |",
        "|" + "|".join("---" for _ in range(len(head) + 3)) + "|",
        *[line(d, [d["drift_model"], f"{d['delay_s']:g}", f"{d['drift_rad_per_s']:g}"]) for d in cells],
        "",
    ]
    return summary, "\n".join(md)


def box_png(rows: list[dict[str, Any]], args: argparse.Namespace, path: Path) -> None:
    """Time and min clearance per controller, one column per scenario (all grid cells pooled)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    metrics = ("time_s", "min_clearance_m")
    fig, axes = plt.subplots(len(metrics), len(args.scenarios), figsize=(4.2 * len(args.scenarios), 6.5), squeeze=False)
    for j, sc in enumerate(args.scenarios):
        for i, m in enumerate(metrics):
            data, labels = [], []
            for ctrl in args.controllers:
                v = [float(r[m]) for r in rows if r["scenario"] == sc and r["controller"] == ctrl]
                v = [x for x in v if math.isfinite(x)]
                if v:
                    data.append(v)
                    labels.append(ctrl)
            ax = axes[i][j]
            if data:
                ax.boxplot(data, tick_labels=labels)
            ax.set_title(sc if i == 0 else "")
            ax.set_ylabel({"time_s": "time [s]", "min_clearance_m": "min clearance [m]"}[m])
            ax.tick_params(axis="x", labelsize=8)
            ax.grid(axis="y", alpha=0.3)
    fig.suptitle("Control benchmark, all delay x drift cells pooled")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _floats(text: str) -> tuple[float, ...]:
    return tuple(float(x) for x in text.split(",") if x.strip())


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=3, help="seeds (simulated operators) per cell (default 3)")
    p.add_argument("--seed", type=int, default=0, help="base seed")
    p.add_argument("--jobs", type=int, default=2, help="worker processes")
    p.add_argument("--scenarios", default=",".join(SCENARIOS))
    p.add_argument("--controllers", default=",".join(CONTROLLERS))
    p.add_argument("--delays", type=_floats, default=DELAYS_S, help="comma-separated delays [s]")
    p.add_argument("--drifts", type=_floats, default=DRIFTS_RAD_PER_S, help="comma-separated drifts [rad/s]")
    p.add_argument("--alpha", default=None,
                   help="alpha law (enes-book, adaptive) for every blending controller listed without one; "
                        "name both as e.g. qp,qp:adaptive to compare them")
    p.add_argument("--drift-models", default=",".join(DRIFT_MODELS),
                   help="comma-separated drift models (gyro-bias, frame-rotation)")
    p.add_argument("--out", type=Path, default=OUT / "control",
                   help="folder for control.md/.json/_box.png (committed numbers: benchmarks/results)")
    p.add_argument(
        "--runs-dir",
        type=Path,
        default=None,
        help="folder for runs.csv; a rerun into it resumes (default: a fresh temporary folder, so results are "
        "never stale after a simulator change)",
    )
    args = p.parse_args(argv)
    args.argv = " ".join(sys.argv[1:] if argv is None else argv)
    args.scenarios = tuple(s for s in args.scenarios.split(",") if s)
    args.controllers = tuple(s for s in args.controllers.split(",") if s)
    if args.alpha is not None:
        from bsc_qp.sim.controllers import BLENDING, parse_controller

        parse_controller(f"qp:{args.alpha}")  # ConfigurationError naming the valid laws
        args.controllers = tuple(f"{c}:{args.alpha}" if c in BLENDING and args.alpha != "enes-book" else c
                                 for c in args.controllers)
    args.drift_models = tuple(s for s in args.drift_models.split(",") if s)
    specs = plan(args.scenarios, args.controllers, args.seeds, args.seed, args.delays, args.drifts,
                 args.drift_models)
    with tempfile.TemporaryDirectory(prefix="bsc_qp_bench_control_") as tmp:
        runs_dir = args.runs_dir or Path(tmp)
        t0 = time.perf_counter()
        counts = execute_runs(specs, runs_dir, jobs=args.jobs, progress=True, save_paths=False)
        wall_s = time.perf_counter() - t0
        all_rows = read_rows(runs_dir / "runs.csv")
    keys = {s.key for s in specs}
    rows = [r for r in all_rows if (r["study"], r["operator"], r["condition"], r["controller"], r["seed"]) in keys]
    summary, md = summarise(rows, args, wall_s)
    summary["counts"] = counts
    args.out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(args.out / "control.json", summary)
    write_bytes_atomic(args.out / "control.md", md.encode())
    box_png(rows, args, args.out / "control_box.png")
    print(json.dumps(counts), f"wall {wall_s:.1f} s ->", args.out / "control.md", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
