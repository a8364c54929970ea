"""Lockstep batches (bsc_qp.sim.batch): a batched episode is the same episode alone, bit for bit; one episode
raising costs only its own record; sweeps give the same rows batched and one at a time; the executors' chunks."""

from __future__ import annotations

import csv
import json
import os
import sys
from pathlib import Path

import pytest

from bsc_qp.recipes import build
from bsc_qp.sim import Disturbance, kernels, run_episode
from bsc_qp.sim.batch import BATCH_ENV, DEFAULT_BATCH_SIZE, EpisodeBatch, batch_size, run_episodes
from bsc_qp.sim.episode import Episode
from bsc_qp.sim.scenarios import load_scenario
from bsc_qp.study.executors import LocalExecutor
from bsc_qp.study.runner import RunWork
from bsc_qp.study.sweep import load_sweep, run_sweep

sys.path.insert(0, str(Path(__file__).resolve().parent / "golden"))
import golden  # noqa: E402

#: The step at which :func:`make_exploding`'s controller raises.
EXPLODE_AT = 40


class _Exploding:
    """The qp controller, raising at its EXPLODE_AT-th step: an episode that crashes in the middle of a batch."""

    def __init__(self, robot):
        self.inner = build("qp", robot).controller
        self.steps = 0

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def reset(self, *args, **kwargs):
        return self.inner.reset(*args, **kwargs)

    def step(self, *args, **kwargs):
        self.steps += 1
        if self.steps == EXPLODE_AT:
            raise RuntimeError(f"exploded at step {EXPLODE_AT}")
        return self.inner.step(*args, **kwargs)


def make_exploding(robot):
    """Controller factory (``test_sim_batch:make_exploding`` as a spec)."""
    return _Exploding(robot)


#: Golden cases batched together (the test's cost): people walking (lab), both drift models, both blends, the
#: adaptive law and the estimator, a controller without agent, the no-series path, ranged and jittered delays.
BATCHED_CASES = ("lab-qp-dynamic", "doorway-qp-noseries", "doorway-qp-adaptive-rotation", "lab-operator-cbf",
                 "construction-linear-range", "doorway-manual-delay0.5")


def _golden_requests() -> list[dict]:
    out = []
    for _, kw in [(name, kw) for name, kw in golden.CASES if name in BATCHED_CASES]:
        kw = dict(kw)
        kw.pop("fingerprint_label", None)
        kw["disturbance"] = Disturbance.from_dict(kw.get("disturbance", {}))
        out.append(kw)
    return out


def _plain(rec) -> dict:
    d = rec.to_dict()
    d.pop("timing")
    return d


def test_golden_cases_batched_together_are_their_records_alone() -> None:
    """Six golden cases in one batch: each record equals run_episode's, bit for bit (the fingerprint hashes every
    float's repr); all 16 were checked once by hand (notes/issue19.md, Session II)."""
    reqs = _golden_requests()
    assert len(reqs) == len(BATCHED_CASES)
    got = dict(run_episodes(reqs))
    assert sorted(got) == list(range(len(reqs)))
    for i, req in enumerate(reqs):
        assert not isinstance(got[i], Exception), got[i]
        assert golden.fingerprint_of(_plain(got[i])) == golden.fingerprint_of(_plain(run_episode(**req))), \
            [name for name, _ in golden.CASES if name in BATCHED_CASES][i]


def test_the_batch_shares_ray_casts_and_episodes_drop_out_as_they_end() -> None:
    eps = [Episode("lab", "qp", seed=s, disturbance=Disturbance(delay_s=0.5)) for s in range(3)]
    eps.append(Episode("doorway", "manual", seed=1, disturbance=Disturbance(delay_s=1.0)))
    batch = EpisodeBatch(eps)
    order = []
    running_counts = []
    while batch.running:
        running_counts.append(len(batch.running))
        order += [i for i, outcome in batch.tick() if outcome is None]
    assert sorted(order) == [0, 1, 2, 3]
    assert running_counts == sorted(running_counts, reverse=True) and running_counts[-1] < 4
    assert [eps[i].k for i in order] == sorted(eps[i].k for i in order)  # shortest first
    if kernels.active() == "compiled":
        assert batch.casts > 0
    for ep in eps:
        assert ep.finished


def test_an_episode_that_raises_costs_only_its_own_record() -> None:
    reqs = [
        {"scenario": "doorway", "controller": "qp", "seed": 2},
        {"scenario": "doorway", "controller": make_exploding, "seed": 2},
        {"scenario": "no-such-scenario", "controller": "qp", "seed": 2},
        {"scenario": "lab", "controller": "linear", "seed": 3, "disturbance": Disturbance(delay_s=1.0)},
    ]
    got = dict(run_episodes(reqs))
    assert isinstance(got[1], RuntimeError) and f"step {EXPLODE_AT}" in str(got[1])
    assert isinstance(got[2], Exception) and "no-such-scenario" in str(got[2])
    for i in (0, 3):
        assert golden.fingerprint_of(_plain(got[i])) == golden.fingerprint_of(_plain(run_episode(**reqs[i])))
        assert got[i].timing["wall_s"] > 0.0


