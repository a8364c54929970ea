"""Arbitration evidence (issue 9): qp:adaptive against qp (Eq. 2) and every baseline, from finished runs.

Reads the ``runs.csv`` of a dynamic study folder (``bsc-qp study dynamic ...``) and of a control-benchmark sweep
folder (``bsc-qp sweep benchmarks/sweeps/control.json ...``) and writes one Markdown file with

* per controller and environment of the dynamic study: finished within the limit, robot-at-fault collisions,
  runs with no stall (``stalled_s == 0``), runs with no *commanded* stall (``commanded_stall_s == 0``: no
  standstill while the operator kept commanding >= 0.1 m/s), median time, median operator deviation;
* the same pooled over the control grid, per scenario;
* paired over (cell, seed) episodes or per operator (:func:`bsc_qp.study.stats.pair_runs`): qp:adaptive against
  each other controller, two-sided Wilcoxon signed-rank tests (:func:`bsc_qp.study.stats.paired_test`),
  Holm-corrected over the table (:func:`bsc_qp.study.stats.with_holm`); time on the pairs that both finished;
* per cell of the grid: the candidate's median time against the fastest baseline with full success and no
  robot-at-fault collision in that cell, and, where the candidate is slower, why, read off the medians of the
  metrics that explain time (path length, longest stall, agent authority).

Nothing is run here; every figure is computed from the rows.

Usage::

    python benchmarks/arbitration_evidence.py --dynamic docs/results/dynamic_r5 \\
        --control benchmarks/results/control_runs --out docs/results/arbitration.md
"""

from __future__ import annotations

import argparse
import math
import shlex
import statistics
import sys
from collections import defaultdict
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from bsc_qp.study.stats import pair_runs, with_holm
from bsc_qp.study.store import read_rows

CANDIDATE = "qp:adaptive"
ORDER = ("qp:adaptive", "qp", "operator-cbf", "linear-stop", "linear", "linear-angular", "manual")


def _median(values: list[float]) -> float:
    vals = [v for v in values if isinstance(v, float | int) and math.isfinite(v)]
    return statistics.median(vals) if vals else math.nan


def _summary_rows(rows: list[dict[str, Any]], group: str) -> list[str]:
    by: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
    for r in rows:
        if r["error"]:
            continue
        by[(r[group], r["controller"])].append(r)
    groups = sorted({g for g, _ in by})
    lines = [f"| controller | {group} | runs | finished | robot-at-fault collisions | no stall | no commanded stall "
             "| median time [s] | median operator deviation |", "|---|---|---|---|---|---|---|---|---|"]
    for c in ORDER:
        for g in groups:
            rs = by.get((g, c))
            if not rs:
                continue
            n = len(rs)
            fin = sum(bool(r["success"]) for r in rs)
            fault = sum(int(r["robot_at_fault_collisions"]) for r in rs)
            no_stall = sum(r["stalled_s"] == 0 for r in rs)
            no_cmd = sum(r["commanded_stall_s"] == 0 for r in rs)
            bold = "**" if c == CANDIDATE else ""
            lines.append(f"| {bold}{c}{bold} | {g} | {n} | {fin}/{n} | {fault} | {no_stall}/{n} ({no_stall / n:.0%}) | "
                         f"{no_cmd}/{n} ({no_cmd / n:.0%}) | {_median([r['time_s'] for r in rs]):.1f} | "
                         f"{_median([r['operator_deviation'] for r in rs]):.3f} |")
    return lines


PAIRED_METRICS = ("time_s", "stalled_s", "commanded_stall_s", "robot_at_fault_collisions", "operator_deviation")


def _pair_key(r: Mapping[str, Any]) -> tuple:
    return (r["scenario"], r["condition"], r["seed"], r["replicate"])


def _operator_key(r: Mapping[str, Any]) -> tuple:
    return (r["scenario"], r["operator"], r["replicate"])


