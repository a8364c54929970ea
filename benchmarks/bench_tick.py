"""Per-tick time of ``step`` (input to command): the default QP, the QP with the speed-and-separation barrier
(``qp+ssm``) and the linear blend, for this checkout (compiled core kernels and the numpy references) and,
with ``--against DIR``, another checkout, all in one run.

Two input sets, every tick different (no backend can coast on an unchanged problem):

* ``scan180``: the ticks of a simulated lab episode (people walking) with a 180-beam all-round scan from the
  simulator's scanner (~175 points a tick), the odometry pose, the delivered operator command, the DWA agent's
  command, and each scan point's velocity (a person's, else zero) as a tracker would give it;
* ``points16``: 16 jittered obstacle points beside a robot driving a wavy line.

Each code version runs in its own worker process (this script with ``--worker``), which builds its controllers
once and then times the batches it is asked for:

* ``compiled``: this checkout, ``BSC_QP_KERNELS=auto`` (the core's C kernels when built);
* ``numpy``: this checkout, ``BSC_QP_KERNELS=numpy`` (the numpy references);
* ``old``: another version of the code on its own ``PYTHONPATH``: ``--against REV`` is a folder holding a
  checkout, or a git revision of this repository, which is extracted to a temporary folder (``git archive``;
  e.g. ``--against d9eac28``, main before issue 19's work).

Timing: ``--batches`` interleaved rounds; in each, every (input set, worker, controller) runs one batch of
``--ticks`` ticks, in an order rotated from round to round, so background load hits all of them alike. A batch's
figure is the median of its ticks' wall times (``perf_counter`` around ``step``). Quoted per (worker,
controller, input set): the quietest batch (lowest median), the spread of the batch medians, and that batch's
p99. Ratios: quietest against quietest, and the median of the same-round ratios. Every worker also returns the
SHA-256 of the commands it gave (the bytes of (v, w) per tick): the run stops if the compiled and numpy paths
differ, and records whether the other checkout's commands are the same.

It also prints (and stores, top rows) a cProfile of this checkout's QP tick on ``scan180``.

    python benchmarks/bench_tick.py [--ticks 1000] [--batches 9] [--against REV_OR_DIR] [--out FILE]

Writes ``out/benchmarks/bench_tick.json`` (``--out`` to change; the committed numbers are
``benchmarks/results/bench_tick.json``); the file records the command that made it.
"""

from __future__ import annotations

import argparse
import cProfile
import hashlib
import io
import json
import math
import os
import pickle
import platform
import pstats
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
#: Default output folder (git-ignored); the committed numbers are in benchmarks/results/, refreshed only on purpose
#: with --out benchmarks/results/...
OUT = ROOT / "out" / "benchmarks"
SETS = ("scan180", "points16")

Tick = dict


def scan_inputs(seed: int = 11) -> tuple[list[Tick], float]:
    """The ticks of one lab episode with a 180-beam scan; also the mean number of points."""
    from bsc_qp.sim import run_episode
    from bsc_qp.sim.scenarios import load_scenario
    from bsc_qp.sim.sensors import ScannerConfig, point_velocities

    goal = tuple(load_scenario("lab").goal)
    frames: list = []
    run_episode("lab", "qp", seed=seed, scanner=ScannerConfig(beam_count=180), observers=[frames.append])
    ticks = []
    for f in frames:
        ticks.append(dict(pose=f.odom_pose, operator=f.operator_received, autonomy=f.agent, goal=goal,
                          obstacles=f.scan_points, dt=f.dt, operator_age_s=f.operator_age_s,
                          obstacle_velocities=point_velocities(f.true_pose, f.scan_points, f.people_xy,
                                                               f.people_velocity, f.people_radius_m)))
    return ticks, float(np.mean([t["obstacles"].shape[0] for t in ticks]))


def points16_inputs(n: int, seed: int = 0) -> list[Tick]:
    """16 jittered points beside a robot driving a wavy line."""
    from bsc_qp import Pose2D, Twist

    rng = np.random.default_rng(seed)
    base = np.column_stack((np.linspace(0.4, 2.0, 16), np.tile([-0.5, 0.5], 8)))
    out = []
    for k in range(n):
        t = 0.05 * k
        out.append(dict(pose=Pose2D(0.02 * k % 10.0, 0.3 * math.sin(0.1 * t), 0.4 * math.sin(0.05 * t)),
                        operator=Twist(0.5 + 0.2 * math.sin(0.3 * t), 0.8 * math.sin(0.7 * t)),
                        autonomy=Twist(0.45 + 0.1 * math.cos(0.2 * t), -0.5 * math.sin(0.4 * t)),
                        goal=(8.0, 1.0), obstacles=base + rng.normal(0.0, 0.05, base.shape), dt=0.05))
    return out


