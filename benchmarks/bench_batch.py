"""Lockstep batches (``bsc_qp/sim/batch.py``) against one episode at a time and against a previous checkout.

Two measurements, each mode in its own subprocess of this script (``--worker``), so that none inherits another's
caches or imports:

1. **Episode CPU time per simulated second** on the episodes of a sweep file (default the 30-episode timing probe
   of the held-out sweep, ``benchmarks/sweeps/safety_heldout_probe30.json``: 5 scenarios, people among them, x 6
   controllers), for the modes

   * ``single``: this checkout, ``run_episode`` one episode after the other;
   * ``batch:B``: this checkout, ``bsc_qp.sim.batch.run_episodes`` on consecutive chunks of B episodes in
     lockstep (one per ``--batch-sizes`` value);
   * ``old:NAME``: each ``--against DIR`` (NAME: the folder's name), another checkout on ``PYTHONPATH=DIR``
     (e.g. main before issue 19: ``git -C /work/main archive d9eac28 | tar -x -C /tmp/main_d9eac28``),
     ``run_episode`` one after the other.

   Each of ``--batches`` rounds runs every mode once (the mode order rotated per round, so slow minutes of a
   shared machine spread over all); each worker first runs one uncounted warm-up episode. A worker measures its
   process CPU time (``time.process_time``) over all episodes and sums their simulated time. The report gives per
   mode the quietest round (least CPU time per simulated second), the spread (slowest / quietest round), and the
   ratios of the quietest rounds to ``single``. Every episode's record is fingerprinted (SHA-256 of its JSON
   without ``timing``): the script stops if a ``batch:B`` record differs from ``single``'s (a batched episode
   must equal the same episode alone, bit for bit); for another checkout it notes whether they are the same.

2. **The sweep**: ``bsc-qp sweep FILE --out TMP --jobs 1 --no-figures --no-progress`` with ``BSC_QP_BATCH=1``,
   with ``BSC_QP_BATCH`` = the largest ``--batch-sizes`` value, and for each ``--against`` checkout, ``--sweep-rounds``
   rounds interleaved: wall time and the child's CPU time (user + system), quietest round and spread, and whether
   the ``runs.csv`` rows (``wall_s`` aside) are the same.

Usage::

    python benchmarks/bench_batch.py [--sweep FILE] [--batch-sizes 4 16] [--batches 3] [--sweep-rounds 2]
        [--against DIR [DIR ...]] [--out FILE]

Writes ``out/benchmarks/bench_batch.json`` (``--out`` to change).
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import json
import os
import platform
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "out" / "benchmarks"
PROBE = ROOT / "benchmarks" / "sweeps" / "safety_heldout_probe30.json"


def requests_of(sweep_file: Path) -> list[dict]:
    """The sweep's episodes as JSON-able ``run_episode`` keyword sets (scenario: built-in name or file path)."""
    import dataclasses

    from bsc_qp.study.design import make_disturbance
    from bsc_qp.study.sweep import load_sweep, plan_sweep

    sweep = load_sweep(sweep_file)
    files = dict(sweep.scenarios)
    out = []
    for spec in plan_sweep(sweep):
        op = spec.operator_params
        out.append({"scenario": files.get(spec.scenario, spec.scenario), "controller": spec.controller,
                    "seed": spec.seed, "disturbance": dataclasses.asdict(make_disturbance(spec.condition)),
                    "operator": None if op is None else dataclasses.asdict(op)})
    return out


def worker(mode: str, requests: list[dict]) -> dict:
    """Run the episodes in this process in ``mode``; total CPU and simulated seconds, and each record's SHA-256."""
    from bsc_qp.sim import Disturbance
    from bsc_qp.sim.operators import OperatorParams
    from bsc_qp.sim.runner import run_episode
    from bsc_qp.sim.scenarios import load_scenario

    scenarios = {r["scenario"]: load_scenario(r["scenario"]) for r in requests}
    kws = [{"scenario": scenarios[r["scenario"]], "controller": r["controller"], "seed": r["seed"],
            "disturbance": Disturbance.from_dict(r["disturbance"]),
            "operator": None if r["operator"] is None else OperatorParams(**r["operator"])} for r in requests]
    run_episode(**{**kws[0], "seed": 10_000})  # warm-up, not counted
    t0 = time.process_time()
    if mode.startswith("batch:"):
        from bsc_qp.sim.batch import run_episodes

        size = int(mode.split(":", 1)[1])
        records: dict[int, object] = {}
        for lo in range(0, len(kws), size):
            for i, rec in run_episodes(kws[lo : lo + size]):
                if isinstance(rec, Exception):
                    raise rec
                records[lo + i] = rec
        recs = [records[i] for i in range(len(kws))]
    else:
        recs = [run_episode(**kw) for kw in kws]
    cpu = time.process_time() - t0
    shas = []
    for rec in recs:
        d = rec.to_dict()  # type: ignore[attr-defined]
        d.pop("timing", None)
        shas.append(hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest())
    sim = sum(float(r.metrics["time_s"]) for r in recs)  # type: ignore[attr-defined]
    return {"cpu_s": cpu, "sim_s": sim, "episodes": len(recs), "shas": shas}


