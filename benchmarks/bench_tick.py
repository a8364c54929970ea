"""Per-tick time of ``step`` (input to command), every backend and the linear blend, in one run.

Inputs change every tick (a robot driving past 16 obstacle points whose
positions move, operator and agent commands that wander), so no backend can
coast on an unchanged problem. Reports median and p99 [us] over N ticks and
the ratio of each median to the linear blend's, prints a table and writes
``out/benchmarks/bench_tick.json`` (``--out`` to change).

    python benchmarks/bench_tick.py [--ticks 10000]
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import time
from pathlib import Path

import numpy as np

from bsc_qp import BlendedQPController, DifferentialDrive, LinearBlendController, Pose2D, Twist, available_backends

#: Default output folder (git-ignored); the committed numbers the README quotes are in benchmarks/results/,
#: refreshed only on purpose with --out benchmarks/results/...
OUT = Path(__file__).resolve().parents[1] / "out" / "benchmarks"


def make_inputs(n: int, seed: int = 0) -> list[tuple]:
    rng = np.random.default_rng(seed)
    out = []
    base = np.column_stack((np.linspace(0.4, 2.0, 16), np.tile([-0.5, 0.5], 8)))
    for k in range(n):
        t = 0.05 * k
        pose = Pose2D(0.02 * k % 10.0, 0.3 * math.sin(0.1 * t), 0.4 * math.sin(0.05 * t))
        op = Twist(0.5 + 0.2 * math.sin(0.3 * t), 0.8 * math.sin(0.7 * t))
        ag = Twist(0.45 + 0.1 * math.cos(0.2 * t), -0.5 * math.sin(0.4 * t))
        obs = base + rng.normal(0.0, 0.05, base.shape)
        out.append((pose, op, ag, (8.0, 1.0), obs, 0.05))
    return out


def time_controller(ctrl, inputs) -> tuple[np.ndarray, int]:
    """Wall time of each ``step`` [s] and the number of fallbacks."""
    times = np.empty(len(inputs))
    fallbacks = 0
    step = ctrl.step
    for i, (pose, op, ag, goal, obs, dt) in enumerate(inputs):
        t0 = time.perf_counter()
        res = step(pose, op, ag, goal, obs, dt)
        times[i] = time.perf_counter() - t0
        fallbacks += res.fallback
    return times, fallbacks


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=10000)
    ap.add_argument("--out", type=Path, default=OUT / "bench_tick.json", help="result file")
    args = ap.parse_args()
    robot = DifferentialDrive.turtlebot2()
    inputs = make_inputs(args.ticks)
    warm = inputs[:200]
    rows = {}
    candidates = [("linear", lambda: LinearBlendController(robot))]
    for be in available_backends():
        candidates.append((f"qp[{be}]", lambda be=be: BlendedQPController(robot, backend=be)))
    for name, make in candidates:
        ctrl = make()
        time_controller(ctrl, warm)
        n = len(inputs) if not name.startswith("qp[qpsolvers") else min(len(inputs), 2000)
        ctrl.reset()
        t, fb = time_controller(ctrl, inputs[:n])
        t *= 1e6
        rows[name] = {
            "ticks": n,
            "median_us": float(np.median(t)),
            "p99_us": float(np.percentile(t, 99)),
            "fallbacks": fb,
        }
    base = rows["linear"]["median_us"]
    print(f"{'controller':<24}{'ticks':>8}{'median us':>12}{'p99 us':>10}{'x linear':>10}{'fallbacks':>11}")
    for name, r in rows.items():
        r["ratio_to_linear"] = r["median_us"] / base
        print(
            f"{name:<24}{r['ticks']:>8}{r['median_us']:>12.1f}{r['p99_us']:>10.1f}"
            f"{r['ratio_to_linear']:>10.1f}{r['fallbacks']:>11}"
        )
    meta = {"python": platform.python_version(), "machine": platform.machine(), "obstacle_points": 16}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"meta": meta, "results": rows}, indent=2))


if __name__ == "__main__":
    main()
