"""Wall time of a whole sweep, as a user runs it, and whether its rows equal a committed run of the same sweep.

Issue 19's sweep target: ``benchmarks/sweeps/safety_heldout.json`` (9,600 episodes) in at most 15 minutes with
2 jobs on an idle machine. This script runs ``bsc-qp sweep FILE --jobs J --out TMP --no-figures --no-progress``
once in a subprocess and records

* the wall time, the episodes run and episodes per second;
* the machine: CPU count and the 1-minute load average just before and just after (a load well above ``--jobs``
  before the start means the machine was not idle, and the figure is not the idle one the target asks for);
* the comparison with ``--compare DIR`` (default the committed ``benchmarks/results/safety_heldout``): every run
  matched on its key columns, every column both ``runs.csv`` files have compared as text (``wall_s``,
  ``path_file`` and ``study`` aside), and that run's own wall time and episode count from its summary JSON
  (``wall_s``, ``n_runs``), so the speed-up per episode against the code that wrote it is on the same page.

One run, not interleaved rounds: a 9,600-episode sweep takes tens of minutes, so the figure is as noisy as the
machine was over that time; the load averages say how busy it was.

Usage::

    python benchmarks/time_sweep.py [--sweep FILE] [--jobs 2] [--compare DIR] [--out FILE]

Writes ``out/benchmarks/sweep_timing.json`` (``--out`` to change).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_SWEEP = ROOT / "benchmarks" / "sweeps" / "safety_heldout.json"
DEFAULT_COMPARE = ROOT / "benchmarks" / "results" / "safety_heldout"
KEY = ("scenario", "condition", "controller", "seed", "replicate", "operator", "drift_model")
NOT_COMPARED = ("wall_s", "path_file", "study")


def _rows(path: Path) -> dict[tuple[str, ...], dict[str, str]]:
    """The runs of a ``runs.csv`` by their key columns."""
    with path.open(newline="") as handle:
        return {tuple(row[k] for k in KEY): row for row in csv.DictReader(handle)}


def compare_rows(new: Path, old: Path) -> dict[str, object]:
    """Compare two ``runs.csv`` files run by run on the columns both have (as text, so bit for bit)."""
    a, b = _rows(new), _rows(old)
    if not a or not b:
        raise SystemExit(f"no runs to compare in {new if not a else old}")
    shared = [c for c in next(iter(b.values())) if c in next(iter(a.values())) and c not in NOT_COMPARED]
    differing: dict[str, int] = {}
    for key in set(a) & set(b):
        for column in shared:
            if a[key][column] != b[key][column]:
                differing[column] = differing.get(column, 0) + 1
    return {
        "runs_new": len(a),
        "runs_compared": len(b),
        "same_runs": set(a) == set(b),
        "columns_compared": len(shared),
        "differing_columns": differing,
        "identical": set(a) == set(b) and not differing,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sweep", type=Path, default=DEFAULT_SWEEP, help="sweep file (default: %(default)s)")
    parser.add_argument("--jobs", type=int, default=2, help="worker processes (default: %(default)s)")
    parser.add_argument("--compare", type=Path, default=DEFAULT_COMPARE,
                        help="a committed run of the same sweep to compare rows with (default: %(default)s)")
    parser.add_argument("--out", type=Path, default=ROOT / "out" / "benchmarks" / "sweep_timing.json",
                        help="JSON file to write (default: %(default)s)")
    args = parser.parse_args(argv)
    if args.jobs < 1:
        parser.error(f"--jobs must be at least 1, got {args.jobs}")
    command = [sys.executable, "-m", "bsc_qp", "sweep", str(args.sweep), "--jobs", str(args.jobs),
               "--no-figures"]
    with tempfile.TemporaryDirectory(prefix="bsc_qp_sweep_timing_") as tmp:
        out_dir = Path(tmp) / "sweep"
        load_before = os.getloadavg()[0]
        print(f"running {' '.join(command[2:])} (1-min load before: {load_before:.2f}) ...", flush=True)
        start = time.perf_counter()
        subprocess.run([*command, "--out", str(out_dir)], check=True, cwd=ROOT)
        wall = time.perf_counter() - start
        load_after = os.getloadavg()[0]
        runs = _rows(out_dir / "runs.csv")
        errors = sum(1 for row in runs.values() if row.get("error"))
        comparison = compare_rows(out_dir / "runs.csv", args.compare / "runs.csv") if args.compare else None
    result: dict[str, object] = {
        "command": f"python benchmarks/time_sweep.py --sweep {os.path.relpath(args.sweep, ROOT)} --jobs {args.jobs}"
                   f" --out {os.path.relpath(args.out, ROOT)}",
        "sweep_command": " ".join(["bsc-qp", "sweep", os.path.relpath(args.sweep, ROOT), *command[5:], "--out", "TMP"]),
        "cpu_count": os.cpu_count(),
        "load_1min_before": round(load_before, 2),
        "load_1min_after": round(load_after, 2),
        "episodes": len(runs),
        "errors": errors,
        "wall_s": round(wall, 1),
        "wall_min": round(wall / 60.0, 2),
        "episodes_per_s": round(len(runs) / wall, 3),
    }
    if comparison is not None:
        summary_path = args.compare / f"{args.compare.name}.json"
        old = json.loads(summary_path.read_text()) if summary_path.exists() else {}
        comparison["compare_dir"] = os.path.relpath(args.compare, ROOT)
        if comparison["same_runs"] and old.get("wall_s") and old.get("n_runs"):
            comparison["its_wall_s"] = round(float(old["wall_s"]), 1)
            comparison["its_episodes_executed"] = old.get("counts", {}).get("done", old["n_runs"])
            per_old = float(old["wall_s"]) / float(comparison["its_episodes_executed"])
            comparison["speedup_per_episode"] = round(per_old / (wall / len(runs)), 2)
        result["comparison"] = comparison
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
