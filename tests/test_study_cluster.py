"""Study runs on a real Dask cluster on 127.0.0.1: a scheduler and 2 workers as separate processes.

Rows through the cluster equal the rows of a local run (all columns but the wall-clock ``wall_s``),
a killed worker costs no run, a run that kills its worker every time is recorded as an error, SIGTERM
and a lost scheduler keep the finished rows and a rerun resumes; ``bsc-qp sweep --executor`` works.
Skipped only when the cluster extra is missing (``BSC_QP_REQUIRE_CLUSTER=1``, set by CI, turns that
skip into a failure). Every cluster process is torn down at the end, and SIGALRM stops a test that
hangs on the cluster.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import shutil
import signal
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import test_study_fakes as fakes

from bsc_qp.study.executors import (
    DaskExecutor,
    ExecutorError,
    LocalDaskCluster,
    LocalExecutor,
    chunk_size,
    make_executor,
    parse_executor,
)
from bsc_qp.study.runner import StudyTerminated, execute_runs
from bsc_qp.study.store import load_path, read_rows, row_key
from bsc_qp.study.sweep import plan_study, run_study

if os.environ.get("BSC_QP_REQUIRE_CLUSTER") == "1":
    import distributed  # noqa: F401 - CI installs the extra: fail loudly if it did not
else:
    distributed = pytest.importorskip("distributed", reason="cluster extra not installed (pip install -e '.[cluster]')")

TESTS = Path(__file__).resolve().parent
KW = {"controllers": ("qp", "linear"), "n_operators": 2, "seed": 5, "operators_fn": fakes.fake_operators}
HANG_S = 90  # a test that waits longer on the cluster is stopped (SIGALRM)


# ------------------------------------------------------------------------------------------ cluster


def _cluster(folder: Path) -> LocalDaskCluster:
    """Scheduler + 2 workers; the workers find the fake episodes here; one worker death is forgiven, the
    second makes a chunk ``KilledWorker`` (the default 3 makes the worker-killing test slow)."""
    pythonpath = os.pathsep.join(p for p in (str(TESTS), os.environ.get("PYTHONPATH", "")) if p)
    env = {"PYTHONPATH": pythonpath, "DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES": "1"}
    return LocalDaskCluster(folder, 2, env=env)


@contextlib.contextmanager
def _hang_guard(seconds: int = HANG_S) -> Iterator[None]:
    def _alarm(signum: int, frame: Any) -> None:
        raise TimeoutError(f"cluster test still running after {seconds} s")

    previous = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


@pytest.fixture(scope="module")
def cluster(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LocalDaskCluster]:
    with _hang_guard():
        c = _cluster(tmp_path_factory.mktemp("dask"))
    try:
        yield c
    finally:
        c.close()


@pytest.fixture(autouse=True)
def _no_hang() -> Iterator[None]:
    with _hang_guard():
        yield


# ------------------------------------------------------------------------------------------ helpers


def _norm(value: Any) -> Any:
    return None if isinstance(value, float) and math.isnan(value) else value


def _rows(folder: Path) -> dict[tuple, dict[str, Any]]:
    """Rows by resume key, without the wall-clock column (the only timing-dependent one)."""
    rows = read_rows(folder / "runs.csv")
    out = {row_key(r): {k: _norm(v) for k, v in r.items() if k != "wall_s"} for r in rows}
    assert len(out) == len(rows), "a run was written twice"
    return out


def _resume_and_compare(specs, remote, local, address: str, min_kept: int) -> None:
    """An interrupted study kept at least ``min_kept`` rows (not all); a rerun on ``address`` does only the
    rest, and the rows equal a local run's."""
    kept = len(read_rows(remote / "runs.csv"))
    assert min_kept <= kept < len(specs)
    counts = execute_runs(specs, remote, episode_fn=fakes.Slow(0.0), executor=address)
    assert counts["skipped"] == kept and counts["done"] == len(specs) - kept
    execute_runs(specs, local, episode_fn=fakes.fake_episode)
    _assert_same_runs(local, remote)


