"""Episode throughput: realtime factor and per-stage cost of one simulated tick.

Runs doorway episodes (qp controller, DWA agent, laser scanner, simulated
operator, 20 Hz control / 100 Hz physics) in ``--batches`` batches of
``--episodes`` episodes (seeds 0..N-1, each batch in a rotated seed order, so
slow minutes of a shared machine spread over all seeds), after one uncounted
warm-up episode (imports, backend set-up), and reports

* realtime factor = simulated seconds / wall seconds: the median over all
  episodes, per batch (sum over its episodes), the **quietest batch** (the
  fastest: least disturbed by other processes) and the spread over batches
  (slowest / quietest);
* per-stage cost per control tick [us] of the quietest batch and the median
  over batches: physics (5 substeps, people, clearance query), scanner, DWA,
  operator (+ latency channel), controller, other (odometry, visual delay,
  bookkeeping);
* set-up time per episode outside the ticks (world, agent, controller construction);
* the scanner backends compared (numpy ray cast vs pymunk segment queries).

Measured on the 2-core dev machine (shared with other jobs), doorway / qp, 7 batches of 5
(``benchmarks/results/bench_episode.json``): 87.5x real time in the quietest batch
(83.1-87.5x over batches); per tick DWA 221 us, controller 116, scanner 88,
operator 66, physics 46, other 16. Before the issue-12 speed-up the same run gave
~44x in its quietest batch (interleaved with this code in a loaded minute; ~49x in one quiet run, issue 12);
by CPU time the tick went from ~700 to ~530 us (``benchmarks/results/episode_profile.md``).

Usage::

    python benchmarks/bench_episode.py [--episodes 5] [--batches 5] [--scenario doorway] [--controller qp]

Writes ``out/benchmarks/bench_episode.json`` (``--out`` to change; the committed numbers are
``benchmarks/results/bench_episode.json``).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shlex
import statistics
import sys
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


def _episode(scenario: str, controller: str, seed: int, disturbance: Disturbance) -> dict:
    """One timed episode: wall and simulated time, ticks and the per-stage wall times [s]."""
    prof: dict[str, float] = {}
    t0 = time.perf_counter()
    rec = run_episode(scenario, controller, seed=seed, record_series=False, profile=prof, disturbance=disturbance)
    wall = time.perf_counter() - t0
    return {"seed": seed, "wall_s": wall, "sim_s": rec.metrics["time_s"], "success": rec.metrics["success"],
            "ticks": int(prof["ticks"]), "stages_s": {k: prof[k] for k in STAGES}}


def _per_tick_us(eps: list[dict]) -> dict[str, float]:
    ticks = sum(e["ticks"] for e in eps)
    return {k: round(sum(e["stages_s"][k] for e in eps) / ticks * 1e6, 1) for k in STAGES}


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=5)
    ap.add_argument("--batches", type=int, default=5)
    ap.add_argument("--scenario", default="doorway")
    ap.add_argument("--controller", default="qp")
    ap.add_argument("--delay", type=float, default=0.0)
    ap.add_argument("--drift", type=float, default=0.0)
    ap.add_argument("--no-scanner-backends", action="store_true", help="skip the scanner backend comparison")
    ap.add_argument("--out", type=Path, default=OUT / "bench_episode.json")
    args = ap.parse_args(argv)
    dist = Disturbance(delay_s=args.delay, drift_rad_per_s=args.drift)

    # warm-up (imports, backend set-up, first-call caches): not counted
    run_episode(args.scenario, args.controller, seed=10_000, record_series=False)
    batches = []
    for b in range(args.batches):
        seeds = [(b + i) % args.episodes for i in range(args.episodes)]  # rotated: interleaves seeds and minutes
        eps = [_episode(args.scenario, args.controller, seed, dist) for seed in seeds]
        wall, sim = sum(e["wall_s"] for e in eps), sum(e["sim_s"] for e in eps)
        batches.append({"batch": b, "seeds": seeds, "realtime_factor": round(sim / wall, 2), "wall_s": round(wall, 4),
                        "per_stage_us_per_tick": _per_tick_us(eps),
                        "outside_ticks_s_per_episode": round(
                            sum(e["wall_s"] - sum(e["stages_s"].values()) for e in eps) / len(eps), 4),
                        "episodes": [{"seed": e["seed"], "sim_s": e["sim_s"], "wall_s": round(e["wall_s"], 4),
                                      "realtime_factor": round(e["sim_s"] / e["wall_s"], 2),
                                      "success": e["success"], "ticks": e["ticks"]} for e in eps]})
        print(f"batch {b}: {batches[-1]['realtime_factor']:.1f}x", flush=True)
    rtf_all = [e["realtime_factor"] for bt in batches for e in bt["episodes"]]
    rtf_batch = [bt["realtime_factor"] for bt in batches]
    quiet = max(batches, key=lambda bt: bt["realtime_factor"])
    per_stage_median = {k: round(statistics.median(bt["per_stage_us_per_tick"][k] for bt in batches), 1)
                        for k in STAGES}
    result = {
        "command": "python benchmarks/bench_episode.py " + shlex.join(sys.argv[1:] if argv is None else argv),
        "scenario": args.scenario,
        "controller": args.controller,
        "disturbance": {"delay_s": args.delay, "drift_rad_per_s": args.drift},
        "control_hz": 20.0,
        "physics_hz": 100.0,
        "batches": batches,
        "realtime_factor_median": statistics.median(rtf_all),
        "realtime_factor_min": min(rtf_all),
        "realtime_factor_batch_median": statistics.median(rtf_batch),
        "realtime_factor_quietest_batch": quiet["realtime_factor"],
        "realtime_factor_batch_spread": [min(rtf_batch), max(rtf_batch)],
        "per_stage_us_per_tick": quiet["per_stage_us_per_tick"],
        "per_stage_us_per_tick_median_over_batches": per_stage_median,
        "tick_total_us": round(sum(quiet["per_stage_us_per_tick"].values()), 1),
        "tick_total_us_median_over_batches": round(sum(per_stage_median.values()), 1),
        "machine": {"python": platform.python_version(), "processor": platform.processor() or platform.machine(),
                    "cpus": os.cpu_count(), "load_avg_1min_at_end": round(os.getloadavg()[0], 2)},
    }
    if not args.no_scanner_backends:
        result["scanner_backends_us"] = bench_scanner()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1))
    print(f"{args.scenario}/{args.controller}: realtime factor, quietest batch {quiet['realtime_factor']:.1f}x, "
          f"median over batches {result['realtime_factor_batch_median']:.1f}x (spread {min(rtf_batch):.1f}-"
          f"{max(rtf_batch):.1f}x over {len(batches)} batches of {args.episodes}); median episode "
          f"{result['realtime_factor_median']:.1f}x")
    quiet_stages = quiet["per_stage_us_per_tick"].items()
    print("per tick [us], quietest batch: " + "  ".join(f"{k} {v:.0f}" for k, v in quiet_stages)
          + f"  total {result['tick_total_us']:.0f}")
    print("per tick [us], median over batches: " + "  ".join(f"{k} {v:.0f}" for k, v in per_stage_median.items())
          + f"  total {result['tick_total_us_median_over_batches']:.0f}")
    for name, row in result.get("scanner_backends_us", {}).items():
        print(f"scanner {name}: " + "  ".join(f"{k} {v:.0f}" for k, v in row.items()))
    print(f"written to {args.out}")
    return result


if __name__ == "__main__":
    main()
