"""Cost of :meth:`HeadingDriftEstimator.update`, per tick, at the matching rate and between matches.

Inputs: the simulator's lab scenario (its walls; people left out, they do not change the cost),
the default 120-beam scanner with 1 cm noise, a scripted drive along the lab's route at 0.8 m/s,
and gyro-bias odometry at 0.3 rad/s. The scans are computed first; then ``--batches`` batches,
each a fresh estimator over the same ticks, with the standalone matcher pieces (``prepare`` and
``match`` of one scan pair) timed in between, so all three are measured interleaved under the same
machine load. Reports, per kind, the median and p99 over all batches, and the quietest batch's
median with the spread of batch medians (the machine is shared: quote the quietest). Writes
``bench_drift_estimator.json`` into ``--out`` (default ``out/benchmarks/``, git-ignored; the committed
numbers are in ``benchmarks/results/``, refreshed with ``--out benchmarks/results``).

    python benchmarks/bench_drift_estimator.py [--batches 7] [--seconds 30]

``--episodes`` instead measures what the compensation does in closed loop: the lab under the
paper's second study's faults (0.5-1.5 s input and visual delay) and 0.1 rad/s gyro-bias drift,
``Episode(..., pose_filter=DriftCompensation(...))`` against off, on held-out seeds (201, 202, ...; not
used to tune anything), for ``qp`` and ``qp:adaptive``. Reports success, time, stall, robot-at-fault
collisions, the navigation pose's worst position error against the truth, and the final bias
estimate against the true bias; writes ``drift_compensation.json`` (into ``--out``) and a
picture ``drift_compensation.png``.

    python benchmarks/bench_drift_estimator.py --episodes 8 [--drift-model frame-rotation]
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import shlex
import sys
import time
from pathlib import Path

import numpy as np

from bsc_qp import Pose2D
from bsc_qp.estimation import DriftCompensation, HeadingDriftEstimator, ScanMatcher
from bsc_qp.sim.disturbances import GyroBiasDrift
from bsc_qp.sim.scenarios import build_layout, load_scenario
from bsc_qp.sim.sensors import LaserScanner
from bsc_qp.sim.world import World

#: Output folder: out/benchmarks/ (git-ignored) unless --out DIR; the committed numbers are in benchmarks/results/
#: and change only with --out benchmarks/results.
RESULTS = Path(__file__).resolve().parents[1] / "out" / "benchmarks"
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


def one_episode(controller: str, seed: int, on: bool, drift: float, model: str) -> dict:
    """One lab episode; metrics plus the navigation pose's error and the estimate per tick."""
    from bsc_qp.sim import Disturbance
    from bsc_qp.sim.episode import Episode

    dist = Disturbance(drift_rad_per_s=drift, delay_range_s=(0.5, 1.5), visual_delay_range_s=(0.5, 1.5),
                       drift_model=model)
    comp = DriftCompensation(odometry_model=model, keep_history=True) if on else None
    ep = Episode("lab", controller, disturbance=dist, seed=seed, pose_filter=comp)
    t, err = [], []
    while not ep.finished:
        tick = ep.tick()
        nav = ep.loop.pose(tick.t) if comp is not None else tick.odom_pose
        t.append(tick.t)
        err.append(math.hypot(nav.x - tick.true_pose.x, nav.y - tick.true_pose.y))
    m = ep.record().metrics
    out = {"controller": controller, "seed": seed, "compensation": on, "success": bool(m["success"]),
           "time_s": float(m["time_s"]), "stalled_s": float(m["stalled_s"]),
           "robot_at_fault_collisions": int(m["robot_at_fault_collisions"]),
           "max_pose_error_m": float(max(err)), "t": t, "pose_error_m": err}
    if comp is not None:
        out.update({f"est_{k}": v for k, v in comp.summary().items()})
        out["bias_series"] = comp.history["bias_rad_per_s"]
        out["bias_std_series"] = comp.history["bias_std_rad_per_s"]
    return out


