"""Control benchmark: delay x drift x scenario x controller grid in the simulator (a sweep file plus its report).

The grid is the sweep file ``benchmarks/sweeps/control.json`` (see :mod:`bsc_qp.study.sweep`);
this script is a thin wrapper that keeps the benchmark's command line: each option below replaces
that key of the file. ``bsc-qp sweep benchmarks/sweeps/control.json --jobs 2 --out DIR`` runs the
same episodes (same study name ``bench_control``, same seeds) and writes the same report.

Grid of the file: input delay {0, 0.5, 1, 2} s (paper Table I plus none) x odometry drift
{0, 0.1, 0.3, 0.5} rad/s (paper Table I plus none) x drift model (gyro-bias; ``--drift-models
gyro-bias,frame-rotation`` for the sensitivity run) x scenarios (doorway, construction, lab) x
controllers (qp, qp:adaptive and the fair baselines linear-stop, operator-cbf, plus linear,
linear-angular, manual), 3 seeds each. Seed i uses simulated operator i of
``sample_operators(N, seed)`` with its run-to-run variability; the episode seed derives from
(scenario, base seed, i, cell), not from the controller, so controllers are compared on identical
episodes. The report (:mod:`bsc_qp.study.sweep_report`): the first controller against each other,
paired Wilcoxon signed-rank tests, Holm-corrected; pooled and per-cell tables; box plots.

Runs go to a fresh temporary folder unless ``--runs-dir`` is given (a rerun into it resumes).
Writes ``control.md``, ``control.json``, ``control_cells.csv`` and ``control_box.png`` to ``--out``.

Usage::

    python benchmarks/bench_control.py --seeds 3 --jobs 2
    python benchmarks/bench_control.py --seeds 1 --scenarios doorway --controllers qp,manual   # quick look
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path
from typing import Any

from bsc_qp.study.sweep import parse_sweep, run_sweep

ROOT = Path(__file__).resolve().parents[1]
#: The benchmark's grid.
SWEEP_FILE = ROOT / "benchmarks" / "sweeps" / "control.json"
#: Default output folder (git-ignored); the committed numbers the README quotes are in benchmarks/results/,
#: refreshed only on purpose with --out benchmarks/results/...
OUT = ROOT / "out" / "benchmarks"


def _floats(text: str) -> list[float]:
    return [float(x) for x in text.split(",") if x.strip()]


def _names(text: str) -> list[str]:
    return [s for s in text.split(",") if s]


def sweep_data(args: argparse.Namespace) -> dict[str, Any]:
    """The sweep file's data with the options given on the command line in place of its keys."""
    data: dict[str, Any] = json.loads(SWEEP_FILE.read_text())
    given = {"seeds": args.seeds, "seed_base": args.seed, "scenarios": args.scenarios, "controllers": args.controllers,
             "delays": args.delays, "drifts": args.drifts, "drift_models": args.drift_models}
    data.update({k: v for k, v in given.items() if v is not None})
    if args.alpha is not None:
        data["alphas"] = [args.alpha]
    return data


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=None, help="seeds (simulated operators) per cell (file: 3)")
    p.add_argument("--seed", type=int, default=None, help="base seed (file: 0)")
    p.add_argument("--jobs", type=int, default=2, help="worker processes")
    p.add_argument("--scenarios", type=_names, default=None, help="comma-separated scenarios")
    p.add_argument("--controllers", type=_names, default=None, help="comma-separated controllers")
    p.add_argument("--delays", type=_floats, default=None, help="comma-separated delays [s]")
    p.add_argument("--drifts", type=_floats, default=None, help="comma-separated drifts [rad/s]")
    p.add_argument("--alpha", default=None,
                   help="alpha law (enes-book, adaptive) for every blending controller listed without one; "
                        "name both as e.g. qp,qp:adaptive to compare them")
    p.add_argument("--drift-models", type=_names, default=None,
                   help="comma-separated drift models (gyro-bias, frame-rotation)")
    p.add_argument("--out", type=Path, default=OUT / "control",
                   help="folder for control.md/.json/_cells.csv/_box.png (committed numbers: benchmarks/results)")
    p.add_argument("--runs-dir", type=Path, default=None,
                   help="folder for runs.csv; a rerun into it resumes (default: a fresh temporary folder, so results "
                        "are never stale after a simulator change)")
    args = p.parse_args(argv)
    command = "python benchmarks/bench_control.py " + " ".join(sys.argv[1:] if argv is None else argv)
    sweep = parse_sweep(sweep_data(args), "bench_control.py (benchmarks/sweeps/control.json + options)",
                        SWEEP_FILE.parent, stem="control")
    with tempfile.TemporaryDirectory(prefix="bsc_qp_bench_control_") as tmp:
        summary = run_sweep(sweep, args.runs_dir or Path(tmp), report_dir=args.out, jobs=args.jobs, progress=True,
                            command=command.strip())
    print(json.dumps(summary["counts"]), f"wall {summary['wall_s']:.1f} s ->", args.out / "control.md",
          file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
