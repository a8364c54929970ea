"""Execute planned runs: in parallel, resumable, one failure never stops a study.

:func:`execute_runs` is the machinery behind every study and sweep; the one pipeline that plans, checks the
folder, writes its metadata, calls it and reports is :func:`bsc_qp.study.sweep.run_sweep` (``bsc-qp study NAME``
is :func:`bsc_qp.study.sweep.run_study`: a shipped sweep file with the options as overrides).

Failed runs. A run whose episode ends without reaching the goal
(``success = False``: time limit or other termination) is kept with the
simulator's metrics as recorded: ``time_s`` is the time at which the episode
ended (the scenario's time limit for a timeout) and ``distance_m`` the distance
driven until then. A run whose episode function *raised* is recorded with
``success = False``, empty (NaN) metrics and the error text in ``error``; the
statistics leave such runs out of every pair (pairwise deletion) and the report
counts them.

Where runs execute. ``executor="local"`` (default): this process or a pool of
``jobs`` worker processes; ``executor="dask://HOST:PORT"``: an existing Dask
cluster, in chunks (:mod:`bsc_qp.study.executors`, ``docs/cluster.md``). Only this
process writes the study folder, so the store and the resume rule are the same.

Dead workers and signals. A worker process that dies (``os._exit``, a crash) costs
only the run that killed it: the runs in flight with it are rerun on a rebuilt
pool, one at a time, and only a run that is in flight at
:data:`MAX_WORKER_KILLS` worker deaths is recorded as an error (on a Dask cluster:
rescheduled by the scheduler; a chunk that keeps killing workers is split into
single runs, and a single run that does is an error). SIGTERM stops the
workers (on a cluster: cancels the study's pending chunks) and raises
:class:`StudyTerminated` (exit code 143) with every finished row kept; a rerun resumes.
"""

from __future__ import annotations

import contextlib
import math
import os
import signal
import sys
import threading
import time
import traceback
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

from .design import RunSpec, make_disturbance
from .executors import MAX_WORKER_KILLS, Executor, ExecutorError, make_executor
from .store import METRIC_KEYS, append_row, read_rows, row_key, save_path

__all__ = [
    "EpisodeFn",
    "ExecutorError",
    "MAX_WORKER_KILLS",
    "RunWork",
    "StudyTerminated",
    "execute_runs",
    "run_one",
]

#: Signature of ``bsc_qp.sim.runner.run_episode`` (interface contract).
EpisodeFn = Callable[..., Any]

CSV_NAME = "runs.csv"
RUNS_DIR = "runs"


def _default_episode_fn() -> EpisodeFn:
    from bsc_qp.sim.runner import run_episode  # lazy: the study works against the contract

    return run_episode


def _condition_columns(spec: RunSpec) -> dict[str, Any]:
    c = spec.condition
    return {
        "study": spec.study,
        "source": "sim",
        "operator": spec.operator,
        "scenario": spec.scenario,
        "condition": c.name,
        "controller": spec.controller,
        "seed": spec.seed,
        "replicate": spec.replicate,
        "order": spec.order,
        "delay_s": c.delay_s,
        "delay_min_s": c.delay_range_s[0] if c.delay_range_s else None,
        "delay_max_s": c.delay_range_s[1] if c.delay_range_s else None,
        "visual_delay_s": c.visual_delay_s,
        "visual_delay_min_s": c.visual_delay_range_s[0] if c.visual_delay_range_s else None,
        "visual_delay_max_s": c.visual_delay_range_s[1] if c.visual_delay_range_s else None,
        "drift_rad_per_s": c.drift_rad_per_s,
        "drift_model": c.drift_model,
    }


def _metric_value(key: str, value: Any) -> Any:
    if key == "success":
        return bool(value)
    if key in ("collisions", "robot_at_fault_collisions", "person_approaching_collisions", "fallback_count"):
        try:
            return int(value)
        except (TypeError, ValueError):
            return None
    try:
        v = float(value)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def run_one(spec: RunSpec, episode_fn: EpisodeFn | None = None) -> tuple[dict[str, Any], dict[str, Any] | None]:
    """Execute one run; never raises an ``Exception`` (a raising episode becomes a failed row).

    Args:
        spec: The run.
        episode_fn: Function with ``run_episode``'s signature; default the simulator's.

    Returns:
        ``(row, path)``: the CSV row without ``path_file``, and ``{"t", "x", "y", "geometry"}``
        or None when the episode raised or recorded no series.
    """
    start = time.perf_counter()
    try:
        fn = episode_fn if episode_fn is not None else _default_episode_fn()
        record = fn(spec.scenario, spec.controller, **_episode_kwargs(spec))
        row, path = _record_row(spec, record)
    except Exception as exc:  # noqa: BLE001 - one bad run must not stop the study
        row, path = _error_row(spec, exc), None
    row["wall_s"] = time.perf_counter() - start
    return row, path