def episodes(n: int, drift: float = 0.1, model: str = "gyro-bias", command: str = "") -> None:
    """Closed-loop comparison, compensation on vs off (see the module docstring); ``command`` is recorded."""
    seeds = [201 + i for i in range(n)]
    runs = []
    for controller in ("qp", "qp:adaptive+deflection"):
        for seed in seeds:
            for on in (False, True):
                r = one_episode(controller, seed, on, drift, model)
                runs.append(r)
                est = f" bias {r['est_bias_rad_per_s']:+.4f}+-{r['est_bias_std_rad_per_s']:.4f}" if on else ""
                print(f"{controller:<12} seed {seed} comp {'on ' if on else 'off'}: success {r['success']!s:<5} "
                      f"time {r['time_s']:6.1f} s stall {r['stalled_s']:5.1f} s at-fault "
                      f"{r['robot_at_fault_collisions']} max pose err {r['max_pose_error_m']:5.2f} m{est}", flush=True)
    table = {}
    for controller in ("qp", "qp:adaptive+deflection"):
        for on in (False, True):
            rs = [r for r in runs if r["controller"] == controller and r["compensation"] == on]
            table[f"{controller} comp={'on' if on else 'off'}"] = {
                "success": sum(r["success"] for r in rs), "runs": len(rs),
                "median_time_s": float(np.median([r["time_s"] for r in rs])),
                "median_stalled_s": float(np.median([r["stalled_s"] for r in rs])),
                "runs_with_stall": sum(r["stalled_s"] > 0 for r in rs),
                "robot_at_fault_collisions": sum(r["robot_at_fault_collisions"] for r in rs),
                "median_max_pose_error_m": float(np.median([r["max_pose_error_m"] for r in rs])),
            }
    on_runs = [r for r in runs if r["compensation"]]
    errs = np.array([r["est_bias_rad_per_s"] - drift for r in on_runs])
    print(f"\n{'condition':<24}{'success':>9}{'med time s':>12}{'med stall s':>13}{'stalled':>9}{'at-fault':>10}"
          f"{'med max pose err m':>20}")
    for k, v in table.items():
        print(f"{k:<24}{v['success']:>5}/{v['runs']:<3}{v['median_time_s']:>12.1f}{v['median_stalled_s']:>13.1f}"
              f"{v['runs_with_stall']:>9}{v['robot_at_fault_collisions']:>10}{v['median_max_pose_error_m']:>20.2f}")
    print(f"final bias estimate - true ({drift} rad/s) over {len(errs)} runs: median {np.median(errs):+.4f}, "
          f"max |err| {np.max(np.abs(errs)):.4f} rad/s")
    RESULTS.mkdir(parents=True, exist_ok=True)
    slim = [{k: v for k, v in r.items() if not isinstance(v, list)} for r in runs]
    stem = "drift_compensation" if model == "gyro-bias" else f"drift_compensation_{model}"
    (RESULTS / f"{stem}.json").write_text(json.dumps(
        {"command": command, "meta": {"scenario": "lab", "drift_rad_per_s": drift, "drift_model": model,
                  "delay_range_s": [0.5, 1.5], "visual_delay_range_s": [0.5, 1.5], "seeds": seeds},
         "table": table, "runs": slim}, indent=2))
    plot(runs, drift, model, RESULTS / f"{stem}.png")


def plot(runs: list[dict], drift: float, model: str, path: Path) -> None:
    """Bias estimate vs time (every run), navigation pose error on vs off, time on vs off per seed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 3, figsize=(15, 4.2))
    for r in runs:
        if r["compensation"]:
            ax[0].plot(r["t"], r["bias_series"], lw=0.8, color="tab:blue", alpha=0.6)
    ax[0].axhline(drift, color="k", ls="--", lw=1, label=f"true bias {drift} rad/s")
    ax[0].set(xlabel="t [s]", ylabel="bias estimate [rad/s]", title="Estimated gyro bias (every run)",
              ylim=(drift - 0.05, drift + 0.05))
    ax[0].legend()
    for r in runs:
        if r["controller"] == "qp":
            ax[1].plot(r["t"], r["pose_error_m"], lw=0.8, color="tab:green" if r["compensation"] else "tab:red",
                       alpha=0.7)
    ax[1].plot([], [], color="tab:red", label="raw odometry (off)")
    ax[1].plot([], [], color="tab:green", label="corrected (on)")
    ax[1].set(xlabel="t [s]", ylabel="|nav pose - true| [m]", title="Position error of the pose the robot uses (qp)",
              yscale="log", ylim=(1e-3, 20.0))
    ax[1].legend()
    for i, controller in enumerate(("qp", "qp:adaptive+deflection")):
        off = [r["time_s"] for r in runs if r["controller"] == controller and not r["compensation"]]
        on = [r["time_s"] for r in runs if r["controller"] == controller and r["compensation"]]
        ax[2].scatter(off, on, label=controller, marker="o" if i == 0 else "s")
    lim = max(r["time_s"] for r in runs) * 1.05
    ax[2].plot([0, lim], [0, lim], "k--", lw=1)
    ax[2].set(xlabel="time, compensation off [s]", ylabel="time, compensation on [s]",
              title="Episode time per seed (below the line: faster)", xlim=(0, lim), ylim=(0, lim))
    ax[2].legend()
    fig.suptitle(f"Lab, 0.5-1.5 s input and visual delay, {model} drift: drift compensation on vs off")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    global RESULTS
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batches", type=int, default=7)
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--episodes", type=int, default=0, help="closed-loop on/off comparison over N seeds instead")
    ap.add_argument("--drift-model", default="gyro-bias", choices=("gyro-bias", "frame-rotation"))
    ap.add_argument("--out", type=Path, default=RESULTS, help="output folder (committed numbers: benchmarks/results)")
    args = ap.parse_args()
    RESULTS = args.out
    command = "python benchmarks/bench_drift_estimator.py " + shlex.join(sys.argv[1:])
    if args.episodes > 0:
        episodes(args.episodes, model=args.drift_model, command=command)
        return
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
    RESULTS.mkdir(parents=True, exist_ok=True)
    meta = {"python": platform.python_version(), "machine": platform.machine(), "batches": args.batches,
            "seconds": args.seconds, "scan_points_median": float(np.median([len(p) for _, p, _ in inputs]))}
    out = {"command": command, "meta": meta, "results": rows, "match_over_predict": ratio,
           "bias_end_rad_per_s": bias_end[0]}
    (RESULTS / "bench_drift_estimator.json").write_text(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