def test_batch_size_comes_from_the_environment_and_bad_values_are_named() -> None:
    assert batch_size({}) == DEFAULT_BATCH_SIZE == 1  # one at a time unless asked: it measured faster
    assert batch_size({BATCH_ENV: "3"}) == 3
    for bad in ("0", "-2", "many", "1.5"):
        with pytest.raises(ValueError, match=BATCH_ENV):
            batch_size({BATCH_ENV: bad})
    with pytest.raises(ValueError, match="batch_size"):
        RunWork(None, batch_size=0)
    assert RunWork(lambda *a, **k: None, batch_size=8).batch_size == 1  # another episode function: one by one


def _sweep_rows(path: Path) -> list[dict]:
    with open(path, newline="") as fh:
        return [{k: v for k, v in row.items() if k != "wall_s"} for row in csv.DictReader(fh)]


def test_a_sweep_gives_the_same_rows_batched_and_one_at_a_time(tmp_path, monkeypatch) -> None:
    """Mixed scenarios (walking people in lab, a file scenario that times out) and a controller that crashes
    mid-run: the same runs.csv, row for row and in the same order, wall time aside."""
    short = load_scenario("doorway").to_dict()
    short.update(name="doorway-short", time_limit_s=3.0)
    (tmp_path / "short.json").write_text(json.dumps(short))
    sweep = {"name": "batch-equality", "scenarios": ["lab", "short.json"],
             "controllers": ["qp", "linear-stop", "test_sim_batch:make_exploding"],
             "delays": [1], "drifts": [0.3], "seeds": 1, "seed_base": 7}
    (tmp_path / "sweep.json").write_text(json.dumps(sweep))
    rows = {}
    for b in ("1", "4"):
        monkeypatch.setenv(BATCH_ENV, b)
        run_sweep(load_sweep(tmp_path / "sweep.json"), tmp_path / f"b{b}", figures=False)
        rows[b] = _sweep_rows(tmp_path / f"b{b}" / "runs.csv")
    assert rows["1"] == rows["4"]
    assert len(rows["1"]) == 6
    crashed = [r for r in rows["1"] if r["error"]]
    assert len(crashed) == 2 and all(f"step {EXPLODE_AT}" in r["error"] for r in crashed)
    timed_out = [r for r in rows["1"] if r["scenario"] != "lab" and not r["error"]]
    assert timed_out and all(r["success"] == "False" and float(r["time_s"]) == pytest.approx(3.0)
                             for r in timed_out)


class _ChunkWork:
    """A picklable batchable work function for the executors: records which chunks it was given (in the worker,
    through the returned rows); exits the worker process hard for one seed."""

    batch_size = 3

    def __init__(self, exit_seed: int | None = None):
        self.exit_seed = exit_seed

    def __call__(self, spec):
        return next(iter(self.batch([spec])))

    def batch(self, specs):
        for spec in specs:
            if spec.seed == self.exit_seed:
                os._exit(3)
            yield spec, {"seed": spec.seed, "chunk": [s.seed for s in specs], "error": ""}, None


def _specs(n: int):
    from test_study_fakes import fake_operators

    from bsc_qp.study.sweep import plan_study

    specs = plan_study("validation", ("qp",), 4, 5, fake_operators)[:n]
    assert len({s.seed for s in specs}) == n
    return specs


def test_the_local_pool_sends_lockstep_chunks_and_a_dead_worker_costs_only_its_run() -> None:
    specs = _specs(32)  # chunks of min(batch_size, left // (4 x 2 workers)): 3 until the last few
    done: dict = {}
    failed: dict = {}
    LocalExecutor(2).run(specs, _ChunkWork(), lambda s, r, p: done.__setitem__(s.key, r),
                         lambda s, m: failed.__setitem__(s.key, m))
    assert len(done) == 32 and not failed
    assert max(len(r["chunk"]) for r in done.values()) > 1  # chunks went out, at most batch_size long
    assert all(len(r["chunk"]) <= _ChunkWork.batch_size for r in done.values())
    bad = specs[4]
    done.clear()
    LocalExecutor(2).run(specs, _ChunkWork(exit_seed=bad.seed), lambda s, r, p: done.__setitem__(s.key, r),
                         lambda s, m: failed.__setitem__(s.key, m))
    assert list(failed) == [bad.key] and "worker process died" in failed[bad.key]
    assert len(done) == 31 and bad.key not in done


def test_in_this_process_rows_arrive_as_runs_end(tmp_path) -> None:
    specs = _specs(5)
    seen = []
    LocalExecutor(1).run(specs, _ChunkWork(), lambda s, r, p: seen.append(r["seed"]), lambda s, m: None)
    assert seen == [s.seed for s in specs]
