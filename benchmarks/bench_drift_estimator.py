"""Cost of :meth:`HeadingDriftEstimator.update`, per tick, at the matching rate and between matches.

Inputs: the simulator's lab scenario (its walls; people left out, they do not change the cost),
the default 120-beam scanner with 1 cm noise, a scripted drive along the lab's route at 0.8 m/s,
and gyro-bias odometry at 0.3 rad/s. The scans are computed first; then ``--batches`` batches,
each a fresh estimator over the same ticks, with the standalone matcher pieces (``prepare`` and
``match`` of one scan pair) timed in between, so all three are measured interleaved under the same
machine load. Reports, per kind, the median and p99 over all batches, and the quietest batch's
median with the spread of batch medians (the machine is shared: quote the quietest). Writes
``benchmarks/results/bench_drift_estimator.json``.

    python benchmarks/bench_drift_estimator.py [--batches 7] [--seconds 30]
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import time
from pathlib import Path

import numpy as np

from bsc_qp import Pose2D
from bsc_qp.drift_estimator import HeadingDriftEstimator, ScanMatcher
from bsc_qp.sim.disturbances import GyroBiasDrift
from bsc_qp.sim.scenarios import build_layout, load_scenario
from bsc_qp.sim.sensors import LaserScanner
from bsc_qp.sim.world import World

RESULTS = Path(__file__).parent / "results"
DT = 0.05


def make_inputs(seconds: float, seed: int = 0) -> list[tuple[Pose2D, np.ndarray, float]]:
    """(odometry pose, scan points in the robot frame, t) per tick along the lab's route."""
    scen = load_scenario("lab")
    layout = build_layout(scen, np.random.default_rng(seed))
    world = World(layout, scen.robot_model(), scen.start)
    laser = LaserScanner(world)
    rng = np.random.default_rng(seed + 1)
    drift = GyroBiasDrift(0.3, scen.start)
    x, y, th = scen.start.x, scen.start.y, scen.start.theta
    route = list(scen.route)
    out = []
    for k in range(int(round(seconds / DT))):
        t = k * DT
        true = Pose2D(x, y, th)
        out.append((drift.apply(true, t), laser.scan(true, rng), t))
        if route and math.hypot(route[0][0] - x, route[0][1] - y) < 0.5:
            route.pop(0)
        gx, gy = route[0] if route else (x + math.cos(th), y + math.sin(th))
        w = max(-1.5, min(1.5, 2.0 * math.remainder(math.atan2(gy - y, gx - x) - th, 2 * math.pi)))
        v = 0.8 if route else 0.0
        x, y, th = x + v * DT * math.cos(th), y + v * DT * math.sin(th), th + w * DT
    return out


def one_batch(inputs) -> dict[str, list[float]]:
    est = HeadingDriftEstimator()
    times: dict[str, list[float]] = {"update_match": [], "update_predict": []}
    clock = time.perf_counter
    for odom, pts, t in inputs:
        t0 = clock()
        up = est.update(odom, pts, t)
        dt = clock() - t0
        key = "update_match" if up.status in ("matched", "rejected") else "update_predict"
        times[key].append(dt)
    times["bias_end"] = [est.bias_rad_per_s]
    return times


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batches", type=int, default=7)
    ap.add_argument("--seconds", type=float, default=30.0)
    args = ap.parse_args()
    inputs = make_inputs(args.seconds)
    matcher = ScanMatcher()
    pairs = [(inputs[k][1], inputs[k + 10][1]) for k in range(0, len(inputs) - 10, 10)]
    one_batch(inputs[:100])  # warm up
    kinds = ("update_match", "update_predict", "prepare", "match")
    samples: dict[str, list[np.ndarray]] = {k: [] for k in kinds}
    bias_end = []
    for _ in range(args.batches):
        b = one_batch(inputs)
        samples["update_match"].append(np.asarray(b["update_match"]))
        samples["update_predict"].append(np.asarray(b["update_predict"]))
        bias_end.append(b["bias_end"][0])
        prep, mat = [], []
        for ref_pts, cur_pts in pairs:
            t0 = time.perf_counter()
            ref = matcher.prepare(ref_pts)
            t1 = time.perf_counter()
            if ref is not None:
                matcher.match(ref, cur_pts, (0.4, 0.0, 0.0))
            t2 = time.perf_counter()
            prep.append(t1 - t0)
            mat.append(t2 - t1)
        samples["prepare"].append(np.asarray(prep))
        samples["match"].append(np.asarray(mat))
    rows = {}
    print(f"{'kind':<16}{'n':>7}{'median us':>11}{'p99 us':>9}{'quietest batch':>16}{'batch spread':>14}")
    for k in kinds:
        allv = np.concatenate(samples[k]) * 1e6
        meds = np.array([np.median(s) * 1e6 for s in samples[k]])
        rows[k] = {"n": int(allv.size), "median_us": float(np.median(allv)),
                   "p99_us": float(np.percentile(allv, 99)), "quietest_batch_median_us": float(meds.min()),
                   "batch_median_spread_us": float(meds.max() - meds.min())}
        r = rows[k]
        print(f"{k:<16}{r['n']:>7}{r['median_us']:>11.1f}{r['p99_us']:>9.1f}{r['quietest_batch_median_us']:>16.1f}"
              f"{r['batch_median_spread_us']:>14.1f}")
    ratio = rows["update_match"]["median_us"] / rows["update_predict"]["median_us"]
    print(f"match tick / predict tick (medians): {ratio:.1f}x; bias estimate at the end {bias_end[0]:+.4f} rad/s "
          f"(true +0.3000)")
    RESULTS.mkdir(exist_ok=True)
    meta = {"python": platform.python_version(), "machine": platform.machine(), "batches": args.batches,
            "seconds": args.seconds, "scan_points_median": float(np.median([len(p) for _, p, _ in inputs]))}
    out = {"meta": meta, "results": rows, "match_over_predict": ratio, "bias_end_rad_per_s": bias_end[0]}
    (RESULTS / "bench_drift_estimator.json").write_text(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