def _episode_kwargs(spec: RunSpec) -> dict[str, Any]:
    """The episode function's keyword arguments of a run (scenario and controller are passed first)."""
    return {"operator": spec.operator_params, "disturbance": make_disturbance(spec.condition), "seed": spec.seed,
            "record_series": True}


def _record_row(spec: RunSpec, record: Any) -> tuple[dict[str, Any], dict[str, Any] | None]:
    """A finished episode's CSV row (without ``wall_s`` and ``path_file``) and its path (or None)."""
    row = _condition_columns(spec)
    metrics = dict(record.metrics)
    for key in METRIC_KEYS:
        row[key] = _metric_value(key, metrics.get(key))
    row["error"] = ""
    series = getattr(record, "series", None) or {}
    path = None
    if "x" in series and "y" in series:
        t = series.get("t", range(len(series["x"])))
        path = {"t": t, "x": series["x"], "y": series["y"], "geometry": getattr(record, "geometry", {})}
    return row, path


def _error_row(spec: RunSpec, exc: BaseException) -> dict[str, Any]:
    """The row of a run whose episode raised (NaN metrics, the error and where it was raised)."""
    row = _condition_columns(spec)
    for key in METRIC_KEYS:
        row[key] = None
    row["success"] = False
    tb = traceback.extract_tb(exc.__traceback__)
    where = f" at {tb[-1].filename.rsplit('/', 1)[-1]}:{tb[-1].lineno}" if tb else ""
    row["error"] = f"{type(exc).__name__}: {exc}{where}"
    return row


def _worker(spec: RunSpec, episode_fn: EpisodeFn | None) -> tuple[RunSpec, dict[str, Any], dict[str, Any] | None]:
    row, path = run_one(spec, episode_fn)
    return spec, row, path


def _simulator_scenarios(episode_fn: EpisodeFn | None) -> Mapping[str, Any] | None:
    """How the simulator's own episode function names scenarios, when ``episode_fn`` is it (None: built-in
    names as they are; a sweep's scenario-mapping wrapper without an inner function: its mapping, label ->
    loaded scenario), else None (another function: its runs go one by one)."""
    if episode_fn is None:
        return {}
    scenarios = getattr(episode_fn, "scenarios", None)
    if isinstance(scenarios, Mapping) and getattr(episode_fn, "episode_fn", False) is None:
        return scenarios
    return None


class RunWork:
    """The work function of a study: ``work(spec)`` runs one run; ``work.batch(specs)`` runs a chunk.

    Picklable (it goes to the pool's workers and the Dask workers). With the simulator's own episodes
    (``episode_fn`` None, or a sweep's scenario wrapper of them) a chunk runs as lockstep batches of
    ``batch_size`` episodes (:mod:`bsc_qp.sim.batch`); with any other episode function, and with
    ``batch_size == 1``, one run after the other. The rows are the same either way, wall time aside.

    Args:
        episode_fn: ``run_episode``-compatible function; None: the simulator's.
        batch_size: Episodes per lockstep batch (>= 1); default ``BSC_QP_BATCH``, else 1
            (:func:`bsc_qp.sim.batch.batch_size`, read in the calling process).

    Attributes:
        batch_size: Episodes per lockstep batch; 1 when the runs cannot be batched (executors send single runs).
    """

    def __init__(self, episode_fn: EpisodeFn | None = None, batch_size: int | None = None) -> None:
        self.episode_fn = episode_fn
        self._scenarios = _simulator_scenarios(episode_fn)
        if batch_size is None:
            from bsc_qp.sim.batch import batch_size as from_env  # lazy: the study works against the contract

            batch_size = from_env() if self._scenarios is not None else 1
        if isinstance(batch_size, bool) or not isinstance(batch_size, int) or batch_size < 1:
            raise ValueError(f"batch_size must be an integer >= 1, got {batch_size!r}")
        self.batch_size = batch_size if self._scenarios is not None else 1

    def __call__(self, spec: RunSpec) -> tuple[RunSpec, dict[str, Any], dict[str, Any] | None]:
        return _worker(spec, self.episode_fn)

    def batch(self, specs: Sequence[RunSpec]) -> Iterator[tuple[RunSpec, dict[str, Any], dict[str, Any] | None]]:
        """Every run of ``specs``, in that order, each yielded as soon as it and the runs before it are done;
        never raises an ``Exception`` (a raising episode is its own error row, as in :func:`run_one`)."""
        size = self.batch_size
        for lo in range(0, len(specs), size):
            part = specs[lo : lo + size]
            if len(part) == 1 or self._scenarios is None:
                yield from (self(spec) for spec in part)
            else:
                yield from self._lockstep(part)

    def _lockstep(self, specs: Sequence[RunSpec]) -> Iterator[tuple[RunSpec, dict[str, Any], dict[str, Any] | None]]:
        from bsc_qp.sim.batch import run_episodes  # lazy: study -> sim only when simulating

        assert self._scenarios is not None
        done: dict[int, tuple[RunSpec, dict[str, Any], dict[str, Any] | None]] = {}
        requests: list[dict[str, Any]] = []
        where: list[int] = []
        for i, spec in enumerate(specs):
            start = time.perf_counter()
            try:
                kwargs = _episode_kwargs(spec)
            except Exception as exc:  # noqa: BLE001 - as run_one: a bad condition is this run's error row
                row = _error_row(spec, exc)
                row["wall_s"] = time.perf_counter() - start
                done[i] = (spec, row, None)
                continue
            requests.append({"scenario": self._scenarios.get(spec.scenario, spec.scenario),
                             "controller": spec.controller, **kwargs})
            where.append(i)
        nxt = 0
        for j, outcome in run_episodes(requests):
            spec = specs[where[j]]
            start = time.perf_counter()
            if isinstance(outcome, Exception):
                row, path = _error_row(spec, outcome), None
                own = 0.0
            else:
                try:
                    row, path = _record_row(spec, outcome)
                except Exception as exc:  # noqa: BLE001 - as run_one
                    row, path = _error_row(spec, exc), None
                own = float(outcome.timing.get("wall_s", 0.0))
            row["wall_s"] = own + (time.perf_counter() - start)  # the episode's own time, not the batch's
            done[where[j]] = (spec, row, path)
            while nxt in done:
                yield done.pop(nxt)
                nxt += 1
        while nxt in done:
            yield done.pop(nxt)
            nxt += 1