def _paired_rows(rows: list[dict[str, Any]], by_operator: bool) -> list[str]:
    """Paired tests (:func:`bsc_qp.study.stats.pair_runs`); ``by_operator``: one pair per (scenario, operator), the
    means over that operator's paired runs (a study's runs of one operator are not independent, so they are never
    pooled as separate pairs)."""
    runs: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for r in rows:
        if not r["error"]:
            runs[r["controller"]].append(r)
    # a study runs manual once per operator and replicate (its own condition and seed): it pairs by operator
    own_manual = [r for r in runs.get("manual", []) if r["condition"] == "manual"]
    others = [c for c in ORDER if c != CANDIDATE and c in runs]
    tests: list[dict[str, Any]] = []
    for scen in sorted({r["scenario"] for r in runs.get(CANDIDATE, [])}):
        ours = [r for r in runs[CANDIDATE] if r["scenario"] == scen]
        for c in others:
            theirs, match = (own_manual, _operator_key) if c == "manual" and own_manual else (runs[c], None)
            for m in PAIRED_METRICS:
                pairs = pair_runs(ours, theirs, _pair_key, m, match=match, both_finished=m == "time_s",
                                  unit="operator" if by_operator else "run")
                if len(pairs):
                    res = pairs.test()
                    tests.append({"scenario": scen, "against": c, "metric": m, "result": res, "p": res.p_value})
    lines = ["| scenario | against | metric | pairs | qp:adaptive median | its median | its - ours (median) | p | "
             "p (Holm) |", "|---|---|---|---|---|---|---|---|---|"]
    for t in with_holm(tests):
        res = t["result"]
        label = t["metric"] + (" (both finished)" if t["metric"] == "time_s" else "")
        lines.append(f"| {t['scenario']} | {t['against']} | {label} | {res.n} | {res.median_a:.3g} | "
                     f"{res.median_b:.3g} | {res.median_diff:+.3g} | {res.p_value:.2g} | {t['p_holm']:.2g} |")
    return lines


def _why(a: dict[str, float], b: dict[str, float]) -> str:
    """The metrics that explain a longer time, candidate (a) against baseline (b)."""
    parts = []
    if a["distance_m"] - b["distance_m"] > 0.5:
        parts.append(f"longer path (+{a['distance_m'] - b['distance_m']:.1f} m)")
    if a["stalled_s"] - b["stalled_s"] > 0.5:
        parts.append(f"stalls ({a['stalled_s']:.1f} s vs {b['stalled_s']:.1f} s)")
    if b["mean_alpha"] - a["mean_alpha"] > 0.1:
        parts.append(f"less agent authority (alpha {a['mean_alpha']:.2f} vs {b['mean_alpha']:.2f})")
    if not parts:
        parts.append(f"slower on the same path (speed {a['distance_m'] / a['time_s']:.2f} vs "
                     f"{b['distance_m'] / b['time_s']:.2f} m/s)")
    return "; ".join(parts)