def _env(where: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(where)
    env.pop("BSC_QP_BATCH", None)
    return env


def run_mode(mode: str, req_file: Path, dirs: dict[str, Path]) -> dict:
    """One round of ``mode`` in a fresh subprocess."""
    where = dirs.get(mode, ROOT)
    cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", mode, str(req_file)]
    res = subprocess.run(cmd, env=_env(where), cwd=str(where), capture_output=True, text=True, check=False)
    if res.returncode != 0:
        raise SystemExit(f"worker {mode} failed:\n{res.stderr[-3000:]}")
    return json.loads(res.stdout.strip().splitlines()[-1])


def run_sweep(mode: str, sweep_file: Path, dirs: dict[str, Path], batch: int) -> dict:
    """One ``bsc-qp sweep`` in a subprocess: wall and CPU time [s], and its rows without ``wall_s``."""
    where = dirs.get(mode, ROOT)
    env = _env(where)
    if not mode.startswith("old:"):
        env["BSC_QP_BATCH"] = str(batch)
    tmp = Path(tempfile.mkdtemp(prefix="bench_batch_"))
    try:
        cmd = [sys.executable, "-c", "import sys; from bsc_qp.cli import main; sys.exit(main())", "sweep",
               str(sweep_file), "--out", str(tmp / "sweep"), "--jobs", "1", "--no-figures", "--no-progress"]
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        res = subprocess.run(cmd, env=env, cwd=str(where), capture_output=True, text=True, check=False)
        wall = time.perf_counter() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        if res.returncode != 0:
            raise SystemExit(f"sweep {mode} failed:\n{res.stderr[-3000:]}")
        with open(tmp / "sweep" / "runs.csv", newline="") as fh:
            rows = [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(fh)]
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    key = hashlib.sha256(json.dumps(sorted(rows, key=lambda r: json.dumps(r, sort_keys=True)),
                                    sort_keys=True).encode()).hexdigest()
    return {"wall_s": wall, "cpu_s": cpu, "rows": len(rows), "rows_sha": key}


def _quietest(values: list[float]) -> dict:
    return {"quietest": min(values), "median": statistics.median(values), "spread": max(values) / min(values),
            "rounds": values}


def main(argv: list[str] | None = None) -> dict | None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--worker", nargs=2, metavar=("MODE", "REQUESTS"), help=argparse.SUPPRESS)
    ap.add_argument("--sweep", type=Path, default=PROBE, help="sweep file whose episodes are timed")
    ap.add_argument("--batch-sizes", type=int, nargs="+", default=[4, 16], help="lockstep batch sizes B")
    ap.add_argument("--batches", type=int, default=3, help="interleaved rounds of the episode measurement")
    ap.add_argument("--sweep-rounds", type=int, default=2, help="interleaved rounds of the sweep (0: skip)")
    ap.add_argument("--against", type=Path, nargs="+", default=[], help="other checkouts to time")
    ap.add_argument("--out", type=Path, default=OUT / "bench_batch.json")
    args = ap.parse_args(argv)
    if args.worker:
        mode, req_file = args.worker
        print(json.dumps(worker(mode, json.loads(Path(req_file).read_text()))))
        return None
    if any(b < 1 for b in args.batch_sizes):
        raise SystemExit(f"--batch-sizes {args.batch_sizes}: each must be >= 1")
    dirs: dict[str, Path] = {}
    for d in args.against:
        if not (d / "bsc_qp" / "__init__.py").exists():
            raise SystemExit(f"--against {d}: no bsc_qp/__init__.py there")
        dirs[f"old:{d.name}"] = d.resolve()
    modes = ["single", *(f"batch:{b}" for b in args.batch_sizes), *dirs]
    requests = requests_of(args.sweep)
    for r in requests:  # a file scenario as an absolute path, so another checkout's worker finds it
        if r["scenario"].endswith(".json"):
            r["scenario"] = str(Path(r["scenario"]).resolve())
    req_file = Path(tempfile.mkstemp(prefix="bench_batch_", suffix=".json")[1])
    req_file.write_text(json.dumps(requests))
    per_mode: dict[str, list[dict]] = {m: [] for m in modes}
    try:
        for r in range(args.batches):
            order = modes[r % len(modes):] + modes[: r % len(modes)]
            for mode in order:
                per_mode[mode].append(run_mode(mode, req_file, dirs))
                print(f"round {r + 1}/{args.batches} {mode}: {per_mode[mode][-1]['cpu_s']:.2f} s CPU", flush=True)
    finally:
        req_file.unlink(missing_ok=True)
    ref = per_mode["single"][0]["shas"]
    result: dict = {
        "command": "python " + " ".join(["benchmarks/bench_batch.py", *(argv if argv is not None else sys.argv[1:])]),
        "machine": {"python": platform.python_version(), "cpus": os.cpu_count(),
                    "load_avg_start": list(os.getloadavg())},
        "sweep": str(args.sweep.resolve().relative_to(ROOT)) if args.sweep.resolve().is_relative_to(ROOT)
        else str(args.sweep),
        "episodes": len(requests), "rounds": args.batches, "modes": {},
    }
    for mode, runs in per_mode.items():
        same = all(run["shas"] == ref for run in runs)
        if mode.startswith("batch:") and not same:
            raise SystemExit(f"{mode}: a batched episode's record differs from the same episode run alone")
        per_sim = [run["cpu_s"] / run["sim_s"] for run in runs]
        result["modes"][mode] = {
            "cpu_ms_per_sim_s": _quietest([1e3 * v for v in per_sim]),
            "sim_s": runs[0]["sim_s"], "records_equal_single": same,
        }
    q = {m: v["cpu_ms_per_sim_s"]["quietest"] for m, v in result["modes"].items()}
    # how many times more CPU per simulated second the first mode takes, quietest rounds
    fast = [m for m in q if m == "single" or m.startswith("batch:")]
    result["ratios_quietest"] = {f"{m} / {n}": q[m] / q[n] for n in fast for m in q if m != n
                                 and not (m.startswith("batch:") and n.startswith("batch:"))}
    if args.sweep_rounds > 0:
        big = max(args.batch_sizes)
        smodes = ["BSC_QP_BATCH=1", f"BSC_QP_BATCH={big}", *dirs]
        sruns: dict[str, list[dict]] = {m: [] for m in smodes}
        for r in range(args.sweep_rounds):
            order = smodes[r % len(smodes):] + smodes[: r % len(smodes)]
            for mode in order:
                batch = int(mode.split("=", 1)[1]) if mode.startswith("BSC_QP_BATCH=") else 1
                sruns[mode].append(run_sweep(mode, args.sweep, dirs, batch))
                print(f"sweep round {r + 1}/{args.sweep_rounds} {mode}: {sruns[mode][-1]['wall_s']:.1f} s wall",
                      flush=True)
        sref = sruns["BSC_QP_BATCH=1"][0]["rows_sha"]
        result["sweep_runs"] = {
            m: {"wall_s": _quietest([x["wall_s"] for x in v]), "cpu_s": _quietest([x["cpu_s"] for x in v]),
                "rows": v[0]["rows"], "rows_equal_batch_1": all(x["rows_sha"] == sref for x in v)}
            for m, v in sruns.items()
        }
        if not result["sweep_runs"][f"BSC_QP_BATCH={big}"]["rows_equal_batch_1"]:
            raise SystemExit("the sweep's rows differ between BSC_QP_BATCH=1 and a batched run")
    result["machine"]["load_avg_end"] = list(os.getloadavg())
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps({k: v for k, v in result.items() if k != "modes"}, indent=2))
    for m, v in result["modes"].items():
        c = v["cpu_ms_per_sim_s"]
        print(f"{m:>24}: {c['quietest']:.2f} ms CPU per simulated s (spread {c['spread']:.2f}), "
              f"records equal to single: {v['records_equal_single']}")
    return result


if __name__ == "__main__":
    main()
