"""Where a study's runs execute: this machine's process pool, or a Dask cluster.

:func:`bsc_qp.study.runner.execute_runs` hands an :class:`Executor` the runs still to do, a
picklable ``work(spec) -> (spec, row, path)`` (one run, never raises an ``Exception``) and two
callbacks that it calls **in the calling thread** as results arrive: ``finish(spec, row, path)``
writes the row (resumable store, progress bar) and ``fail(spec, message)`` records a run that could
not be executed (its worker died too often). The executor never writes files itself, so the store,
the resume rule and the SIGTERM handling stay in one place (the runner).

Batches. A work function with a ``batch(specs)`` method and a ``batch_size`` above 1
(:class:`bsc_qp.study.runner.RunWork` for the simulator's own episodes) gets chunks: this process
runs ``todo`` through ``batch``, the pool's tasks are chunks of up to ``batch_size`` runs (fewer near
the end), and every Dask chunk is run by ``batch``; each chunk's episodes advance in lockstep
(:mod:`bsc_qp.sim.batch`). A run that raises is still its own error row; a worker that dies takes its
whole chunk with it, and those runs are rerun one at a time as below.

* ``"local"`` (:class:`LocalExecutor`): the study runner's own process pool (``jobs`` workers), or
  the calling process for ``jobs == 1``; a dead worker's runs are rerun one at a time and a run in
  flight at :data:`MAX_WORKER_KILLS` deaths is recorded as an error.
* ``"dask://HOST:PORT"`` (:class:`DaskExecutor`): an existing ``dask.distributed`` scheduler
  (``pip install 'bsc-qp[cluster]'``; why Dask and not Ray: ``docs/cluster.md``). Runs go out in
  chunks (:func:`chunk_size`); the scheduler reschedules a dead worker's chunk on another worker; a
  chunk that has killed more workers than the scheduler allows (``KilledWorker``) is split into
  single runs, a single run that does so again is rerun alone, and one that does so alone is
  recorded as an error.
"""

from __future__ import annotations

import abc
import concurrent.futures
import contextlib
import hashlib
import json
import math
import multiprocessing
import os
import signal
import statistics
import subprocess
import sys
import threading
import time
import uuid
from collections import deque
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any

from .design import RunSpec

__all__ = [
    "CHUNK_TARGET_S",
    "CHUNKS_PER_WORKER",
    "DaskExecutor",
    "Executor",
    "ExecutorError",
    "FailFn",
    "FinishFn",
    "LocalDaskCluster",
    "LocalExecutor",
    "MAX_WORKER_KILLS",
    "WorkFn",
    "chunk_size",
    "make_executor",
    "parse_executor",
]

#: One run: ``work(spec) -> (spec, row, path)``; must be picklable for a pool or a cluster.
WorkFn = Callable[[RunSpec], tuple[RunSpec, dict[str, Any], dict[str, Any] | None]]
#: Called in the calling thread with each finished run.
FinishFn = Callable[[RunSpec, dict[str, Any], dict[str, Any] | None], None]
#: Called in the calling thread with a run that could not be executed and why.
FailFn = Callable[[RunSpec, str], None]

#: A run in flight at this many worker-process deaths is recorded as an error (the second
#: time it runs alone, so it is certainly the one that kills its worker). Local pool only; on a
#: Dask cluster the scheduler's ``distributed.scheduler.allowed-failures`` plays this part.
MAX_WORKER_KILLS: int = 2

#: Wall time one chunk of runs should take [s]. Measured on this 2-core machine (docs/cluster.md):
#: a Dask task costs ~10 ms of scheduling and transfer per worker, so a 2 s chunk keeps the overhead
#: near 0.5 %, and under 10 % as long as a chunk's round trip costs less than 0.2 s (a slow network).
CHUNK_TARGET_S: float = 2.0

#: Chunks are at most (runs left) / (this x workers) long, so the last chunks end close together
#: and a dead worker costs little repeated work.
CHUNKS_PER_WORKER: int = 4


