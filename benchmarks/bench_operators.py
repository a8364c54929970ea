"""Simulated operators under latency and drift: can the population finish?

Runs the paper's conditions with the seeded operator population and reports, per
(scenario, controller, condition): success rate, median time [s] and distance [m]
(over successful runs), total collisions and robot-at-fault collisions, and the
operator's yaw-rate sign changes per second (median over runs; a
pilot-induced-oscillation indicator, counted on the *sent* command with a
0.05 rad/s hysteresis).

* doorway (paper study 1, TurtleBot): ``sample_operators(12, seed=0)``;
  manual (no delay); qp / linear with no disturbance, input delay
  {0.5, 1.0, 2.0} s, odometry drift {0.1, 0.3, 0.5} rad/s. Episode seed = operator index.
* construction and lab (paper study 2, Jackal): 7 operators each
  (``sample_operators(14, seed=1)``, first 7 construction, last 7 lab; episode
  seeds 100 + index so the randomised layout differs per operator); manual and
  qp with ``Disturbance(delay_range_s=(0.5, 1.5), visual_delay_range_s=(0.5, 1.5),
  drift_rad_per_s=0.1)`` (paper: 0.5-1.5 s of real delay on input and video).

Usage::

    python benchmarks/bench_operators.py [--operators 12] [--jobs 2] [--dynamic-operators 7] [--seed 0]
                                         [--only doorway/qp/delay]

Writes ``out/benchmarks/bench_operators.json`` (``--out`` to change; the committed numbers are
``benchmarks/results/bench_operators.json``).
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from bsc_qp.sim.operators import OperatorParams, sample_operators
from bsc_qp.sim.runner import Disturbance, run_episode

#: Default output folder (git-ignored); the committed numbers the README quotes are in benchmarks/results/,
#: refreshed only on purpose with --out benchmarks/results/...
OUT = Path(__file__).resolve().parents[1] / "out" / "benchmarks"

DOORWAY_CONDITIONS: tuple[tuple[str, Disturbance], ...] = (
    ("none", Disturbance()),
    ("delay_0.5", Disturbance(delay_s=0.5)),
    ("delay_1.0", Disturbance(delay_s=1.0)),
    ("delay_2.0", Disturbance(delay_s=2.0)),
    ("drift_0.1", Disturbance(drift_rad_per_s=0.1)),
    ("drift_0.3", Disturbance(drift_rad_per_s=0.3)),
    ("drift_0.5", Disturbance(drift_rad_per_s=0.5)),
)
DYNAMIC_DISTURBANCE = Disturbance(delay_range_s=(0.5, 1.5), visual_delay_range_s=(0.5, 1.5), drift_rad_per_s=0.1)


def sign_changes_per_s(w: np.ndarray, duration_s: float, hysteresis: float = 0.05) -> float:
    """Yaw-rate sign changes per second, ignoring |w| below ``hysteresis`` [rad/s]."""
    last = 0
    count = 0
    for x in np.asarray(w, dtype=float):
        s = 1 if x > hysteresis else (-1 if x < -hysteresis else 0)
        if s != 0:
            if last != 0 and s != last:
                count += 1
            last = s
    return count / max(duration_s, 1e-9)


def _job(spec: tuple[str, str, str, Disturbance, int, OperatorParams, int]) -> dict[str, Any]:
    scenario, controller, condition, dist, op_index, params, seed = spec
    t0 = time.perf_counter()
    rec = run_episode(scenario, controller, operator=params, disturbance=dist, seed=seed)
    wall = time.perf_counter() - t0
    m = rec.metrics
    return {
        "scenario": scenario,
        "controller": controller,
        "condition": condition,
        "operator": op_index,
        "seed": seed,
        "success": bool(m["success"]),
        "time_s": float(m["time_s"]),
        "distance_m": float(m["distance_m"]),
        "collisions": int(m["collisions"]),
        "robot_at_fault_collisions": int(m["robot_at_fault_collisions"]),
        "op_sign_changes_per_s": sign_changes_per_s(rec.series["op_sent_w"], float(m["time_s"])),
        "wall_s": wall,
    }


def build_specs(
    n_ops: int, n_dyn: int, seed: int = 0
) -> list[tuple[str, str, str, Disturbance, int, OperatorParams, int]]:
    """All episodes of the benchmark (population seeds ``seed`` for doorway, ``seed + 1`` for construction/lab)."""
    specs = []
    for i, params in enumerate(sample_operators(n_ops, seed=seed)):
        specs.append(("doorway", "manual", "none", Disturbance(), i, params, i))
        for ctrl in ("qp", "linear"):
            for name, dist in DOORWAY_CONDITIONS:
                specs.append(("doorway", ctrl, name, dist, i, params, i))
    dyn = sample_operators(2 * n_dyn, seed=seed + 1)
    for j, scen in enumerate(("construction", "lab")):
        for i in range(n_dyn):
            idx = j * n_dyn + i
            for ctrl in ("manual", "qp"):
                cond = "delay_range+visual+drift_0.1"
                specs.append((scen, ctrl, cond, DYNAMIC_DISTURBANCE, idx, dyn[idx], 100 + idx))
    return specs


def summarise(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One summary row per (scenario, controller, condition), in first-seen order."""
    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["scenario"], r["controller"], r["condition"]), []).append(r)
    out = []
    for (scen, ctrl, cond), rs in groups.items():
        ok = [r for r in rs if r["success"]]
        out.append({
            "scenario": scen,
            "controller": ctrl,
            "condition": cond,
            "n": len(rs),
            "success_rate": len(ok) / len(rs),
            "median_time_s": statistics.median(r["time_s"] for r in ok) if ok else float("nan"),
            "median_distance_m": statistics.median(r["distance_m"] for r in ok) if ok else float("nan"),
            "collisions": sum(r["collisions"] for r in rs),
            "robot_at_fault_collisions": sum(r["robot_at_fault_collisions"] for r in rs),
            "median_sign_changes_per_s": statistics.median(r["op_sign_changes_per_s"] for r in rs),
            "failed_operators": [r["operator"] for r in rs if not r["success"]],
        })
    return out