def cycle(ticks: list[Tick], n: int) -> list[Tick]:
    """``n`` ticks, repeating the list when it is shorter."""
    return [ticks[i % len(ticks)] for i in range(n)]


# ----------------------------------------------------------------------------------------------- plain data
def to_plain(tick: Tick) -> dict[str, Any]:
    """A tick with its Pose2D and Twists as tuples (a worker of another checkout rebuilds them with its own)."""
    out = dict(tick)
    out["pose"] = (tick["pose"].x, tick["pose"].y, tick["pose"].theta)
    for key in ("operator", "autonomy"):
        tw = tick.get(key)
        out[key] = None if tw is None else (tw.v, tw.w, tw.vy)
    return out


def from_plain(tick: dict[str, Any]) -> Tick:
    """The inverse of :func:`to_plain`, with this process's bsc_qp types."""
    from bsc_qp import Pose2D, Twist

    out = dict(tick)
    out["pose"] = Pose2D(*tick["pose"])
    for key in ("operator", "autonomy"):
        if tick.get(key) is not None:
            out[key] = Twist(*tick[key])
    return out


# ----------------------------------------------------------------------------------------------- worker
def time_batch(ctrl: Any, ticks: list[Tick]) -> tuple[np.ndarray, int, str]:
    """Wall time of each ``step`` [us], the number of fallbacks and the SHA-256 of the commands given."""
    times = np.empty(len(ticks))
    commands = np.empty((len(ticks), 2))
    fallbacks = 0
    step, clock = ctrl.step, time.perf_counter
    ctrl.reset()
    for i, kw in enumerate(ticks):
        t0 = clock()
        res = step(**kw)
        times[i] = clock() - t0
        fallbacks += res.fallback
        commands[i] = (res.command.v, res.command.w)
    return times * 1e6, fallbacks, hashlib.sha256(commands.tobytes()).hexdigest()


def controllers() -> dict[str, Any]:
    """The controllers this process's bsc_qp has: qp, qp+ssm (when it exists), linear."""
    import bsc_qp
    from bsc_qp import BlendedQPController, DifferentialDrive, LinearBlendController

    robot = DifferentialDrive.turtlebot2()
    out = {"qp": BlendedQPController(robot)}
    if hasattr(bsc_qp, "SpeedSeparationBarrier"):
        out["qp+ssm"] = BlendedQPController(robot, obstacle_barrier=bsc_qp.SpeedSeparationBarrier())
    out["linear"] = LinearBlendController(robot)
    return out


def worker(inputs: Path) -> None:
    """Serve batch requests (JSON lines on stdin: set, controller, ticks) with one JSON line each on stdout."""
    plain = pickle.loads(inputs.read_bytes())
    sets = {name: [from_plain(t) for t in ticks] for name, ticks in plain.items()}
    ctrls = controllers()
    for ctrl in ctrls.values():  # warm up (DAQP workspace, caches)
        for ticks in sets.values():
            time_batch(ctrl, ticks[:200])
    import bsc_qp

    print(json.dumps({"controllers": list(ctrls), "bsc_qp": str(Path(bsc_qp.__file__).parent),
                      "kernels": os.environ.get("BSC_QP_KERNELS", "auto")}), flush=True)
    for line in sys.stdin:
        req = json.loads(line)
        t, fb, digest = time_batch(ctrls[req["controller"]], sets[req["set"]][: req["ticks"]])
        print(json.dumps({"median_us": float(np.median(t)), "p99_us": float(np.percentile(t, 99)),
                          "fallbacks": fb, "digest": digest}), flush=True)