def _record(out: Path, spec: RunSpec, row: dict[str, Any], path: dict[str, Any] | None, save_paths: bool) -> None:
    row = dict(row)
    row["path_file"] = ""
    if path is not None and save_paths:
        rel = f"{RUNS_DIR}/{spec.file_stem}.npz"
        save_path(out / rel, path["t"], path["x"], path["y"], path["geometry"])
        row["path_file"] = rel
    append_row(out / CSV_NAME, row)


class StudyTerminated(SystemExit):
    """Raised in the main process when it receives SIGTERM during :func:`execute_runs`.

    A :class:`SystemExit` with code ``128 + signal number`` (143 for SIGTERM, the shell's
    convention), raised after the worker pool has been shut down and its processes
    terminated. Finished runs are in ``runs.csv``; a rerun resumes from them.
    """


class _SigtermGuard:
    """SIGTERM handler for the duration of a study; never interrupts the writing of a row.

    Installed only in the main thread (``signal.signal`` works nowhere else); the previous
    handler is restored on exit.
    """

    def __init__(self) -> None:
        self.previous: Any = None
        self.installed = False
        self.critical = False
        self.pending: int | None = None
        self.fired = False

    def __enter__(self) -> _SigtermGuard:
        if threading.current_thread() is threading.main_thread():
            try:
                # Ctrl-C (SIGINT) stops a study like SIGTERM: one line, finished rows kept, no traceback
                self.previous = {sig: signal.signal(sig, self._handle) for sig in (signal.SIGTERM, signal.SIGINT)}
                self.installed = True
            except (ValueError, OSError):  # e.g. an embedding interpreter without signals
                self.installed = False
        return self

    def __exit__(self, *exc: object) -> None:
        if self.installed:
            for sig, previous in self.previous.items():
                signal.signal(sig, previous if previous is not None else signal.SIG_DFL)
            self.installed = False

    def _handle(self, signum: int, frame: Any) -> None:
        if self.fired:
            return  # already stopping: let the clean-up (terminating the workers) finish
        if self.critical:
            self.pending = signum  # raised when the row is complete
            return
        self.fired = True
        raise StudyTerminated(128 + signum)

    @contextlib.contextmanager
    def critical_section(self) -> Iterator[None]:
        """Defer SIGTERM until the block is done (a row and its path file are written whole)."""
        self.critical = True
        try:
            yield
        finally:
            self.critical = False
        if self.pending is not None:
            signum, self.pending = self.pending, None
            self.fired = True
            raise StudyTerminated(128 + signum)