def main(argv: list[str] | None = None) -> dict[str, Any]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--operators", type=int, default=12, help="doorway operators (paper: 12)")
    ap.add_argument("--dynamic-operators", type=int, default=7, help="operators per construction/lab (paper: 7)")
    ap.add_argument("--seed", type=int, default=0, help="population seed (doorway; +1 for construction/lab)")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes")
    ap.add_argument("--only", default="", help="run only groups whose 'scenario/controller/condition' contains this")
    ap.add_argument("--out", type=Path, default=OUT / "bench_operators.json")
    args = ap.parse_args(argv)

    specs = build_specs(args.operators, args.dynamic_operators, args.seed)
    if args.only:
        specs = [sp for sp in specs if args.only in f"{sp[0]}/{sp[1]}/{sp[2]}"]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        rows = list(pool.map(_job, specs, chunksize=1))
    wall = time.perf_counter() - t0
    summary = summarise(rows)
    sim_total = sum(r["time_s"] for r in rows)
    cpu_total = sum(r["wall_s"] for r in rows)

    hdr = f"{'scenario':<13}{'ctrl':<8}{'condition':<30}{'n':>3}{'succ':>7}{'t_med':>8}{'d_med':>7}"
    hdr += f"{'coll':>6}{'fault':>6}{'osc/s':>7}  failed"
    print(hdr)
    for s in summary:
        print(
            f"{s['scenario']:<13}{s['controller']:<8}{s['condition']:<30}{s['n']:>3}{100 * s['success_rate']:>6.0f}%"
            f"{s['median_time_s']:>8.1f}{s['median_distance_m']:>7.2f}{s['collisions']:>6}"
            f"{s['robot_at_fault_collisions']:>6}{s['median_sign_changes_per_s']:>7.2f}  {s['failed_operators']}"
        )
    print(f"{len(rows)} episodes, {wall:.0f} s wall with {args.jobs} jobs; "
          f"realtime factor per worker {sim_total / max(cpu_total, 1e-9):.0f}x")
    result = {
        "command": "python benchmarks/bench_operators.py " + " ".join(sys.argv[1:] if argv is None else argv),
        "python": platform.python_version(),
        "machine": platform.machine(),
        "wall_s": round(wall, 1),
        "realtime_factor": round(sim_total / max(cpu_total, 1e-9), 1),
        "summary": [{k: (None if isinstance(v, float) and v != v else v) for k, v in s.items()} for s in summary],
        "episodes": rows,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1))
    return result


if __name__ == "__main__":
    main()