def _assert_same_runs(a: Path, b: Path) -> None:
    ra, rb = _rows(a), _rows(b)
    assert ra.keys() == rb.keys()
    for key in ra:
        assert ra[key] == rb[key], key
        if ra[key]["path_file"]:
            pa, pb = load_path(a / ra[key]["path_file"]), load_path(b / rb[key]["path_file"])
            assert pa is not None and pb is not None
            for name in ("t", "x", "y"):
                np.testing.assert_array_equal(pa[name], pb[name])


def _when_rows(folder: Path, n: int, action: Any) -> threading.Thread:
    """Call ``action()`` from a thread as soon as ``folder/runs.csv`` holds ``n`` rows."""

    def watch() -> None:
        csv = folder / "runs.csv"
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            if csv.exists() and csv.read_text().count("\n") - 1 >= n:
                action()
                return
            time.sleep(0.01)

    t = threading.Thread(target=watch, daemon=True)
    t.start()
    return t


# ------------------------------------------------------------------------------------------ no cluster needed


def test_executor_names_are_checked():
    assert parse_executor("local") == "local"
    assert parse_executor("dask://127.0.0.1:8786") == "tcp://127.0.0.1:8786"
    assert parse_executor("tcp://node7:8786") == "tcp://node7:8786"
    for bad, words in (("ray://h:10001", "Ray is not supported"), ("dask://h", "HOST:PORT"),
                       ("dask://h:0", "port '0'"), ("dask://h:x", "port 'x'"), ("slurm://h:1", "'slurm'"),
                       ("locall", "'locall'")):
        with pytest.raises(ValueError, match=words):
            parse_executor(bad)
    assert isinstance(make_executor("local", 2)[0], LocalExecutor)
    for bad in ("local", "dask://h", "h:8786"):
        with pytest.raises(ValueError, match=repr(bad)):
            DaskExecutor(bad)


def test_cli_rejects_a_bad_executor_naming_it(capsys):
    from bsc_qp.cli import main

    assert main(["study", "validation", "--executor", "dask://nohost"]) == 2
    assert "dask://nohost" in capsys.readouterr().err


def test_missing_extra_is_a_clear_error(monkeypatch, tmp_path, capsys):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed -> ImportError
    with pytest.raises(ExecutorError, match=r"bsc-qp\[cluster\]"):
        make_executor("dask://127.0.0.1:8786")
    from bsc_qp.cli import main

    assert main(["study", "validation", "--executor", "dask://127.0.0.1:8786", "--out", str(tmp_path)]) == 2
    assert "bsc-qp[cluster]" in capsys.readouterr().err
    assert not (tmp_path / "runs.csv").exists()


def test_unreachable_scheduler_is_named(tmp_path):
    specs = plan_study("validation", ("qp",), 1, 0, fakes.fake_operators)
    ex = DaskExecutor("dask://127.0.0.1:9", connect_timeout_s=1.0)
    with pytest.raises(ExecutorError, match=r"tcp://127\.0\.0\.1:9"):
        execute_runs(specs, tmp_path, episode_fn=fakes.fake_episode, executor=ex)
    assert not (tmp_path / "runs.csv").exists()


def test_chunk_size_follows_episode_time_and_workers():
    assert chunk_size(0.1, 1000, 2, target_chunk_s=2.0) == 20  # 20 x 0.1 s = one 2 s chunk
    assert chunk_size(5.0, 1000, 2, target_chunk_s=2.0) == 1  # a long run is its own chunk
    assert chunk_size(0.1, 40, 2, target_chunk_s=2.0, chunks_per_worker=4) == 5  # tail: 4 chunks per worker
    assert chunk_size(0.1, 3, 8) == 1
    assert chunk_size(float("nan"), 100, 2) == 1


# ------------------------------------------------------------------------------------------ on the cluster


