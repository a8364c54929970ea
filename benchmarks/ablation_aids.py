"""Issue 16's ablation of the ``adaptive`` recipe: which aid earns what, from the rows of one sweep.

The sweep (``benchmarks/sweeps/ablation_aids.json``) runs ``qp`` with every combination of the three aids of
``adaptive`` (the adaptive alpha law ``:adaptive``, ``+deflection``, ``+estimator``) and the baselines that use the
agent with and without ``+estimator``, on held-out seeds. This script reads its ``runs.csv`` and writes

* per recipe and drift: finished runs, robot-at-fault collisions, median time, runs with a stall;
* per aid: the aid on against off with the other two aids held at each of their four settings, paired over
  (scenario, condition, operator, replicate): pairs, ties, faster / slower, median time difference (on - off;
  an unfinished run counts with its time at the limit) and a two-sided Wilcoxon signed-rank p
  (:func:`bsc_qp.study.stats.paired_test`), with finished runs on / off;
* the estimator given to each baseline, the same way;
* a box plot of time per recipe at each drift (``ablation.png``).

Nothing is run here; every figure is computed from the rows, so the committed tables regenerate bit for bit:

    bsc-qp sweep benchmarks/sweeps/ablation_aids.json --jobs 2 --out out/ablation_aids
    python benchmarks/ablation_aids.py out/ablation_aids/runs.csv --out benchmarks/results/ablation_aids

and the dynamic study's ablation:

    bsc-qp study dynamic --seed 16 --jobs 2 --out out/dyn_ablation --controllers qp,qp+estimator,qp+deflection,\
qp+deflection+estimator,qp:adaptive,qp:adaptive+estimator,qp:adaptive+deflection,adaptive,linear,linear+estimator,\
linear-stop,linear-stop+estimator
    python benchmarks/ablation_aids.py out/dyn_ablation/runs.csv --out benchmarks/results/ablation_aids \
        --stem dynamic --about "the dynamic study (construction and lab with walking people, 14 simulated operators, \
0.5-1.5 s input and visual delay, 0.1 rad/s gyro drift), study seed 16 (never used while building the aids); manual \
as run by the study"

The report's first line gives the commands that made its rows and tables (the runs' command as recorded beside
them, in ``operators.json`` or the sweep's report JSON).
"""

from __future__ import annotations

import argparse
import itertools
import json
import shlex
import statistics
import sys
from collections import defaultdict
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from bsc_qp.recipes import parse
from bsc_qp.study.stats import count_signs, pair_runs, paired_test
from bsc_qp.study.store import read_rows

AIDS = {"adaptive law": ("alpha", "adaptive"), "deflection": ("aid", "deflection"), "estimator": ("aid", "estimator")}
BASELINES = ("linear", "linear-angular", "linear-stop")
#: Time differences within this band count as tied [s] (one tick of the simulator's default 20 Hz control loop).
TIE_S = 0.05
SWEEP_ABOUT = ("`benchmarks/sweeps/ablation_aids.json`: lab, construction, doorway; input delay 0, 1 and 2 s; "
               "gyro-bias drift 0 and 0.3 rad/s; 4 operators; seed base 16000016, never used while building the aids")


def _spec(law: bool, deflection: bool, estimator: bool, base: str = "qp") -> str:
    head = f"{base}:adaptive" if law else base
    return "+".join([head, *(["deflection"] if deflection else []), *(["estimator"] if estimator else [])])


def _key(r: Mapping[str, Any]) -> tuple:
    return (r["scenario"], r["condition"], r["operator"], r.get("replicate", 0))


def _fmt_p(p: float) -> str:
    return "n/a" if p != p else (f"{p:.3f}" if p >= 0.001 else f"{p:.1e}")


def runs_command(folder: Path) -> str | None:
    """The command that made the runs in ``folder``: a study's (``operators.json``) or a sweep's (its report JSON
    records it); None when no file there records one."""
    for path in sorted(folder.glob("*.json")):
        data = json.loads(path.read_text())
        if isinstance(data, dict):
            found = [data.get("command")] + [v.get("command") for v in data.values() if isinstance(v, dict)]
            if any(found):
                return next(c for c in found if c)
    return None


def load(path: Path) -> dict[str, list[dict[str, Any]]]:
    """Rows without errors, by canonical spec (``adaptive`` -> ``qp:adaptive+deflection+estimator``)."""
    by: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for r in read_rows(path):
        if r["error"]:
            continue
        by[parse(r["controller"]).canonical].append(r)
    return by


def recipe_table(by: dict[str, list[dict[str, Any]]], order: list[str]) -> list[str]:
    drifts = sorted({float(r["drift_rad_per_s"]) for rows in by.values() for r in rows})
    head = "| recipe | " + " | ".join(f"drift {d:g}: finished, at-fault, median time [s], runs with a stall"
                                      for d in drifts) + " |"
    lines = [head, "|---|" + "---|" * len(drifts)]
    for spec in order:
        cells = []
        for d in drifts:
            rs = [r for r in by.get(spec, []) if float(r["drift_rad_per_s"]) == d]
            if not rs:
                cells.append("-")
                continue
            fin = sum(bool(r["success"]) for r in rs)
            fault = sum(int(r["robot_at_fault_collisions"]) for r in rs)
            med = statistics.median(float(r["time_s"]) for r in rs)
            stalls = sum(float(r["stalled_s"]) > 0.0 for r in rs)
            cells.append(f"{fin}/{len(rs)}, {fault}, {med:.1f}, {stalls}")
        lines.append(f"| `{spec}` | " + " | ".join(cells) + " |")
    return lines


