"""Wall time of the full validation study (12 operators x 8 runs x 3 controllers = 264 episodes).

Runs ``bsc_qp.study.run_study("validation", ...)`` with ``--jobs`` workers (default 2) into a
fresh temporary folder (report and figures included), prints the wall seconds and writes the
measurement to ``out/benchmarks/bench_study.json`` (``--json`` to change): wall seconds,
runs, errors, jobs, runs per second, Python version, platform and CPU count. Target on a
2-core machine: <= 180 s.

Usage::

    python benchmarks/bench_study.py            # --jobs 2
    python benchmarks/bench_study.py --jobs 1 --keep results/validation_bench
    python benchmarks/bench_study.py --operators 1 --json /tmp/bench_study_smoke.json   # quick check
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import sys
import tempfile
import time
from pathlib import Path

from bsc_qp.study.design import BSC_CONTROLLERS
from bsc_qp.study.store import write_json_atomic
from bsc_qp.study.sweep import run_study

#: Default output folder (git-ignored); the committed numbers the README quotes are in benchmarks/results/,
#: refreshed only on purpose with --out benchmarks/results/...
OUT = Path(__file__).resolve().parents[1] / "out" / "benchmarks"

TARGET_S = 180.0
RESULT_JSON = OUT / "bench_study.json"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--operators", type=int, default=12)
    p.add_argument("--keep", type=Path, default=None, help="copy the study folder here afterwards")
    p.add_argument("--json", type=Path, default=RESULT_JSON, help=f"result file (default {RESULT_JSON})")
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bsc_qp_bench_study_") as tmp:
        t0 = time.perf_counter()
        counts = run_study(
            "validation",
            tmp,
            controllers=BSC_CONTROLLERS,
            n_operators=args.operators,
            seed=args.seed,
            jobs=args.jobs,
            progress=True,
        )
        wall_s = time.perf_counter() - t0
        if args.keep is not None:
            shutil.copytree(tmp, args.keep, dirs_exist_ok=True)
    result = {
        "benchmark": "bench_study",
        "study": "validation",
        "controllers": list(BSC_CONTROLLERS),
        "operators": args.operators,
        "seed": args.seed,
        "jobs": args.jobs,
        "runs": counts["done"],
        "errors": counts["errors"],
        "wall_s": round(wall_s, 3),
        "runs_per_s": round(counts["done"] / wall_s, 4) if wall_s > 0 else None,
        "target_wall_s": TARGET_S,
        "within_target": wall_s <= TARGET_S,
        "python": sys.version.split()[0],
        "python_implementation": platform.python_implementation(),
        "platform": platform.platform(),
        "cpu_count": os.cpu_count(),
        "command": "python benchmarks/bench_study.py " + " ".join(sys.argv[1:] if argv is None else argv),
    }
    write_json_atomic(args.json, result)
    verdict = "within" if wall_s <= TARGET_S else "OVER"
    print(
        f"validation study: {counts['done']} runs ({counts['errors']} raised), jobs={args.jobs}: "
        f"{wall_s:.1f} s wall ({verdict} the {TARGET_S:.0f} s target) -> {args.json}"
    )
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
