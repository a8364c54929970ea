"""Overhead of the Dask executor against the local pool, on the same small sweep of real episodes.

The sweep: the validation study's runs for ``--operators`` simulated operators and ``qp`` (8 doorway
episodes each, paths saved as in a study). Two modes in interleaved batches (local, cluster, local,
cluster, ...), each batch into a fresh folder, after one discarded warm-up batch of each:

* ``local``: ``execute_runs(..., jobs=2)``, the process pool ``bsc-qp study --jobs 2`` uses (its worker
  processes start, and import the simulator, in every batch, as they do in every study);
* ``cluster``: ``execute_runs(..., executor="dask://...")`` on a scheduler and 2 one-thread workers on
  127.0.0.1 started once (``bsc_qp.study.executors.LocalDaskCluster``), or ``--address`` of your own.

Reported per mode: median batch wall time, the quietest batch and the spread (max - min), the
overhead ``1 - sum(run wall_s) / (workers x batch wall)`` (the share of the workers' time not spent in
episodes: scheduling, transfer, start-up, the tail), and the ratio cluster / local of medians and of
quietest batches. Every batch's rows are checked equal to the first local batch's (all columns but
``wall_s``). ``--cpu-batches`` more interleaved batches time each episode's CPU as well: on a machine
shared with other jobs, an episode's wall time over its CPU time shows how much of a core it got, which
is what separates the two modes' wall times when their CPU times agree. Writes
``out/benchmarks/cluster.json`` unless ``--out``.

Usage::

    python benchmarks/bench_cluster.py                                   # 2 operators, 5 batches each
    python benchmarks/bench_cluster.py --out benchmarks/results/cluster.json
    python benchmarks/bench_cluster.py --operators 1 --repeats 2          # quick check
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from bsc_qp.study.executors import CHUNK_TARGET_S, DaskExecutor, LocalDaskCluster
from bsc_qp.study.runner import execute_runs
from bsc_qp.study.store import read_rows, row_key, write_json_atomic
from bsc_qp.study.sweep import plan_study

OUT = Path(__file__).resolve().parents[1] / "out" / "benchmarks"
WORKERS = 2
#: Thread-count variables of the numerical libraries (Dask's nanny sets each to 1 in its workers).
BLAS_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


class CpuTimedEpisode:
    """The simulator's episode that also notes its own CPU and wall time [s] in ``metrics`` (CPU check only).

    Defined in the script: cloudpickle sends it to the Dask workers by value, the local pool re-imports it.
    """

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        from bsc_qp.sim.runner import run_episode

        cpu, wall = time.process_time(), time.perf_counter()
        record = run_episode(*args, **kwargs)
        record.metrics["mean_alpha"] = time.process_time() - cpu  # this run's rows are not compared
        record.metrics["alpha_total_variation"] = time.perf_counter() - wall
        return record


def _cpu_batch(specs: list, folder: Path, mode: str, executor: Any) -> dict[str, float]:
    if mode == "local":
        execute_runs(specs, folder, jobs=WORKERS, episode_fn=CpuTimedEpisode())
    else:
        execute_runs(specs, folder, executor=executor, episode_fn=CpuTimedEpisode())
    rows = read_rows(folder / "runs.csv")
    return {"episode_cpu_s": statistics.median(float(r["mean_alpha"]) for r in rows),
            "episode_wall_s": statistics.median(float(r["alpha_total_variation"]) for r in rows)}


def _rows(folder: Path) -> dict[tuple, dict[str, Any]]:
    def norm(v: Any) -> Any:
        return None if isinstance(v, float) and math.isnan(v) else v

    return {row_key(r): {k: norm(v) for k, v in r.items() if k != "wall_s"} for r in read_rows(folder / "runs.csv")}


def _batch(specs: list, folder: Path, mode: str, executor: Any) -> dict[str, float]:
    t0 = time.perf_counter()
    if mode == "local":
        counts = execute_runs(specs, folder, jobs=WORKERS)
    else:
        counts = execute_runs(specs, folder, executor=executor)
    wall = time.perf_counter() - t0
    if counts["done"] != len(specs) or counts["errors"]:
        raise RuntimeError(f"{mode} batch: {counts}")
    walls = [float(r["wall_s"]) for r in read_rows(folder / "runs.csv")]
    busy = sum(walls)
    return {"wall_s": wall, "episodes_s": busy, "overhead": 1.0 - busy / (WORKERS * wall),
            "episode_s": statistics.median(walls)}


def _summary(batches: list[dict[str, float]]) -> dict[str, Any]:
    walls = [b["wall_s"] for b in batches]
    quiet = min(batches, key=lambda b: b["wall_s"])
    return {
        "batches": len(batches),
        "median_wall_s": round(statistics.median(walls), 3),
        "quietest_wall_s": round(quiet["wall_s"], 3),
        "spread_s": round(max(walls) - min(walls), 3),
        "median_overhead": round(statistics.median(b["overhead"] for b in batches), 4),
        "quietest_overhead": round(quiet["overhead"], 4),
        "median_episode_s": round(statistics.median(b["episode_s"] for b in batches), 3),
        "all_wall_s": [round(w, 3) for w in walls],
        **({"runs_per_chunk": round(statistics.mean(b["runs_per_chunk"] for b in batches), 2)}
           if "runs_per_chunk" in batches[0] else {}),
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--operators", type=int, default=2, help="simulated operators (8 doorway episodes each)")
    p.add_argument("--repeats", type=int, default=5, help="measured batches per mode, interleaved")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--cpu-batches", type=int, default=2,
                   help="extra interleaved batches per mode that time each episode's CPU (rows not compared)")
    p.add_argument("--address", default=None, help="use this dask scheduler (HOST:PORT) instead of a local one")
    p.add_argument("--out", type=Path, default=OUT / "cluster.json")
    args = p.parse_args(argv)
    specs = plan_study("validation", ("qp",), args.operators, args.seed)
    with tempfile.TemporaryDirectory(prefix="bsc_qp_bench_cluster_") as tmp_s:
        tmp = Path(tmp_s)
        cluster = None if args.address else LocalDaskCluster(tmp / "dask", WORKERS)
        address = args.address or cluster.address  # type: ignore[union-attr]
        try:
            executor = DaskExecutor(address)
            with executor:
                results: dict[str, list[dict[str, float]]] = {"local": [], "cluster": []}
                reference = None
                identical = True
                for i in range(args.repeats + 1):  # batch 0 of each mode: warm-up, discarded
                    for mode in ("local", "cluster"):
                        folder = tmp / f"{mode}{i}"
                        sent = executor.stats["chunks"]
                        b = _batch(specs, folder, mode, executor)
                        if mode == "cluster":
                            b["runs_per_chunk"] = len(specs) / max(1, executor.stats["chunks"] - sent)
                        rows = _rows(folder)
                        reference = rows if reference is None else reference
                        identical &= rows == reference
                        print(f"batch {i} {mode:7s}: {b['wall_s']:.2f} s wall, overhead {100 * b['overhead']:.1f} %"
                              + (" (warm-up)" if i == 0 else ""), file=sys.stderr, flush=True)
                        if i > 0:
                            results[mode].append(b)
                cpu: dict[str, list[dict[str, float]]] = {"local": [], "cluster": []}
                for i in range(args.cpu_batches):
                    for mode in ("local", "cluster"):
                        cpu[mode].append(_cpu_batch(specs, tmp / f"cpu_{mode}{i}", mode, executor))
                chunks = executor.stats["chunks"]
        finally:
            if cluster is not None:
                cluster.close()
    local, remote = _summary(results["local"]), _summary(results["cluster"])
    for summary, mode in ((local, "local"), (remote, "cluster")):
        if cpu[mode]:
            summary["cpu_check_episode_cpu_s"] = round(statistics.median(b["episode_cpu_s"] for b in cpu[mode]), 3)
            summary["cpu_check_episode_wall_s"] = round(statistics.median(b["episode_wall_s"] for b in cpu[mode]), 3)
    result = {
        "benchmark": "bench_cluster",
        "sweep": f"validation plan, qp, {args.operators} operators, seed {args.seed}: {len(specs)} doorway episodes",
        "workers": WORKERS,
        "cluster": "--address" if args.address else "LocalDaskCluster: scheduler + 2 one-thread workers, 127.0.0.1",
        "chunk_target_s": CHUNK_TARGET_S,
        "cluster_chunks_sent": chunks,
        "local_jobs_2": local,
        "dask_2_workers": remote,
        "ratio_median_cluster_over_local": round(remote["median_wall_s"] / local["median_wall_s"], 3),
        "ratio_quietest_cluster_over_local": round(remote["quietest_wall_s"] / local["quietest_wall_s"], 3),
        "rows_identical": identical,
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "cpu_count": os.cpu_count(),
        "blas_threads_env": {k: os.environ.get(k) for k in BLAS_ENV},
        "command": "python benchmarks/bench_cluster.py " + " ".join(sys.argv[1:] if argv is None else argv),
    }
    write_json_atomic(args.out, result)
    print(
        f"{len(specs)} episodes, {args.repeats} interleaved batches each: local --jobs 2 median "
        f"{local['median_wall_s']:.2f} s (quietest {local['quietest_wall_s']:.2f}, spread {local['spread_s']:.2f}), "
        f"dask 2 workers median {remote['median_wall_s']:.2f} s (quietest {remote['quietest_wall_s']:.2f}, "
        f"spread {remote['spread_s']:.2f}); ratio {result['ratio_median_cluster_over_local']:.2f} (medians), "
        f"overhead local {100 * local['median_overhead']:.1f} %, cluster {100 * remote['median_overhead']:.1f} %; "
        f"episode CPU / wall local {local.get('cpu_check_episode_cpu_s')} / {local.get('cpu_check_episode_wall_s')} s, "
        f"cluster {remote.get('cpu_check_episode_cpu_s')} / {remote.get('cpu_check_episode_wall_s')} s; "
        f"rows identical: {identical} -> {args.out}"
    )
    return 0 if identical else 1


if __name__ == "__main__":
    raise SystemExit(main())
