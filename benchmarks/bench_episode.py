"""Episode throughput: realtime factor and per-stage cost of one simulated tick.

Runs doorway episodes (qp controller, DWA agent, laser scanner, simulated
operator, 20 Hz control / 100 Hz physics) and reports

* realtime factor = simulated seconds / wall seconds, median over episodes
  (target >= 50x), after one uncounted warm-up episode (imports, backend set-up);
* per-stage mean cost per control tick [us]: physics (5 substeps, people,
  clearance query), scanner, DWA, operator (+ latency channel), controller,
  other (odometry, visual delay, bookkeeping);
* set-up time per episode outside the ticks (world, agent, controller construction);
* the scanner backends compared (numpy ray cast vs pymunk segment queries).

Usage::

    python benchmarks/bench_episode.py [--episodes 5] [--scenario doorway] [--controller qp]

Writes ``out/benchmarks/bench_episode.json`` (``--out`` to change; the committed numbers are
``benchmarks/results/bench_episode.json``).
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time
import timeit
from pathlib import Path

import numpy as np

from bsc_qp.sim.runner import Disturbance, run_episode
from bsc_qp.sim.scenarios import build_layout, load_scenario
from bsc_qp.sim.sensors import LaserScanner, ScannerConfig
from bsc_qp.sim.world import World

#: Default output folder (git-ignored); the committed numbers the README quotes are in benchmarks/results/,
#: refreshed only on purpose with --out benchmarks/results/...
OUT = Path(__file__).resolve().parents[1] / "out" / "benchmarks"

STAGES = ("physics", "scanner", "dwa", "operator", "controller", "other")


def bench_scanner(beams: tuple[int, ...] = (90, 120, 180)) -> dict:
    """Best-of-7 time of one scan [us] per backend, beam count and scenario."""
    out: dict[str, dict[str, float]] = {}
    for name in ("doorway", "construction", "lab"):
        s = load_scenario(name)
        world = World(build_layout(s, np.random.default_rng(0)), s.robot_model(), s.start)
        row = {}
        for backend in ("numpy", "pymunk"):
            for n in beams:
                sc = LaserScanner(world, ScannerConfig(beam_count=n, backend=backend))
                best = min(timeit.repeat(lambda sc=sc, s=s: sc.ranges(s.start), number=50, repeat=7)) / 50
                row[f"{backend}_{n}_us"] = round(best * 1e6, 1)
        out[name] = row
    return out


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=5)
    ap.add_argument("--scenario", default="doorway")
    ap.add_argument("--controller", default="qp")
    ap.add_argument("--delay", type=float, default=0.0)
    ap.add_argument("--drift", type=float, default=0.0)
    ap.add_argument("--out", type=Path, default=OUT / "bench_episode.json")
    args = ap.parse_args(argv)

    # warm-up (imports, backend set-up, first-call caches): not counted
    run_episode(args.scenario, args.controller, seed=10_000, record_series=False)
    episodes = []
    total: dict[str, float] = {}
    for seed in range(args.episodes):
        prof: dict[str, float] = {}
        t0 = time.perf_counter()
        rec = run_episode(args.scenario, args.controller, seed=seed, record_series=False, profile=prof,
                          disturbance=Disturbance(delay_s=args.delay, drift_rad_per_s=args.drift))
        wall = time.perf_counter() - t0
        sim = rec.metrics["time_s"]
        ticks = prof["ticks"]
        episodes.append({
            "seed": seed, "sim_s": sim, "wall_s": round(wall, 4), "realtime_factor": round(sim / wall, 2),
            "success": rec.metrics["success"], "ticks": int(ticks),
            "outside_ticks_s": round(wall - sum(prof[k] for k in STAGES), 4),
            "per_tick_us": {k: round(prof[k] / ticks * 1e6, 1) for k in STAGES},
        })
        for k in (*STAGES, "ticks"):
            total[k] = total.get(k, 0.0) + prof[k]
    rtf = [e["realtime_factor"] for e in episodes]
    per_stage = {k: round(total[k] / total["ticks"] * 1e6, 1) for k in STAGES}
    result = {
        "scenario": args.scenario,
        "controller": args.controller,
        "control_hz": 20.0,
        "physics_hz": 100.0,
        "episodes": episodes,
        "realtime_factor_median": statistics.median(rtf),
        "realtime_factor_min": min(rtf),
        "per_stage_us_per_tick": per_stage,
        "tick_total_us": round(sum(per_stage.values()), 1),
        "scanner_backends_us": bench_scanner(),
        "machine": {"python": platform.python_version(), "processor": platform.processor() or platform.machine()},
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1))
    print(f"{args.scenario}/{args.controller}: realtime factor median {result['realtime_factor_median']:.1f}x "
          f"(min {result['realtime_factor_min']:.1f}x) over {len(episodes)} episodes")
    print("per tick [us]: " + "  ".join(f"{k} {v:.0f}" for k, v in per_stage.items())
          + f"  total {result['tick_total_us']:.0f}")
    for name, row in result["scanner_backends_us"].items():
        print(f"scanner {name}: " + "  ".join(f"{k} {v:.0f}" for k, v in row.items()))
    print(f"written to {args.out}")
    return result


if __name__ == "__main__":
    main()
