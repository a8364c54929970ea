"""Execute planned runs: in parallel, resumable, one failure never stops a study.

:func:`execute_runs` is the machinery shared by the studies and the control
benchmark; :func:`run_study` plans one of the paper's studies, executes it and
writes the report.

Failed runs. A run whose episode ends without reaching the goal
(``success = False``: time limit or other termination) is kept with the
simulator's metrics as recorded: ``time_s`` is the time at which the episode
ended (the scenario's time limit for a timeout) and ``distance_m`` the distance
driven until then. A run whose episode function *raised* is recorded with
``success = False``, empty (NaN) metrics and the error text in ``error``; the
statistics leave such runs out of every pair (pairwise deletion) and the report
counts them.
"""

from __future__ import annotations

import dataclasses
import json
import math
import multiprocessing
import os
import sys
import time
import traceback
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from pathlib import Path
from typing import Any

from .design import BSC_CONTROLLERS, RunSpec, make_disturbance, parse_controllers, plan_dynamic, plan_validation
from .store import METRIC_KEYS, append_row, read_rows, row_key, save_path, write_json_atomic

__all__ = ["EpisodeFn", "execute_runs", "run_one", "run_study", "STUDIES"]

#: Signature of ``bsc_qp.sim.runner.run_episode`` (interface contract).
EpisodeFn = Callable[..., Any]

#: Study names accepted by :func:`run_study`.
STUDIES: tuple[str, ...] = ("validation", "dynamic")

CSV_NAME = "runs.csv"
RUNS_DIR = "runs"


def _default_episode_fn() -> EpisodeFn:
    from bsc_qp.sim.runner import run_episode  # lazy: the study works against the contract

    return run_episode


def _condition_columns(spec: RunSpec) -> dict[str, Any]:
    c = spec.condition
    return {
        "study": spec.study,
        "operator": spec.operator,
        "scenario": spec.scenario,
        "condition": c.name,
        "controller": spec.controller,
        "seed": spec.seed,
        "order": spec.order,
        "delay_s": c.delay_s,
        "delay_min_s": c.delay_range_s[0] if c.delay_range_s else None,
        "delay_max_s": c.delay_range_s[1] if c.delay_range_s else None,
        "visual_delay_s": c.visual_delay_s,
        "visual_delay_min_s": c.visual_delay_range_s[0] if c.visual_delay_range_s else None,
        "visual_delay_max_s": c.visual_delay_range_s[1] if c.visual_delay_range_s else None,
        "drift_rad_per_s": c.drift_rad_per_s,
    }


def _metric_value(key: str, value: Any) -> Any:
    if key == "success":
        return bool(value)
    if key in ("collisions", "robot_at_fault_collisions", "fallback_count"):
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
    row = _condition_columns(spec)
    start = time.perf_counter()
    try:
        fn = episode_fn if episode_fn is not None else _default_episode_fn()
        record = fn(
            spec.scenario,
            spec.controller,
            operator=spec.operator_params,
            disturbance=make_disturbance(spec.condition),
            seed=spec.seed,
            record_series=True,
        )
        metrics = dict(record.metrics)
        for key in METRIC_KEYS:
            row[key] = _metric_value(key, metrics.get(key))
        row["error"] = ""
        series = getattr(record, "series", None) or {}
        path = None
        if "x" in series and "y" in series:
            t = series.get("t", range(len(series["x"])))
            path = {"t": t, "x": series["x"], "y": series["y"], "geometry": getattr(record, "geometry", {})}
    except Exception as exc:  # noqa: BLE001 - one bad run must not stop the study
        for key in METRIC_KEYS:
            row[key] = None
        row["success"] = False
        tb = traceback.extract_tb(exc.__traceback__)
        where = f" at {tb[-1].filename.rsplit('/', 1)[-1]}:{tb[-1].lineno}" if tb else ""
        row["error"] = f"{type(exc).__name__}: {exc}{where}"
        path = None
    row["wall_s"] = time.perf_counter() - start
    return row, path


def _worker(spec: RunSpec, episode_fn: EpisodeFn | None) -> tuple[RunSpec, dict[str, Any], dict[str, Any] | None]:
    row, path = run_one(spec, episode_fn)
    return spec, row, path


def _record(out: Path, spec: RunSpec, row: dict[str, Any], path: dict[str, Any] | None, save_paths: bool) -> None:
    row = dict(row)
    row["path_file"] = ""
    if path is not None and save_paths:
        rel = f"{RUNS_DIR}/{spec.file_stem}.npz"
        save_path(out / rel, path["t"], path["x"], path["y"], path["geometry"])
        row["path_file"] = rel
    append_row(out / CSV_NAME, row)


def _mp_context() -> multiprocessing.context.BaseContext:
    methods = multiprocessing.get_all_start_methods()
    return multiprocessing.get_context("forkserver" if "forkserver" in methods else "spawn")


