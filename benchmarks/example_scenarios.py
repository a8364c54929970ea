"""The example scenarios (examples/scenarios/zigzag.json, hall.json) under every main controller, seeds 0..N-1.

Undisturbed episodes (no delay, no drift), the first N seeds (no seed is picked). Per scenario and controller:
successes, median time, collisions, robot-at-fault collisions, smallest clearance. Prints a table and writes
``out/benchmarks/example_scenarios.json`` (``--out`` to change; the README quotes
``benchmarks/results/example_scenarios.json``).

    python benchmarks/example_scenarios.py [--seeds 10] [--out FILE]
"""

from __future__ import annotations

import argparse
import json
import shlex
import statistics
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "out" / "benchmarks"
SCENARIOS = ("zigzag", "hall")
CONTROLLERS = ("autonomy", "qp", "linear", "manual")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=10, help="seeds 0..N-1")
    ap.add_argument("--out", type=Path, default=OUT / "example_scenarios.json", help="JSON result file")
    args = ap.parse_args()
    if args.seeds < 1:
        ap.error(f"--seeds must be >= 1, got {args.seeds}")
    from bsc_qp.sim import load_scenario, run_episode

    result: dict[str, dict[str, object]] = {}
    total = len(SCENARIOS) * len(CONTROLLERS) * args.seeds
    done = 0
    for name in SCENARIOS:
        scen = load_scenario(ROOT / "examples" / "scenarios" / f"{name}.json")
        for ctrl in CONTROLLERS:
            runs = []
            for seed in range(args.seeds):
                m = run_episode(scen, ctrl, seed=seed, record_series=False).metrics
                runs.append({k: m[k] for k in ("success", "time_s", "collisions", "robot_at_fault_collisions",
                                               "min_clearance_m")} | {"seed": seed})
                done += 1
                print(f"\r{done}/{total} episodes", end="", file=sys.stderr, flush=True)
            result[f"{name}/{ctrl}"] = {
                "successes": sum(bool(r["success"]) for r in runs),
                "episodes": len(runs),
                "median_time_s": statistics.median(float(r["time_s"]) for r in runs),
                "collisions": sum(int(r["collisions"]) for r in runs),
                "robot_at_fault_collisions": sum(int(r["robot_at_fault_collisions"]) for r in runs),
                "min_clearance_m": min(float(r["min_clearance_m"]) for r in runs),
                "runs": runs,
            }
    print(file=sys.stderr)
    print(f"{'scenario/controller':20s} {'success':>8s} {'median t [s]':>12s} {'collisions':>10s} {'at fault':>8s} "
          f"{'min clear [m]':>13s}")
    for key, r in result.items():
        print(f"{key:20s} {r['successes']:>4}/{r['episodes']:<3} {r['median_time_s']:12.1f} {r['collisions']:10d} "
              f"{r['robot_at_fault_collisions']:8d} {r['min_clearance_m']:13.3f}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    command = "python benchmarks/example_scenarios.py " + shlex.join(sys.argv[1:])
    args.out.write_text(json.dumps({"command": command, "seeds": args.seeds, "disturbance": "none", "cells": result},
                                   indent=1) + "\n")
    print(f"written to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