class Worker:
    """One code version in its own process (see :func:`worker`)."""

    def __init__(self, name: str, where: Path, kernels: str | None, inputs: Path) -> None:
        env = dict(os.environ, PYTHONPATH=str(where), OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
        env.pop("BSC_QP_KERNELS", None)
        if kernels is not None:
            env["BSC_QP_KERNELS"] = kernels
        self.name = name
        self.proc = subprocess.Popen([sys.executable, __file__, "--worker", str(inputs)], env=env, cwd=str(where),
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        hello = self._read()
        self.controllers: list[str] = hello["controllers"]
        self.package: str = hello["bsc_qp"]
        if Path(self.package).resolve() != (where / "bsc_qp").resolve():
            raise SystemExit(f"worker {name} imported {self.package}, not {where / 'bsc_qp'}")

    def _read(self) -> dict[str, Any]:
        assert self.proc.stdout is not None
        line = self.proc.stdout.readline()
        if not line:
            raise SystemExit(f"worker {self.name} stopped (exit code {self.proc.wait()})")
        return json.loads(line)

    def batch(self, sname: str, cname: str, ticks: int) -> dict[str, Any]:
        assert self.proc.stdin is not None
        self.proc.stdin.write(json.dumps({"set": sname, "controller": cname, "ticks": ticks}) + "\n")
        self.proc.stdin.flush()
        return self._read()

    def close(self) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.close()
        self.proc.wait()


# ----------------------------------------------------------------------------------------------- report
def summarise(batches: dict[str, list[dict[str, Any]]]) -> dict[str, dict[str, Any]]:
    """Per key: the quietest batch's median and p99, the spread of the batch medians, fallbacks."""
    rows = {}
    for key, runs in batches.items():
        meds = [r["median_us"] for r in runs]
        best = int(np.argmin(meds))
        rows[key] = {"median_us": round(meds[best], 2), "p99_us": round(runs[best]["p99_us"], 1),
                     "quietest_round": best, "batch_medians_us": [round(m, 2) for m in meds],
                     "spread_us": [round(min(meds), 2), round(max(meds), 2)],
                     "fallbacks": sum(r["fallbacks"] for r in runs)}
    return rows


def ratio(batches: dict[str, list[dict[str, Any]]], num: str, den: str) -> dict[str, Any]:
    """num / den: of the quietest batches, and the median and range of the same-round ratios."""
    a = [r["median_us"] for r in batches[num]]
    b = [r["median_us"] for r in batches[den]]
    per_round = [x / y for x, y in zip(a, b, strict=True)]
    return {"of_quietest": round(min(a) / min(b), 3), "median_of_rounds": round(statistics.median(per_round), 3),
            "rounds_range": [round(min(per_round), 3), round(max(per_round), 3)]}


def profile_top(ticks: list[Tick], rows: int = 14) -> tuple[str, list[dict[str, Any]]]:
    """cProfile of this checkout's QP tick (the default QP) on ``ticks``: the text, and the top rows by own time."""
    from bsc_qp import BlendedQPController, DifferentialDrive

    qp = BlendedQPController(DifferentialDrive.turtlebot2())
    time_batch(qp, ticks[:200])
    prof = cProfile.Profile()
    prof.enable()
    time_batch(qp, ticks)
    prof.disable()
    out = io.StringIO()
    stats = pstats.Stats(prof, stream=out)
    stats.sort_stats("tottime").print_stats(rows)
    raw: Any = stats
    entries = sorted(raw.stats.items(), key=lambda kv: -kv[1][2])[:rows]
    total = sum(v[2] for v in raw.stats.values())
    top = [{"function": f"{Path(f).name}:{line}({name})", "calls_per_tick": round(v[1] / len(ticks), 2),
            "own_share": round(v[2] / total, 3)} for (f, line, name), v in entries]
    return out.getvalue(), top


def checkout(rev_or_dir: str, into: Path) -> Path:
    """A folder holding that version of the code: the folder itself, or the git revision extracted into ``into``."""
    if Path(rev_or_dir).is_dir():
        return Path(rev_or_dir).resolve()
    into.mkdir(parents=True)
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev_or_dir], capture_output=True, check=False)
    if archive.returncode:
        raise SystemExit(f"--against {rev_or_dir}: neither a folder nor a git revision ({archive.stderr.decode()})")
    subprocess.run(["tar", "-x", "-C", str(into)], input=archive.stdout, check=True)
    return into