def test_study_on_the_cluster_equals_local(cluster, tmp_path):
    local, remote = tmp_path / "local", tmp_path / "cluster"
    run_study("validation", local, episode_fn=fakes.fake_episode, report=False, **KW)
    with DaskExecutor(cluster.address) as ex:
        counts = run_study("validation", remote, episode_fn=fakes.fake_episode, report=False, executor=ex,
                           progress=True, **KW)
        assert ex.stats["chunks"] < counts["done"]  # runs went out in chunks, not one task each
    assert counts == {"planned": 30, "skipped": 0, "done": 30, "errors": 0}
    _assert_same_runs(local, remote)
    # a rerun into the finished folder resumes: nothing left, the cluster is not even contacted
    again = execute_runs(plan_study("validation", KW["controllers"], 2, 5, fakes.fake_operators), remote,
                         episode_fn=fakes.fake_episode, executor="dask://127.0.0.1:9")
    assert again["skipped"] == 30 and again["done"] == 0


def test_real_simulator_episodes_on_the_cluster_equal_local(cluster, tmp_path):
    pytest.importorskip("pymunk")
    specs = plan_study("validation", ("qp",), 1, 11)[:2]  # real simulated operator, real doorway episodes
    local, remote = tmp_path / "local", tmp_path / "cluster"
    execute_runs(specs, local)
    counts = execute_runs(specs, remote, executor=f"dask://{cluster.address.removeprefix('tcp://')}")
    assert counts["done"] == 2 and counts["errors"] == 0
    rows = _rows(remote)
    assert all(r["time_s"] > 1.0 and r["path_file"] for r in rows.values())
    _assert_same_runs(local, remote)


def test_a_run_that_kills_its_worker_every_time_is_an_error_and_the_rest_complete(cluster, tmp_path):
    specs = plan_study("validation", ("qp",), 2, 7, fakes.fake_operators)
    bad = next(s for s in specs if s.controller == "qp")
    remote, local = tmp_path / "cluster", tmp_path / "local"
    counts = execute_runs(specs, remote, episode_fn=fakes.ExitForSeed(bad.seed, "qp", sleep_s=0.02),
                          executor=cluster.address)
    assert counts["done"] == len(specs) and counts["errors"] == 1
    rows = _rows(remote)
    assert "KilledWorker" in rows[bad.key]["error"] and rows[bad.key]["success"] is False
    execute_runs([s for s in specs if s.key != bad.key], local, episode_fn=fakes.fake_episode)
    del rows[bad.key]
    assert rows == _rows(local)  # every other run finished, with the local numbers


def test_sigterm_keeps_finished_rows_and_a_rerun_resumes(cluster, tmp_path):
    remote, local = tmp_path / "cluster", tmp_path / "local"
    specs = plan_study("validation", KW["controllers"], 2, 5, fakes.fake_operators)
    _when_rows(remote, 4, lambda: os.kill(os.getpid(), signal.SIGTERM))
    with pytest.raises(StudyTerminated) as info:
        execute_runs(specs, remote, episode_fn=fakes.Slow(0.05), executor=cluster.address)
    assert info.value.code == 143
    _resume_and_compare(specs, remote, local, cluster.address, min_kept=4)


def test_killing_a_worker_mid_study_loses_no_run(tmp_path):
    """Own cluster: one worker (nanny and process) is SIGKILLed mid-study; the other finishes every run."""
    c = _cluster(tmp_path / "dask")
    try:
        remote, local = tmp_path / "cluster", tmp_path / "local"
        specs = plan_study("validation", KW["controllers"], 2, 5, fakes.fake_operators)
        seen: dict[str, int] = {}

        def kill() -> None:
            seen["rows_at_kill"] = len(read_rows(remote / "runs.csv"))
            c.kill_worker(0)

        _when_rows(remote, 3, kill)
        counts = execute_runs(specs, remote, episode_fn=fakes.Slow(0.1), executor=c.address)
        assert seen["rows_at_kill"] < len(specs)  # the kill came mid-study
        assert counts == {"planned": 30, "skipped": 0, "done": 30, "errors": 0}
        execute_runs(specs, local, episode_fn=fakes.fake_episode)
        _assert_same_runs(local, remote)
    finally:
        c.close()