def _paired(by: dict[str, list[dict[str, Any]]], pairs: list[tuple[str, str]], drift: float | None) -> dict:
    """Time with the aid (``on``) against without (``off``), the runs of every (off, on) couple paired by
    :func:`_key` (:func:`bsc_qp.study.stats.pair_runs`) and pooled into one test."""
    a, b, fin_off, fin_on = [np.empty(0)], [np.empty(0)], 0, 0

    def runs(spec: str) -> list[dict[str, Any]]:
        return [r for r in by.get(spec, []) if drift is None or float(r["drift_rad_per_s"]) == drift]

    for off, on in pairs:
        p = pair_runs(runs(off), runs(on), _key, "time_s")
        a.append(p.a)
        b.append(p.b)
        fin_off += p.finished_a
        fin_on += p.finished_b
    xa, xb = np.concatenate(a), np.concatenate(b)
    res = paired_test(xa, xb)
    faster, ties, slower = count_signs(xa, xb, tie=TIE_S)
    return {"n": int(xa.size), "ties": ties, "faster": faster, "slower": slower, "median_diff": res.median_diff,
            "p": res.p_value, "fin_off": fin_off, "fin_on": fin_on}


def effect_table(by: dict[str, list[dict[str, Any]]], rows: list[tuple[str, list[tuple[str, str]]]]) -> list[str]:
    drifts = sorted({float(r["drift_rad_per_s"]) for rs in by.values() for r in rs})
    lines = [f"| aid | drift [rad/s] | pairs | tied (< {TIE_S:g} s) | faster / slower with it | median time on - off "
             "[s] | Wilcoxon p | finished off -> on |", "|---|---|---|---|---|---|---|---|"]
    for name, pairs in rows:
        for d in drifts:
            e = _paired(by, pairs, d)
            lines.append(f"| {name} | {d:g} | {e['n']} | {e['ties']} | {e['faster']} / {e['slower']} | "
                         f"{e['median_diff']:+.2f} | {_fmt_p(e['p'])} | {e['fin_off']} -> {e['fin_on']} |")
    return lines


def plot(by: dict[str, list[dict[str, Any]]], order: list[str], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    _mpl = tuple(int(x) for x in matplotlib.__version__.split(".")[:2])

    drifts = sorted({float(r["drift_rad_per_s"]) for rs in by.values() for r in rs})
    fig, axes = plt.subplots(1, len(drifts), figsize=(6.5 * len(drifts), 5.5), sharey=True, squeeze=False)
    for ax, d in zip(axes[0], drifts, strict=True):
        data = [[float(r["time_s"]) for r in by.get(s, []) if float(r["drift_rad_per_s"]) == d] for s in order]
        horizontal = {"orientation": "horizontal"} if _mpl >= (3, 10) else {"vert": False}
        ax.boxplot(data, tick_labels=order, showfliers=True, **horizontal)
        ax.set_title(f"drift {d:g} rad/s (gyro bias)")
        ax.set_xlabel("time to the goal [s] (unfinished: the time limit)")
    axes[0][0].invert_yaxis()  # the y axis is shared: once puts the first recipe on top
    fig.suptitle("Ablation of the adaptive recipe's aids, held-out seeds")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", type=Path, help="the sweep's runs.csv")
    p.add_argument("--out", type=Path, required=True, help="folder for STEM.md and STEM.png")
    p.add_argument("--stem", default="ablation", help="output file stem (default ablation)")
    p.add_argument("--about", default=SWEEP_ABOUT, help="what the rows are (the table's first line)")
    args = p.parse_args()
    by = load(args.runs)
    combos = list(itertools.product((False, True), repeat=3))
    order = [_spec(*c) for c in combos] + [s for b in BASELINES for s in (b, f"{b}+estimator")]
    order = [s for s in order if s in by] + sorted(s for s in by if s not in order)
    aid_rows = []
    for i, name in enumerate(AIDS):
        pairs = []
        for c in combos:
            if not c[i]:
                on = list(c)
                on[i] = True
                pairs.append((_spec(*c), _spec(*on)))
        aid_rows.append((f"{name} (4 settings of the other two)", pairs))
    for est in (False, True):
        aid_rows.append((f"adaptive law, estimator {'on' if est else 'off'} (deflection on and off)",
                         [(_spec(False, d, est), _spec(True, d, est)) for d in (False, True)]))
    aid_rows.append(("estimator alone on `qp`", [("qp", "qp+estimator")]))
    aid_rows.append(("`adaptive` vs `qp+estimator`", [("qp+estimator", _spec(True, True, True))]))
    base_rows = [(f"estimator on `{b}`", [(b, f"{b}+estimator")]) for b in BASELINES if b in by]
    n = sum(len(v) for v in by.values())
    command = "python benchmarks/ablation_aids.py " + shlex.join(sys.argv[1:])
    made = runs_command(args.runs.parent)
    made = f"`{made} && {command}`" if made else f"`{command}` (the runs' own command is not recorded beside them)"
    out = ["# Ablation of the adaptive recipe's aids", "",
           f"{n} episodes: {args.about}. Made by {made}.", "",
           "## Per recipe", "", *recipe_table(by, order), "",
           "## Each aid on against off (paired; time: on - off, negative = faster with the aid)", "",
           *effect_table(by, aid_rows), "",
           "## The estimator given to the baselines", "", *effect_table(by, base_rows), ""]
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / f"{args.stem}.md").write_text("\n".join(out))
    plot(by, order, args.out / f"{args.stem}.png")
    print("\n".join(out))


if __name__ == "__main__":
    main()