def describe(package: str, against: str | None) -> str:
    """Where a worker's bsc_qp came from, for the record: this checkout, a folder, or an extracted revision."""
    path = Path(package).resolve()
    if path.is_relative_to(ROOT):
        return f"this checkout ({path.relative_to(ROOT)})"
    return f"git archive {against}" if against is not None and not Path(against).is_dir() else str(path)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=1000, help="ticks per batch")
    ap.add_argument("--batches", type=int, default=9, help="interleaved rounds")
    ap.add_argument("--against", default=None,
                    help="another version to time: a folder with a checkout, or a git revision of this repository")
    ap.add_argument("--out", type=Path, default=OUT / "bench_tick.json", help="result file")
    ap.add_argument("--worker", type=Path, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker is not None:
        worker(args.worker)
        return
    sys.path.insert(0, str(ROOT))
    scan, mean_points = scan_inputs()
    sets = {"scan180": cycle(scan, args.ticks), "points16": points16_inputs(args.ticks)}
    with tempfile.TemporaryDirectory() as tmp:
        inputs = Path(tmp) / "inputs.pkl"
        inputs.write_bytes(pickle.dumps({k: [to_plain(t) for t in v] for k, v in sets.items()}))
        workers = [Worker("compiled", ROOT, "auto", inputs), Worker("numpy", ROOT, "numpy", inputs)]
        if args.against is not None:
            workers.append(Worker("old", checkout(args.against, Path(tmp) / "old"), None, inputs))
        jobs = [(s, w, c) for s in SETS for w in workers for c in w.controllers]
        batches: dict[str, list[dict[str, Any]]] = {}
        digests: dict[str, set[str]] = {}
        for b in range(args.batches):
            shift = b % len(jobs)
            for sname, w, cname in jobs[shift:] + jobs[:shift]:
                r = w.batch(sname, cname, args.ticks)
                key = f"{w.name}/{cname}/{sname}"
                batches.setdefault(key, []).append(r)
                digests.setdefault(key, set()).add(r["digest"])
            print(f"round {b + 1}/{args.batches}: " + ", ".join(
                f"{k} {v[-1]['median_us']:.1f}" for k, v in batches.items() if "/qp/" in k), flush=True)
        for w in workers:
            w.close()
    same = {}
    for key, ds in digests.items():
        if len(ds) != 1:
            raise SystemExit(f"{key}: the commands differ from batch to batch (same inputs, same seed)")
        name, rest = key.split("/", 1)
        if name != "compiled":
            same[key] = ds == digests[f"compiled/{rest}"]
    for key, ok in same.items():
        if key.startswith("numpy/") and not ok:
            raise SystemExit(f"{key}: the numpy references give other commands than the compiled kernels")
    rows = summarise(batches)
    ratios: dict[str, Any] = {}
    for sname in SETS:
        for c in ("qp", "qp+ssm"):
            if f"compiled/{c}/{sname}" in batches:
                ratios[f"{c} / linear, compiled, {sname}"] = ratio(batches, f"compiled/{c}/{sname}",
                                                                   f"compiled/linear/{sname}")
        ratios[f"qp numpy / qp compiled, {sname}"] = ratio(batches, f"numpy/qp/{sname}", f"compiled/qp/{sname}")
        if args.against is not None:
            ratios[f"qp old / qp compiled, {sname}"] = ratio(batches, f"old/qp/{sname}", f"compiled/qp/{sname}")
            ratios[f"qp old / linear old, {sname}"] = ratio(batches, f"old/qp/{sname}", f"old/linear/{sname}")
    print(f"\n{'worker/controller/input':<30}{'median us':>10}{'p99 us':>9}{'batch medians':>16}")
    for key, r in rows.items():
        lo, hi = r["spread_us"]
        print(f"{key:<30}{r['median_us']:>10.1f}{r['p99_us']:>9.1f}{f'{lo:.1f}-{hi:.1f}':>16}")
    print()
    for key, r in ratios.items():
        print(f"{key:<40} {r['of_quietest']:.2f}x quietest, {r['median_of_rounds']:.2f}x median of rounds "
              f"({r['rounds_range'][0]:.2f}-{r['rounds_range'][1]:.2f})")
    if args.against is not None:
        for sname in SETS:
            print(f"old code's commands on {sname} the same as this checkout's: {same[f'old/qp/{sname}']}")
    text, top = profile_top(sets["scan180"])
    print("\ncProfile of this checkout's QP tick on scan180 (own time):\n" + text)
    command = "python benchmarks/bench_tick.py " + " ".join(
        [f"--ticks {args.ticks}", f"--batches {args.batches}"]
        + ([f"--against {args.against}"] if args.against is not None else [])
        + [f"--out {args.out}"])
    meta = {"python": platform.python_version(), "machine": platform.machine(), "cpus": os.cpu_count(),
            "rounds": args.batches, "ticks_per_batch": args.ticks, "scan_points_mean": round(mean_points, 1),
            "robot": "turtlebot2", "backend": "daqp", "against": args.against,
            "load_avg_1min_at_end": round(os.getloadavg()[0], 2),
            "load": "shared 2-core machine (other sessions running): quietest batch quoted, with the spread",
            "workers": {w.name: describe(w.package, args.against) for w in workers}}
    result = {"command": command, "meta": meta, "results": rows, "ratios": ratios,
              "same_commands_as_compiled": same, "profile_qp_scan180": top}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