class ExecutorError(RuntimeError):
    """The executor cannot run (engine not installed, scheduler unreachable or lost, code mismatch)."""


def chunk_size(
    expected_episode_s: float,
    runs_left: int,
    workers: int,
    *,
    target_chunk_s: float = CHUNK_TARGET_S,
    chunks_per_worker: int = CHUNKS_PER_WORKER,
) -> int:
    """Runs per chunk: enough for ``target_chunk_s`` of work, few enough to balance the tail.

    ``ceil(target_chunk_s / expected_episode_s)``, capped at ``runs_left // (chunks_per_worker *
    workers)`` (every worker gets several chunks of what is left), and at least 1.

    Args:
        expected_episode_s: Expected wall time of one run [s] (the median of finished runs).
        runs_left: Runs not yet sent.
        workers: Worker threads of the cluster (>= 1).
        target_chunk_s: Wall time a chunk should take [s].
        chunks_per_worker: Chunks each worker should still get from what is left.

    Returns:
        Chunk length, >= 1.
    """
    if not (math.isfinite(expected_episode_s) and expected_episode_s > 0.0):
        return 1
    want = math.ceil(target_chunk_s / expected_episode_s)
    cap = max(1, runs_left // (chunks_per_worker * max(1, workers)))
    return max(1, min(want, cap))


class Executor(abc.ABC):
    """Runs a study's runs somewhere and hands each result back to the caller as it arrives."""

    #: Short description for messages (``"local, 2 processes"``, ``"dask tcp://...:8786"``).
    description: str = ""

    @abc.abstractmethod
    def run(self, todo: Sequence[RunSpec], work: WorkFn, finish: FinishFn, fail: FailFn) -> None:
        """Execute every run of ``todo``; call ``finish`` or ``fail`` exactly once per run.

        Raises:
            ExecutorError: The engine cannot run them (nothing of ``todo`` is lost: a run whose
                ``finish`` was not called is simply not done).
            BaseException: Whatever interrupts the caller (SIGTERM's ``StudyTerminated``): pending
                work is cancelled before it propagates.
        """

    def start(self) -> None:  # noqa: B027 - optional hook
        """Get ready (connect); called before the progress bar, so its errors come first."""

    def close(self) -> None:  # noqa: B027 - optional hook
        """Release connections (not the cluster itself)."""

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# --------------------------------------------------------------------------------------------------
# local: the study runner's process pool (moved here unchanged from runner.py)


def _mp_context() -> multiprocessing.context.BaseContext:
    methods = multiprocessing.get_all_start_methods()
    return multiprocessing.get_context("forkserver" if "forkserver" in methods else "spawn")


def _ignore_sigint() -> None:
    """Workers leave Ctrl-C to the main process, which stops them (no traceback from every worker)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _new_pool(jobs: int) -> ProcessPoolExecutor:
    return ProcessPoolExecutor(max_workers=jobs, mp_context=_mp_context(), initializer=_ignore_sigint)


def _kill_pool(pool: ProcessPoolExecutor) -> None:
    """Cancel pending work and terminate the worker processes now (not after their current run)."""
    procs = list((getattr(pool, "_processes", None) or {}).values())  # private, but the only handle
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in procs:
        with contextlib.suppress(Exception):
            if proc.is_alive():
                proc.terminate()
    for proc in procs:
        with contextlib.suppress(Exception):
            proc.join(timeout=5.0)


class LocalExecutor(Executor):
    """This machine: ``jobs`` worker processes (``forkserver``/``spawn``), or this process for 1.

    Worker deaths. A worker process that dies (``os._exit``, a segfault, the OOM killer) breaks the
    whole process pool, and every run in flight fails with it. Those runs are not recorded: the pool
    is rebuilt and they are rerun one at a time, so the run that kills a worker is identified; it is
    recorded as an error once it has been in flight at :data:`MAX_WORKER_KILLS` worker deaths. With
    ``jobs == 1`` (or a single run) episodes run in this process, so a hard exit ends the study.

    Args:
        jobs: Worker processes (>= 1).
    """

    def __init__(self, jobs: int = 1) -> None:
        if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
            raise ValueError(f"jobs must be an integer >= 1, got {jobs!r}")
        self.jobs = jobs
        self.description = "local, in this process" if jobs == 1 else f"local, {jobs} processes"

    def run(self, todo: Sequence[RunSpec], work: WorkFn, finish: FinishFn, fail: FailFn) -> None:
        if self.jobs <= 1 or len(todo) <= 1:
            batch = getattr(work, "batch", None)
            if callable(batch) and _batch_size(work) > 1:  # lockstep batches, each row as its run ends
                for result in batch(todo):
                    finish(*result)
            else:
                for spec in todo:
                    finish(*work(spec))
        else:
            self._run_pool(todo, work, finish, fail)

    def _run_pool(self, todo: Sequence[RunSpec], work: WorkFn, finish: FinishFn, fail: FailFn) -> None:
        jobs = self.jobs
        size = _batch_size(work)
        queue: deque[RunSpec] = deque(todo)
        suspects: deque[RunSpec] = deque()  # in flight when a worker died: rerun one at a time
        strikes: dict[tuple, int] = {}
        pending: dict[Future, list[RunSpec]] = {}
        lost: list[RunSpec] = []  # in flight in the pool that just broke
        pool = _new_pool(jobs)

        def submit(specs: list[RunSpec]) -> None:
            try:
                pending[pool.submit(_run_chunk, work, specs)] = specs
            except BrokenProcessPool:
                lost.extend(specs)

        def collect(fut: Future, specs: list[RunSpec]) -> None:
            try:
                results = fut.result()
            except BrokenProcessPool:
                lost.extend(specs)
                return
            except Exception as exc:  # noqa: BLE001 - e.g. the result could not be pickled
                for spec in specs:
                    fail(spec, f"worker failed: {type(exc).__name__}: {exc}")
                return
            for spec, (_, row, path) in zip(specs, results, strict=True):
                finish(spec, row, path)

        try:
            while queue or suspects or pending:
                if not pending and suspects:
                    submit([suspects.popleft()])  # alone in the pool
                elif not suspects:
                    # Keep a bounded number of tasks in flight so an interrupt cancels little work; a task is
                    # one lockstep batch, shorter near the end so the workers finish close together.
                    while queue and len(pending) < 2 * jobs and not lost:
                        k = max(1, min(size, len(queue) // (CHUNKS_PER_WORKER * jobs)))
                        submit([queue.popleft() for _ in range(k)])
                if pending:
                    done, _ = wait(pending, return_when=FIRST_COMPLETED)
                    for fut in done:
                        collect(fut, pending.pop(fut))
                if lost:
                    # A worker died: the pool is broken and every future still pending fails with it;
                    # keep the results that made it back, rerun the rest on a new pool.
                    wait(pending, timeout=60.0)
                    for fut, specs in list(pending.items()):
                        if fut.done():
                            collect(fut, specs)
                        else:
                            lost.extend(specs)
                    pending.clear()
                    _kill_pool(pool)
                    for spec in lost:
                        strikes[spec.key] = strikes.get(spec.key, 0) + 1
                        if strikes[spec.key] >= MAX_WORKER_KILLS:
                            fail(spec, f"worker process died {strikes[spec.key]} times running this run "
                                       "(BrokenProcessPool)")
                        else:
                            suspects.append(spec)
                    print(
                        f"warning: a worker process died; {len(suspects)} run(s) in flight are rerun one at a time",
                        file=sys.stderr,
                    )
                    lost.clear()
                    pool = _new_pool(jobs)
        except BaseException:
            _kill_pool(pool)
            raise
        pool.shutdown(wait=True)


# --------------------------------------------------------------------------------------------------
# dask: an existing dask.distributed scheduler


def _batch_size(work: WorkFn) -> int:
    """Runs per lockstep batch of a work function (its ``batch_size``, e.g.
    :class:`bsc_qp.study.runner.RunWork`'s), 1 for a plain function."""
    size = getattr(work, "batch_size", 1)
    return size if isinstance(size, int) and size >= 1 else 1


def _run_chunk(work: WorkFn, specs: list[RunSpec]) -> list[tuple[RunSpec, dict[str, Any], dict[str, Any] | None]]:
    """Executed in a pool or Dask worker: the chunk's runs in order, as lockstep batches when ``work`` has a
    ``batch(specs)`` method (:class:`bsc_qp.study.runner.RunWork`), else one after the other (``work`` never
    raises ``Exception``)."""
    batch = getattr(work, "batch", None)
    if callable(batch) and len(specs) > 1:
        return list(batch(specs))
    return [work(spec) for spec in specs]


def code_fingerprint() -> str:
    """SHA-256 (first 16 hex digits) over the installed ``bsc_qp`` package's ``.py`` files (names and bytes).

    The client compares it with every worker's, because identical rows need identical code.
    """
    root = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    for p in sorted(root.rglob("*.py")):
        h.update(p.relative_to(root).as_posix().encode())
        h.update(p.read_bytes())
    return h.hexdigest()[:16]


def _import_distributed() -> Any:
    try:
        import distributed
    except ImportError as exc:
        raise ExecutorError(
            "the dask executor needs the cluster extra: pip install 'bsc-qp[cluster]' "
            f"(import distributed failed: {exc})"
        ) from exc
    return distributed


class DaskExecutor(Executor):
    """Runs on an existing ``dask.distributed`` scheduler, in chunks, results as each chunk returns.

    Chunks. The first wave sends single runs (two per worker thread in flight); after that each chunk
    holds :func:`chunk_size` runs for the median wall time of the runs finished so far, so the
    scheduling overhead stays near ``10 ms / CHUNK_TARGET_S`` (measured, ``docs/cluster.md``). At most
    two chunks per worker thread are in flight, so SIGTERM cancels little work.

    Dead workers. The scheduler reschedules the chunks of a worker that dies on the other workers
    (a nanny restarts the worker process). A chunk that was in flight at more than the scheduler's
    ``distributed.scheduler.allowed-failures`` deaths (default 3) comes back as ``KilledWorker``: its runs
    are resubmitted one per task; a single run that comes back as ``KilledWorker`` is rerun *alone* on
    the cluster (the others wait), and only a run that comes back as ``KilledWorker`` while alone is
    recorded as an error (``fail``): it is certainly the one that kills its workers, as with the local
    pool's :data:`MAX_WORKER_KILLS`. Finished runs are never lost: each chunk's rows are written as it
    returns.

    Args:
        address: Scheduler address, ``tcp://HOST:PORT`` (``dask://HOST:PORT`` is accepted too).
        connect_timeout_s: How long to try to reach the scheduler [s].
        target_chunk_s: Wall time one chunk should take [s].
        check_code: Compare :func:`code_fingerprint` of the client and every worker first.
    """

    def __init__(
        self,
        address: str,
        *,
        connect_timeout_s: float = 10.0,
        target_chunk_s: float = CHUNK_TARGET_S,
        check_code: bool = True,
    ) -> None:
        self.address = parse_executor(address)  # tcp://HOST:PORT, or a ValueError naming the value
        if self.address == "local":
            raise ValueError("DaskExecutor needs a scheduler address such as 'dask://127.0.0.1:8786', got 'local'")
        self.connect_timeout_s = connect_timeout_s
        self.target_chunk_s = target_chunk_s
        self.check_code = check_code
        self.description = f"dask {self.address}"
        self.stats: dict[str, int] = {"chunks": 0, "killed_chunks": 0}
        self._distributed = _import_distributed()
        self._client: Any = None

    def _connect(self) -> Any:
        if self._client is not None:
            return self._client
        try:
            client = self._distributed.Client(self.address, timeout=self.connect_timeout_s, set_as_default=False)
        except (OSError, TimeoutError) as exc:
            raise ExecutorError(f"cannot reach the dask scheduler at {self.address}: {exc}") from exc
        if self.check_code:
            mine = code_fingerprint()
            try:
                theirs = client.run(code_fingerprint)
            except Exception as exc:  # noqa: BLE001 - a worker that cannot even import bsc_qp
                client.close()
                raise ExecutorError(f"dask workers at {self.address} cannot run bsc_qp: {exc}") from exc
            wrong = sorted(addr for addr, fp in theirs.items() if fp != mine)
            if wrong:
                client.close()
                raise ExecutorError(
                    f"dask worker(s) {', '.join(wrong)} run other bsc_qp code than this client ({mine}); "
                    "install the same version on every worker (identical rows need identical code)"
                )
        self._client = client
        return client

    def start(self) -> None:
        self._connect()

    def _threads(self, client: Any) -> int:
        try:
            return max(1, sum(client.nthreads().values()))
        except Exception:  # noqa: BLE001 - a transient comm problem: assume one
            return 1

    def run(self, todo: Sequence[RunSpec], work: WorkFn, finish: FinishFn, fail: FailFn) -> None:
        dd = self._distributed
        client = self._connect()
        queue: deque[RunSpec] = deque(todo)
        singles: deque[RunSpec] = deque()  # from a chunk that killed too many workers: one per task
        suspects: deque[RunSpec] = deque()  # a single run that did so too: alone on the cluster
        pending: dict[Any, tuple[list[RunSpec], bool]] = {}  # future -> (its runs, sent alone)
        walls: list[float] = []
        warned_no_workers = False
        arrived = threading.Event()

        def send(specs: list[RunSpec], alone: bool) -> None:
            key = f"bsc-qp-runs-{specs[0].file_stem}-{uuid.uuid4().hex[:8]}"
            fut = client.submit(_run_chunk, work, specs, key=key, pure=False)
            pending[fut] = (specs, alone)
            fut.add_done_callback(lambda _: arrived.set())
            self.stats["chunks"] += 1

        def submit() -> None:
            if suspects:
                if not pending:  # drained: the suspect runs alone, so a death is certainly its own
                    send([suspects.popleft()], alone=True)
                return
            threads = self._threads(client)
            while (queue or singles) and len(pending) < 2 * threads:
                if singles:
                    send([singles.popleft()], alone=False)
                    continue
                k = 1 if not walls else chunk_size(statistics.median(walls[-200:]), len(queue), threads,
                                                  target_chunk_s=self.target_chunk_s)
                send([queue.popleft() for _ in range(min(k, len(queue)))], alone=False)

        def collect(fut: Any, specs: list[RunSpec], alone: bool) -> None:
            try:
                results = fut.result()
            except dd.KilledWorker:
                self.stats["killed_chunks"] += 1
                if alone:
                    fail(specs[0], "dask workers died every time they ran this run, alone on the cluster "
                                   "(KilledWorker: more deaths than the scheduler's "
                                   "distributed.scheduler.allowed-failures)")
                elif len(specs) > 1:
                    print(f"warning: a chunk of {len(specs)} runs was in flight at too many dask worker deaths; "
                          "its runs are resubmitted one per task", file=sys.stderr)
                    singles.extend(specs)
                else:
                    print(f"warning: run {specs[0].file_stem} was in flight at too many dask worker deaths; "
                          "it is rerun alone on the cluster", file=sys.stderr)
                    suspects.append(specs[0])
                return
            except (concurrent.futures.CancelledError, OSError) as exc:
                raise ExecutorError(f"lost the dask scheduler at {self.address} ({type(exc).__name__}: {exc})") from exc
            except Exception as exc:  # noqa: BLE001 - the chunk itself failed (unpickling, a result too large)
                for spec in specs:
                    fail(spec, f"worker failed: {type(exc).__name__}: {exc}")
                return
            for spec, (_, row, path) in zip(specs, results, strict=True):
                wall = row.get("wall_s")
                if isinstance(wall, float) and math.isfinite(wall):
                    walls.append(wall)
                finish(spec, row, path)

        try:
            submit()
            while pending or suspects:
                if not pending:
                    submit()
                    continue
                # a done-callback (from the client's thread) wakes this thread; the timeout keeps it
                # responsive to signals and lets it notice a cluster without workers
                if not arrived.wait(timeout=5.0):
                    with contextlib.suppress(Exception):  # a lost scheduler shows as cancelled futures instead
                        if not warned_no_workers and not client.nthreads():
                            print(f"warning: no dask worker is connected to {self.address}; waiting for one",
                                  file=sys.stderr)
                            warned_no_workers = True
                    continue
                arrived.clear()
                for fut in [f for f in pending if f.done()]:
                    collect(fut, *pending.pop(fut))
                submit()
        except BaseException:
            with contextlib.suppress(Exception):
                client.cancel(list(pending), force=True)
            raise

    def close(self) -> None:
        if self._client is not None:
            with contextlib.suppress(Exception):
                self._client.close()
            self._client = None


class LocalDaskCluster:
    """A Dask scheduler and ``n_workers`` workers on 127.0.0.1, each its own process group.

    Each process is its own process group (so a worker's nanny and worker process can be killed
    together, and Ctrl-C at a terminal does not reach them) but stays in the caller's session: Linux's
    scheduler autogroups share a busy CPU by session, so workers in sessions of their own would get more
    of a shared machine than the caller's local pool and make a comparison with it unfair.

    What ``dask scheduler`` and ``dask worker`` (the commands of the cluster extra) start on a real
    cluster, here on one machine: for the tests, ``benchmarks/bench_cluster.py`` and trying the cluster
    path without one. Each worker is a nanny plus a worker process with one thread (a nanny restarts a
    worker process that dies). Use as a context manager; :meth:`close` kills every process.

    Args:
        folder: Where the scheduler file and the processes' logs go (created).
        n_workers: Worker processes (0: a bare scheduler; :meth:`add_worker` adds them).
        env: Extra environment of every process (e.g. ``PYTHONPATH`` so the workers find a test's
            episode function, or ``DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES``).
        start_timeout_s: How long the scheduler and the workers may take to come up [s].

    Raises:
        ExecutorError: The extra is missing, or the cluster did not come up in time (the logs' tail).
    """

    def __init__(
        self,
        folder: str | Path,
        n_workers: int = 2,
        *,
        env: dict[str, str] | None = None,
        start_timeout_s: float = 60.0,
    ) -> None:
        dd = _import_distributed()
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.env = {**os.environ, **(env or {})}
        self.file = self.folder / "scheduler.json"
        self.file.unlink(missing_ok=True)
        self.workers: list[subprocess.Popen[bytes]] = []
        self.scheduler = self._spawn(
            "dask_scheduler", "--host", "127.0.0.1", "--port", "0", "--dashboard-address", ":0",
            "--scheduler-file", str(self.file), name="scheduler",
        )
        try:
            deadline = time.monotonic() + start_timeout_s
            while not self.file.exists():
                if time.monotonic() > deadline or self.scheduler.poll() is not None:
                    raise ExecutorError(f"the dask scheduler did not start: {self._log_tail('scheduler')}")
                time.sleep(0.05)
            for _ in range(100):  # written by the scheduler itself: wait until it parses
                try:
                    self.address: str = json.loads(self.file.read_text())["address"]
                    break
                except (ValueError, KeyError):
                    time.sleep(0.05)
            self.workers = [self.add_worker(i) for i in range(n_workers)]
            with dd.Client(self.address, timeout=start_timeout_s, set_as_default=False) as client:
                if n_workers == 0:  # a bare scheduler (workers come later, add_worker)
                    return
                try:
                    client.wait_for_workers(n_workers, timeout=start_timeout_s)
                except TimeoutError as exc:
                    raise ExecutorError(f"dask workers did not start: {self._log_tail('worker0')}") from exc
        except BaseException:
            self.close()
            raise

    def _log_tail(self, name: str) -> str:
        try:
            return (self.folder / f"{name}.log").read_text(errors="replace")[-1500:]
        except OSError:
            return "(no log)"

    def _spawn(self, module: str, *args: str, name: str) -> subprocess.Popen[bytes]:
        with open(self.folder / f"{name}.log", "wb") as log:  # the child keeps its own descriptor
            return subprocess.Popen(
                [sys.executable, "-m", f"distributed.cli.{module}", *args],
                stdout=log, stderr=subprocess.STDOUT, env=self.env, process_group=0, cwd=self.folder,
            )

    def add_worker(self, i: int) -> subprocess.Popen[bytes]:
        """Start worker ``i`` (a nanny and its worker process, one thread); returns its ``Popen``."""
        return self._spawn(
            "dask_worker", "--scheduler-file", str(self.file), "--nthreads", "1", "--nworkers", "1",
            "--host", "127.0.0.1", "--no-dashboard", "--death-timeout", "30", "--name", f"w{i}", name=f"worker{i}",
        )

    def kill_worker(self, i: int) -> None:
        """SIGKILL worker ``i``'s whole process group (nanny and worker process): a machine that dies."""
        with contextlib.suppress(ProcessLookupError):
            os.killpg(self.workers[i].pid, signal.SIGKILL)

    def close(self) -> None:
        """Stop every process (SIGTERM to each group, SIGKILL after 10 s)."""
        procs = [*self.workers, self.scheduler]
        for p in procs:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(p.pid, signal.SIGTERM)
        for p in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(p.pid, signal.SIGKILL)
                p.wait(timeout=10)

    def __enter__(self) -> LocalDaskCluster:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# --------------------------------------------------------------------------------------------------
# naming an executor


def parse_executor(text: str) -> str:
    """Check an ``--executor`` value and return it normalised (``"local"`` or ``"tcp://HOST:PORT"``).

    Raises:
        ValueError: Anything else, naming the value (``ray://`` gets the reason Dask was chosen).
    """
    if not isinstance(text, str):
        raise ValueError(f"executor must be a string such as 'local' or 'dask://HOST:PORT', got {text!r}")
    value = text.strip()
    if value == "local":
        return value
    scheme, sep, rest = value.partition("://")
    if not sep:
        raise ValueError(f"unknown executor {text!r}; use 'local' or 'dask://HOST:PORT'")
    if scheme == "ray":
        raise ValueError(f"executor {text!r}: Ray is not supported; bsc_qp's cluster engine is Dask "
                         "(measured, docs/cluster.md): start a dask scheduler and use 'dask://HOST:PORT'")
    if scheme not in ("dask", "tcp"):
        raise ValueError(f"unknown executor scheme {scheme!r} in {text!r}; use 'local' or 'dask://HOST:PORT'")
    host, colon, port = rest.rpartition(":")
    if not colon or not host or "/" in rest:
        raise ValueError(f"executor {text!r} needs HOST:PORT, e.g. 'dask://127.0.0.1:8786'")
    try:
        port_n = int(port)
    except ValueError:
        port_n = -1
    if not 1 <= port_n <= 65535:
        raise ValueError(f"executor {text!r}: port {port!r} is not an integer in 1..65535")
    return f"tcp://{host}:{port_n}"


def make_executor(executor: str | Executor, jobs: int = 1) -> tuple[Executor, bool]:
    """The executor an ``executor=`` argument names, and whether the caller owns (must close) it.

    Args:
        executor: ``"local"``, ``"dask://HOST:PORT"`` (or ``tcp://``), or an :class:`Executor`
            (used as it is, not closed).
        jobs: Worker processes of ``"local"``.

    Raises:
        ValueError: A bad executor name or ``jobs``.
        ExecutorError: ``dask://`` without the cluster extra installed.
    """
    if isinstance(executor, Executor):
        return executor, False
    value = parse_executor(executor)
    if value == "local":
        return LocalExecutor(max(1, jobs) if isinstance(jobs, int) and not isinstance(jobs, bool) else jobs), True
    return DaskExecutor(value), True