# ------------------------------------------------------------------------------------------ bsc-qp sweep


def test_sweep_cli_rejects_a_bad_executor(tmp_path, capsys):
    from bsc_qp.cli import main

    path = tmp_path / "grid.json"
    path.write_text(json.dumps({"scenarios": ["doorway"], "controllers": ["qp"], "seeds": 1}))
    assert main(["sweep", str(path), "--out", str(tmp_path / "out"), "--executor", "ray://h:10001"]) == 2
    err = capsys.readouterr().err
    assert "ray://h:10001" in err and "Dask" in err
    assert not (tmp_path / "out" / "runs.csv").exists()


def test_sweep_cli_on_the_cluster_equals_local(cluster, tmp_path):
    """``bsc-qp sweep FILE --executor dask://...``: real episodes, a built-in and a file scenario."""
    pytest.importorskip("pymunk")
    from bsc_qp.cli import main
    from bsc_qp.sim.scenarios import SCENARIO_DIR

    shutil.copy(SCENARIO_DIR / "doorway.json", tmp_path / "door2.json")  # a file scenario: sent as an object
    path = tmp_path / "grid.json"
    path.write_text(json.dumps({"scenarios": ["doorway", "door2.json"], "controllers": ["qp", "manual"],
                                "seeds": 1, "save_paths": True}))
    common = ["sweep", str(path), "--no-progress", "--no-figures"]
    assert main([*common, "--out", str(tmp_path / "local")]) == 0
    address = "dask://" + cluster.address.removeprefix("tcp://")
    assert main([*common, "--out", str(tmp_path / "cluster"), "--executor", address]) == 0
    rows = _rows(tmp_path / "cluster")
    assert len(rows) == 4 and {r["scenario"] for r in rows.values()} == {"doorway", "door2"}
    assert not any(r["error"] for r in rows.values())
    _assert_same_runs(tmp_path / "local", tmp_path / "cluster")
    assert (tmp_path / "cluster" / "grid.md").is_file()


def test_a_lost_scheduler_stops_the_study_with_its_rows_and_another_cluster_resumes(cluster, tmp_path):
    remote, local = tmp_path / "cluster", tmp_path / "local"
    specs = plan_study("validation", KW["controllers"], 2, 5, fakes.fake_operators)
    doomed = _cluster(tmp_path / "dask")
    try:
        _when_rows(remote, 3, lambda: os.killpg(doomed.scheduler.pid, signal.SIGKILL))
        with pytest.raises(ExecutorError, match="lost the dask scheduler"):
            execute_runs(specs, remote, episode_fn=fakes.Slow(0.1), executor=doomed.address)
    finally:
        doomed.close()
    _resume_and_compare(specs, remote, local, cluster.address, min_kept=3)


def test_a_cluster_without_workers_is_waited_for_with_a_warning(tmp_path, capsys):
    specs = plan_study("validation", ("qp",), 1, 5, fakes.fake_operators)
    pythonpath = os.pathsep.join(p for p in (str(TESTS), os.environ.get("PYTHONPATH", "")) if p)
    with LocalDaskCluster(tmp_path / "dask", 0, env={"PYTHONPATH": pythonpath}) as empty:
        late = threading.Timer(6.0, lambda: empty.workers.append(empty.add_worker(0)))  # after the 5 s check
        late.start()
        try:
            counts = execute_runs(specs, tmp_path / "out", episode_fn=fakes.fake_episode, executor=empty.address)
        finally:
            late.cancel()
    assert counts["done"] == len(specs) and counts["errors"] == 0
    assert "no dask worker is connected" in capsys.readouterr().err