def execute_runs(
    specs: Sequence[RunSpec],
    out_dir: str | os.PathLike[str],
    *,
    episode_fn: EpisodeFn | None = None,
    jobs: int = 1,
    progress: bool = False,
    retry_errors: bool = False,
    save_paths: bool = True,
    desc: str = "runs",
    executor: str | Executor = "local",
) -> dict[str, int]:
    """Execute the runs not yet in ``out_dir/runs.csv``, appending each as it finishes.

    Where. ``executor="local"`` (default) runs them on this machine: in this process for
    ``jobs == 1``, else in a pool of ``jobs`` worker processes. ``executor="dask://HOST:PORT"``
    sends them, in chunks, to an existing Dask scheduler (``pip install 'bsc-qp[cluster]'``;
    :class:`bsc_qp.study.executors.DaskExecutor`, ``docs/cluster.md``); ``jobs`` is then unused
    (the cluster's workers decide). Rows are the same either way for the same specs, except the
    wall-clock column ``wall_s``. An :class:`~bsc_qp.study.executors.Executor` instance is used as
    given (and not closed). With nothing left to do, no executor is started.

    Worker deaths. With ``jobs > 1`` a worker process that dies (``os._exit``, a segfault,
    the OOM killer) breaks the whole process pool, and every run in flight fails with it. Those
    runs are not recorded: the pool is rebuilt and they are rerun one at a time, so the run that
    kills a worker is identified; it is recorded as an error once it has been in flight at
    :data:`MAX_WORKER_KILLS` worker deaths. The other runs carry on. With ``jobs == 1`` episodes
    run in this process, so a hard exit ends the study (finished runs are kept). On a Dask cluster
    the scheduler reschedules a dead worker's chunk; a chunk that keeps killing workers is split
    into single runs, and a single run that does is recorded as an error.

    SIGTERM. While this function runs, SIGTERM shuts the pool down (pending runs cancelled),
    terminates the worker processes and raises :class:`StudyTerminated` (exit code 143); rows
    already written stay (a row being written is finished first). The previous handler is
    restored afterwards. On a Dask cluster the study's pending chunks are cancelled; the
    cluster's own processes keep running.

    Args:
        specs: Runs to do.
        out_dir: Study folder (created).
        episode_fn: ``run_episode``-compatible function; default the simulator's. With
            ``jobs > 1`` it must be picklable (a module-level function); on a cluster the workers
            must be able to import it.
        jobs: Worker processes (``forkserver``/``spawn`` context; each imports the simulator).
            1 = run in this process.
        progress: Show a tqdm progress bar on stderr.
        retry_errors: Also redo runs recorded with an error (the new row replaces the old).
        save_paths: Save each run's path under ``out_dir/runs/`` (needed for trajectory plots).
        desc: Label of the progress bar.
        executor: ``"local"``, ``"dask://HOST:PORT"`` or an ``Executor``.

    Returns:
        Counts: ``planned``, ``skipped`` (already in the CSV), ``done``, ``errors`` (among done).

    Raises:
        StudyTerminated: On SIGTERM.
        ValueError: A bad ``executor`` name (checked before anything is read or run).
        ExecutorError: The cluster extra is missing, the scheduler cannot be reached or was lost
            (finished rows are kept; a rerun resumes).
    """
    engine, owned = make_executor(executor, jobs)
    try:
        return _execute(specs, Path(out_dir), engine, episode_fn, progress, retry_errors, save_paths, desc)
    finally:
        if owned:
            engine.close()


def _execute(
    specs: Sequence[RunSpec],
    out: Path,
    engine: Executor,
    episode_fn: EpisodeFn | None,
    progress: bool,
    retry_errors: bool,
    save_paths: bool,
    desc: str,
) -> dict[str, int]:
    out.mkdir(parents=True, exist_ok=True)
    existing = {row_key(r): r for r in read_rows(out / CSV_NAME)}
    todo = [s for s in specs if s.key not in existing or (retry_errors and existing[s.key]["error"])]
    counts = {"planned": len(specs), "skipped": len(specs) - len(todo), "done": 0, "errors": 0}
    if not todo:
        return counts
    engine.start()  # e.g. connect to the scheduler: its errors come before the progress bar
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(todo), file=sys.stderr, desc=desc, unit="run", dynamic_ncols=True)

    with _SigtermGuard() as guard:

        def finish(spec: RunSpec, row: dict[str, Any], path: dict[str, Any] | None) -> None:
            with guard.critical_section():
                _record(out, spec, row, path, save_paths)
            counts["done"] += 1
            counts["errors"] += bool(row["error"])
            if bar is not None:
                bar.update(1)
                bar.set_postfix(errors=counts["errors"])

        def fail(spec: RunSpec, message: str) -> None:
            finish(spec, _worker_crash_row(spec, message), None)

        try:
            engine.run(todo, RunWork(episode_fn), finish, fail)
        finally:
            if bar is not None:
                bar.close()
    return counts


def _worker_crash_row(spec: RunSpec, error: str) -> dict[str, Any]:
    row = _condition_columns(spec)
    for key in METRIC_KEYS:
        row[key] = None
    row["success"] = False
    row["error"] = error
    row["wall_s"] = None
    return row
