"""Safety grid: robot-at-fault collisions of a controller over delay x drift x scenario x seed.

The full grid behind ``tests/test_sim_runner.py::test_qp_has_no_robot_at_fault_collisions``
(which runs 4 cells per scenario, a Latin-square selection covering every delay and every
drift value once, with the time limit capped at 90 s): delay {0, 0.5, 1, 2} s (paper study 1)
x drift {0, 0.1, 0.3, 0.5} rad/s (paper study 1) x every scenario x ``--seeds`` seeds.

Usage::

    python benchmarks/bench_sim_safety.py [--controller qp] [--seeds 2]

Writes ``out/benchmarks/bench_sim_safety_<controller>.json`` (``--out`` to change) and prints one
line per cell plus the totals; exits non-zero if any robot-at-fault collision happened.
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
import time
from pathlib import Path

from bsc_qp.sim.runner import Disturbance, run_episode

#: Default output folder (git-ignored); the committed numbers the README quotes are in benchmarks/results/,
#: refreshed only on purpose with --out benchmarks/results/...
OUT = Path(__file__).resolve().parents[1] / "out" / "benchmarks"

DELAYS_S = (0.0, 0.5, 1.0, 2.0)
DRIFTS_RAD_PER_S = (0.0, 0.1, 0.3, 0.5)
SCENARIOS = ("doorway", "construction", "lab")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--controller", default="qp")
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--out", type=Path, default=None, help="result file (default out/benchmarks/...)")
    ap.add_argument("--scenarios", nargs="*", default=list(SCENARIOS))
    args = ap.parse_args(argv)
    rows = []
    t0 = time.perf_counter()
    for name in args.scenarios:
        for delay in DELAYS_S:
            for drift in DRIFTS_RAD_PER_S:
                for seed in range(args.seeds):
                    rec = run_episode(name, args.controller, seed=seed, record_series=False,
                                      disturbance=Disturbance(delay_s=delay, drift_rad_per_s=drift))
                    m = rec.metrics
                    rows.append({"scenario": name, "delay_s": delay, "drift_rad_per_s": drift, "seed": seed, **m})
                    print(f"{name:12s} delay {delay:3.1f} drift {drift:3.1f} seed {seed}: success {m['success']!s:5s} "
                          f"time {m['time_s']:6.1f} s  collisions {m['collisions']} "
                          f"(at fault {m['robot_at_fault_collisions']})  min clearance {m['min_clearance_m']:.3f} m  "
                          f"stalled {m['stalled_s']:.1f} s",
                          flush=True)
    at_fault = sum(r["robot_at_fault_collisions"] for r in rows)
    summary = {
        "command": "python benchmarks/bench_sim_safety.py " + shlex.join(sys.argv[1:] if argv is None else argv),
        "controller": args.controller,
        "episodes": len(rows),
        "robot_at_fault_collisions": at_fault,
        "collisions": sum(r["collisions"] for r in rows),
        "success_rate": sum(bool(r["success"]) for r in rows) / max(1, len(rows)),
        "stalled_s_max": max((r["stalled_s"] for r in rows), default=0.0),
        "wall_s": round(time.perf_counter() - t0, 1),
        "rows": rows,
    }
    out = args.out or OUT / f"bench_sim_safety_{args.controller}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(summary, indent=1))
    print(f"{len(rows)} episodes, robot-at-fault collisions {at_fault}, success rate {summary['success_rate']:.2f}; "
          f"written to {out}")
    return 1 if at_fault else 0


if __name__ == "__main__":
    sys.exit(main())
