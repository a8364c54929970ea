"""Wall time of the full validation study (12 operators x 8 runs x 3 controllers = 264 episodes).

Runs ``bsc_qp.study.run_study("validation", ...)`` with ``--jobs`` workers (default 2) into a
fresh temporary folder (report and figures included) and prints the wall seconds. Target on a
2-core machine: <= 180 s.

Usage::

    python benchmarks/bench_study.py            # --jobs 2
    python benchmarks/bench_study.py --jobs 1 --keep results/validation_bench
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from pathlib import Path

from bsc_qp.study.design import BSC_CONTROLLERS
from bsc_qp.study.runner import run_study

TARGET_S = 180.0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--operators", type=int, default=12)
    p.add_argument("--keep", type=Path, default=None, help="copy the study folder here afterwards")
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
    verdict = "within" if wall_s <= TARGET_S else "OVER"
    print(
        f"validation study: {counts['done']} runs ({counts['errors']} raised), jobs={args.jobs}: "
        f"{wall_s:.1f} s wall ({verdict} the {TARGET_S:.0f} s target)"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