def _cell_rows(rows: list[dict[str, Any]]) -> tuple[list[str], dict[str, int]]:
    by: dict[tuple, dict[str, list[dict[str, Any]]]] = defaultdict(lambda: defaultdict(list))
    for r in rows:
        if not r["error"]:
            by[(r["scenario"], r["delay_s"], r["drift_rad_per_s"])][r["controller"]].append(r)
    keys = ("time_s", "distance_m", "stalled_s", "mean_alpha")
    lines = ["| scenario | delay [s] | drift [rad/s] | qp:adaptive time [s] (finished, at-fault) | fastest "
             "zero-collision baseline | its time [s] | difference [s] | why slower |",
             "|---|---|---|---|---|---|---|---|"]
    tally = {"faster": 0, "equal": 0, "slower": 0}
    for cell in sorted(by):
        ctl = by[cell]
        if CANDIDATE not in ctl:
            continue
        med = {c: {k: _median([r[k] for r in rs]) for k in keys} for c, rs in ctl.items()}
        clean = [c for c, rs in ctl.items() if c != CANDIDATE and all(r["success"] for r in rs)
                 and not any(r["robot_at_fault_collisions"] for r in rs)]
        if not clean:
            clean = [c for c, rs in ctl.items() if c != CANDIDATE and not any(r["robot_at_fault_collisions"]
                                                                              for r in rs)]
        if not clean:
            continue
        best = min(clean, key=lambda c: (med[c]["time_s"], ORDER.index(c) if c in ORDER else 99))
        a, b = med[CANDIDATE], med[best]
        diff = a["time_s"] - b["time_s"]
        kind = "faster" if diff < -0.05 else "equal" if diff <= 0.05 else "slower"
        tally[kind] += 1
        rs = ctl[CANDIDATE]
        fin = sum(bool(r["success"]) for r in rs)
        fault = sum(int(r["robot_at_fault_collisions"]) for r in rs)
        lines.append(f"| {cell[0]} | {cell[1]:g} | {cell[2]:g} | {a['time_s']:.1f} ({fin}/{len(rs)}, {fault}) | "
                     f"{best} | {b['time_s']:.1f} | {diff:+.1f} | {_why(a, b) if kind == 'slower' else ''} |")
    return lines, tally


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--validation", type=Path, help="validation study folder (its runs.csv)")
    p.add_argument("--dynamic", type=Path, help="dynamic study folder (its runs.csv)")
    p.add_argument("--control", type=Path, help="control-benchmark sweep folder (its runs.csv)")
    p.add_argument("--study", action="append", default=[], metavar="TITLE=DIR",
                   help="another study folder, reported like the dynamic study under TITLE (repeatable)")
    p.add_argument("--sweep", action="append", default=[], metavar="TITLE=DIR",
                   help="another sweep folder, reported like the control grid under TITLE (repeatable)")
    p.add_argument("--out", type=Path, default=Path("out/benchmarks/arbitration.md"))
    args = p.parse_args(argv)
    sections: list[tuple[str, Path, bool]] = []
    if args.validation is not None:
        sections.append(("Validation study", args.validation, False))
    if args.dynamic is not None:
        sections.append(("Dynamic study", args.dynamic, False))
    extra: dict[str, list[tuple[str, Path, bool]]] = {"--study": [], "--sweep": []}
    for flag, items, grid in (("--study", args.study, False), ("--sweep", args.sweep, True)):
        for item in items:
            title, sep, folder = item.rpartition("=")
            if not sep or not title or not folder:
                p.error(f"{flag} {item!r}: expected TITLE=DIR")
            extra[flag].append((title, Path(folder), grid))
    sections += extra["--study"]
    if args.control is not None:
        sections.append(("Control grid", args.control, True))
    sections += extra["--sweep"]
    if not sections:
        p.error("give at least one of --validation, --dynamic, --control, --sweep")
    out = ["# Arbitration evidence: qp:adaptive against Eq. 2 and every baseline", "",
           "Made by `python benchmarks/arbitration_evidence.py "
           + shlex.join(argv if argv is not None else sys.argv[1:]) + "` from the runs' rows. "
           "A stall is a 3 s window within 0.1 m; a *commanded* stall is one in which the operator's received "
           "commands asked for a mean forward speed of at least 0.1 m/s (the issue's \"runs in which the operator "
           "keeps commanding motion\"; `bsc_qp/sim/metrics.py`).", ""]
    for name, folder, grid in sections:
        rows = read_rows(folder / "runs.csv")
        if not rows:
            p.error(f"{folder / 'runs.csv'}: no rows")
        errors = sum(bool(r["error"]) for r in rows)
        out += [f"## {name} ({len(rows)} runs{f', {errors} raised' if errors else ''})", ""]
        out += _summary_rows(rows, "scenario") + [""]
        unit = ("pairs are (cell, seed) episodes" if grid else "one pair per operator: the mean over its runs "
                "(conditions and replicates), since one operator's runs are not independent; manual pairs with "
                "every controller's run of that operator and replicate")
        out += [f"### {name}: qp:adaptive paired against each controller (Wilcoxon signed-rank, two-sided, Holm over "
                f"this table; {unit})", ""] + _paired_rows(rows, by_operator=not grid) + [""]
        if grid:
            lines, tally = _cell_rows(rows)
            out += ["### Per cell: qp:adaptive against the fastest baseline with full success and no robot-at-fault "
                    "collision in that cell (medians over the cell's seeds)", ""]
            out += lines + ["", f"qp:adaptive is faster in {tally['faster']}, equal (within 0.05 s) in "
                                f"{tally['equal']} and slower in {tally['slower']} of {sum(tally.values())} cells.", ""]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(out))
    print(args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