def execute_runs(
    specs: Sequence[RunSpec],
    out_dir: str | os.PathLike[str],
    *,
    episode_fn: EpisodeFn | None = None,
    jobs: int = 1,
    progress: bool = False,
    retry_errors: bool = False,
    save_paths: bool = True,
) -> dict[str, int]:
    """Execute the runs not yet in ``out_dir/runs.csv``, appending each as it finishes.

    Args:
        specs: Runs to do.
        out_dir: Study folder (created).
        episode_fn: ``run_episode``-compatible function; default the simulator's. With
            ``jobs > 1`` it must be picklable (a module-level function).
        jobs: Worker processes (``forkserver``/``spawn`` context; each imports the simulator).
            1 = run in this process.
        progress: Show a tqdm progress bar on stderr.
        retry_errors: Also redo runs recorded with an error (the new row replaces the old).
        save_paths: Save each run's path under ``out_dir/runs/`` (needed for trajectory plots).

    Returns:
        Counts: ``planned``, ``skipped`` (already in the CSV), ``done``, ``errors`` (among done).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    existing = {row_key(r): r for r in read_rows(out / CSV_NAME)}
    todo = [s for s in specs if s.key not in existing or (retry_errors and existing[s.key]["error"])]
    counts = {"planned": len(specs), "skipped": len(specs) - len(todo), "done": 0, "errors": 0}
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(todo), file=sys.stderr, desc="runs", unit="run", dynamic_ncols=True)

    def finish(spec: RunSpec, row: dict[str, Any], path: dict[str, Any] | None) -> None:
        _record(out, spec, row, path, save_paths)
        counts["done"] += 1
        counts["errors"] += bool(row["error"])
        if bar is not None:
            bar.update(1)
            bar.set_postfix(errors=counts["errors"])

    try:
        if jobs <= 1 or len(todo) <= 1:
            for spec in todo:
                finish(*_worker(spec, episode_fn))
        else:
            _run_parallel(todo, episode_fn, jobs, finish)
    finally:
        if bar is not None:
            bar.close()
    return counts


def _run_parallel(
    todo: Sequence[RunSpec],
    episode_fn: EpisodeFn | None,
    jobs: int,
    finish: Callable[[RunSpec, dict[str, Any], dict[str, Any] | None], None],
) -> None:
    pool = ProcessPoolExecutor(max_workers=jobs, mp_context=_mp_context())
    pending: dict[Future, RunSpec] = {}
    queue = list(reversed(todo))
    try:
        # Keep a bounded number of tasks in flight so an interrupt cancels little work.
        while queue or pending:
            while queue and len(pending) < 2 * jobs:
                spec = queue.pop()
                pending[pool.submit(_worker, spec, episode_fn)] = spec
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                spec = pending.pop(fut)
                try:
                    _, row, path = fut.result()
                except Exception as exc:  # noqa: BLE001 - e.g. a worker died
                    row, path = _worker_crash_row(spec, exc), None
                finish(spec, row, path)
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown(wait=True)


def _worker_crash_row(spec: RunSpec, exc: BaseException) -> dict[str, Any]:
    row = _condition_columns(spec)
    for key in METRIC_KEYS:
        row[key] = None
    row["success"] = False
    row["error"] = f"worker failed: {type(exc).__name__}: {exc}"
    row["wall_s"] = None
    return row


def _operator_record(params: Any) -> Any:
    if params is None:
        return None
    if dataclasses.is_dataclass(params):
        return dataclasses.asdict(params)
    return repr(params)


def run_study(
    study: str,
    out_dir: str | os.PathLike[str],
    *,
    controllers: Sequence[str] = BSC_CONTROLLERS,
    n_operators: int | None = None,
    seed: int = 0,
    jobs: int = 1,
    progress: bool = False,
    episode_fn: EpisodeFn | None = None,
    operators_fn: Callable[[int, int], Sequence[Any]] | None = None,
    retry_errors: bool = False,
    report: bool = True,
) -> dict[str, int]:
    """Plan, execute (resuming) and report one of the paper's studies.

    Args:
        study: ``"validation"`` (paper Sec. IV) or ``"dynamic"`` (paper Sec. V).
        out_dir: Output folder; a rerun into the same folder skips finished runs.
        controllers: BSC controllers (subset of ``qp``, ``linear``, ``linear-angular``).
        n_operators: Simulated operators; default the paper's 12 / 14.
        seed: Study seed (operators, run seeds, condition orders derive from it).
        jobs: Worker processes.
        progress: tqdm progress bar on stderr.
        episode_fn: ``run_episode`` replacement (tests); default the simulator's.
        operators_fn: ``sample_operators`` replacement (tests); default the simulator's.
        retry_errors: Redo runs that were recorded with an error.
        report: Write ``summary.json``, ``report.md`` and the figures afterwards.

    Returns:
        Counts from :func:`execute_runs`.

    Raises:
        ValueError: Unknown study or controller, or ``out_dir`` holds runs of this study made
            with another seed (mixing them would break the pairing).
    """
    controllers = parse_controllers(controllers)
    if study == "validation":
        specs = plan_validation(controllers, n_operators or 12, seed, operators_fn)
    elif study == "dynamic":
        specs = plan_dynamic(controllers, n_operators or 14, seed, operators_fn)
    else:
        raise ValueError(f"unknown study {study!r}; choose from {list(STUDIES)}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    planned = {(s.operator, s.condition.name): s.seed for s in specs}
    clash = [
        r
        for r in read_rows(out / CSV_NAME)
        if r["study"] == study and planned.get((r["operator"], r["condition"]), r["seed"]) != r["seed"]
    ]
    if clash:
        raise ValueError(
            f"{out / CSV_NAME} already holds {len(clash)} {study} runs made with another study seed; "
            "use another output folder"
        )
    ops_path = out / "operators.json"
    ops_all = json.loads(ops_path.read_text()) if ops_path.exists() else {}
    seen: dict[int, Any] = {}
    for s in specs:
        seen.setdefault(s.operator, _operator_record(s.operator_params))
    ops_all[study] = {"seed": seed, "operators": [seen[k] for k in sorted(seen)]}
    write_json_atomic(ops_path, ops_all)
    counts = execute_runs(specs, out, episode_fn=episode_fn, jobs=jobs, progress=progress, retry_errors=retry_errors)
    if report:
        from .report import write_report

        write_report(out)
    return counts
