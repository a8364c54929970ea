"""Dask against Ray on this machine: import, cluster start, per-task cost, a killed worker (docs/cluster.md).

Run it with the interpreter of a venv that holds one engine (each in its own fresh venv, so neither
pulls in the other)::

    python3 -m venv /tmp/vdask && /tmp/vdask/bin/pip install distributed
    python3 -m venv /tmp/vray && /tmp/vray/bin/pip install ray
    /tmp/vdask/bin/python benchmarks/bench_engines.py dask
    /tmp/vray/bin/python benchmarks/bench_engines.py ray

Prints one JSON line: ``import_s_median`` (of 5 new processes), ``start_s`` (a scheduler / head and 2
one-thread workers on 127.0.0.1 until a client sees them), ``noop_200_s`` (200 no-op tasks),
``sleep1_10_s`` / ``spin1_10_s`` (10 tasks of 1 s sleeping / busy, ideal 5 s on 2 workers),
``kill_6x2s_s`` and ``kill_ok`` (6 tasks of 2 s, one worker SIGKILLed after 1 s: Dask's whole worker,
nanny and process; Ray's busy task process). Needs nothing from bsc_qp.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import statistics
import subprocess
import sys
import time
from typing import Any

BIN = os.path.dirname(sys.executable)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def sleep_task(x: int, s: float) -> int:
    time.sleep(s)
    return x


def spin_task(x: int, s: float) -> int:
    t = time.perf_counter()
    while time.perf_counter() - t < s:
        pass
    return x


def _task_times(res: dict[str, Any], run: Any, sleep_fn: Any, spin_fn: Any) -> None:
    """Time ``run(fn, n, s)`` (submit n tasks ``fn(i, s)``, return their results) for the task batches."""

    def timed(fn: Any, n: int, s: float) -> float:
        t = time.perf_counter()
        assert sorted(run(fn, n, s)) == list(range(n))
        return time.perf_counter() - t

    timed(sleep_fn, 4, 0.0)  # warm-up
    res["noop_200_s"] = timed(sleep_fn, 200, 0.0)
    res["sleep1_10_s"] = timed(sleep_fn, 10, 1.0)
    res["spin1_10_s"] = timed(spin_fn, 10, 1.0)


def _dask(res: dict[str, Any]) -> None:
    from distributed import Client, as_completed

    port = free_port()
    addr = f"tcp://127.0.0.1:{port}"
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "start_new_session": True}
    t0 = time.perf_counter()
    procs = [subprocess.Popen([f"{BIN}/dask", "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--dashboard-address", ":0", "--no-show"], **quiet)]
    procs += [subprocess.Popen([f"{BIN}/dask", "worker", addr, "--nthreads", "1", "--host", "127.0.0.1",
                                "--no-dashboard"], **quiet) for _ in range(2)]
    try:
        c = Client(addr, timeout=30)
        c.wait_for_workers(2, timeout=60)
        res["start_s"] = time.perf_counter() - t0

        def run(fn: Any, n: int, s: float) -> list[int]:
            return [f.result() for f in as_completed([c.submit(fn, i, s, pure=False) for i in range(n)])]

        _task_times(res, run, sleep_task, spin_task)
        t = time.perf_counter()
        futs = [c.submit(sleep_task, i, 2.0, pure=False) for i in range(6)]
        time.sleep(1.0)
        os.killpg(procs[1].pid, signal.SIGKILL)
        res["kill_ok"] = sorted(f.result(timeout=120) for f in futs) == list(range(6))
        res["kill_6x2s_s"] = time.perf_counter() - t
        c.close()
    finally:
        for p in procs:
            try:
                os.killpg(p.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass


def _ray(res: dict[str, Any]) -> None:
    import ray

    port = free_port()
    t0 = time.perf_counter()
    subprocess.run([f"{BIN}/ray", "start", "--head", "--node-ip-address", "127.0.0.1", "--port", str(port),
                    "--num-cpus", "2", "--include-dashboard", "false", "--disable-usage-stats"],
                   check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        ray.init(address=f"127.0.0.1:{port}", log_to_driver=False)
        res["start_s"] = time.perf_counter() - t0
        sl, sp = ray.remote(num_cpus=1)(sleep_task), ray.remote(num_cpus=1)(spin_task)

        def run(fn: Any, n: int, s: float) -> list[int]:
            return list(ray.get([fn.remote(i, s) for i in range(n)]))

        _task_times(res, run, sl, sp)
        t = time.perf_counter()
        refs = [sl.remote(i, 2.0) for i in range(6)]
        time.sleep(1.0)
        busy = subprocess.run(["pgrep", "-f", "ray::sleep_task"], capture_output=True, text=True).stdout.split()
        if busy:
            os.kill(int(busy[0]), signal.SIGKILL)
        res["kill_ok"] = bool(busy) and sorted(ray.get(refs, timeout=120)) == list(range(6))
        res["kill_6x2s_s"] = time.perf_counter() - t
        ray.shutdown()
    finally:
        subprocess.run([f"{BIN}/ray", "stop", "--force"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def main() -> int:
    engine = sys.argv[1] if len(sys.argv) > 1 else ""
    if engine not in ("dask", "ray"):
        print(f"usage: bench_engines.py dask|ray (got {engine!r})", file=sys.stderr)
        return 2
    res: dict[str, Any] = {"engine": engine}
    imports = []
    for _ in range(5):
        t = time.perf_counter()
        subprocess.run([sys.executable, "-c", "import distributed" if engine == "dask" else "import ray"], check=True)
        imports.append(time.perf_counter() - t)
    res["import_s_median"] = statistics.median(imports)
    (_dask if engine == "dask" else _ray)(res)
    print(json.dumps({k: round(v, 3) if isinstance(v, float) else v for k, v in res.items()}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
