"""Replicated studies: seeds, R = 1 equals the unreplicated study, the "replication" schema, old CSVs."""

from __future__ import annotations

import json
import math
import zlib
from pathlib import Path

import numpy as np
import pytest
import test_study_fakes as fakes

from bsc_qp.cli import main as study_cli
from bsc_qp.study.design import VALIDATION_CONDITIONS, derive_seed, parse_controllers
from bsc_qp.study.report import build_summary
from bsc_qp.study.stats import PAPER_HYPOTHESES
from bsc_qp.study.store import COLUMNS, append_row, read_rows
from bsc_qp.study.sweep import plan_study, run_study

ROOT = Path(__file__).resolve().parents[1]
CTRLS = ("qp", "linear", "linear-angular")
VALIDATION_KEYS = [(h.hypothesis, h.condition, h.metric) for h in PAPER_HYPOTHESES if h.study == "validation"]


def _old_seed(study: str, seed: int, op: int, cond: str) -> int:
    # The formula of the unreplicated study, written out independently of design.py.
    tag = zlib.crc32(f"{study}:{cond}".encode())
    return int(np.random.SeedSequence([seed, op, tag]).generate_state(1, dtype=np.uint32)[0] >> 1)


def test_replicate_seeds_distinct_deterministic_and_paired():
    specs = plan_study("validation", ("qp", "linear"), n_operators=4, seed=5, operators_fn=fakes.fake_operators,
                       replicates=3)
    assert len(specs) == 3 * 4 * (1 + 7 * 2)
    by_unit: dict[tuple, set[int]] = {}
    for s in specs:
        by_unit.setdefault((s.replicate, s.operator, s.condition.name), set()).add(s.seed)
        assert s.seed == derive_seed("validation", 5, s.operator, s.condition.name, s.replicate)
    assert all(len(v) == 1 for v in by_unit.values())  # the controller never changes the seed
    seeds = [next(iter(v)) for v in by_unit.values()]
    assert len(set(seeds)) == len(seeds) == 3 * 4 * 8  # distinct over replicates, operators, conditions
    # Replicate 0 is the unreplicated study's formula; later replicates are not.
    for (rep, op, cond), v in by_unit.items():
        assert (next(iter(v)) == _old_seed("validation", 5, op, cond)) == (rep == 0)
    again = plan_study("validation", ("qp", "linear"), n_operators=4, seed=5, operators_fn=fakes.fake_operators,
                       replicates=3)
    assert [(s.seed, s.order, s.replicate) for s in again] == [(s.seed, s.order, s.replicate) for s in specs]
    # Each replicate has its own session order, a permutation per operator.
    orders = {}
    for s in specs:
        orders.setdefault((s.replicate, s.operator), {})[s.condition.name] = s.order
    assert all(sorted(o.values()) == list(range(1, 9)) for o in orders.values())
    assert any(orders[(0, op)] != orders[(r, op)] for op in range(4) for r in (1, 2))
    with pytest.raises(ValueError, match=r"replicates=0 is invalid: must be an integer in \[1, 1000\]"):
        plan_study("dynamic", ("qp",), n_operators=2, seed=0, operators_fn=fakes.fake_operators, replicates=0)
    with pytest.raises(ValueError, match="replicate=-1 is invalid: must be an integer >= 0"):
        derive_seed("validation", 0, 0, "bsc", -1)


def test_replicates_1_reproduces_the_committed_study_plan():
    # the committed replicated validation study: its replicate 0 is exactly the unreplicated plan
    csv = ROOT / "docs" / "results" / "validation_r10" / "runs.csv"
    if not csv.is_file():
        pytest.skip("no committed validation study")
    rows = [r for r in read_rows(csv) if r["replicate"] == 0]
    assert rows
    n_ops = max(r["operator"] for r in rows) + 1
    plan = plan_study("validation", CTRLS, n_operators=n_ops, seed=0, operators_fn=fakes.fake_operators, replicates=1)
    planned = {(s.operator, s.condition.name): (s.seed, s.order) for s in plan}
    for r in rows:
        assert planned[(r["operator"], r["condition"])] == (r["seed"], r["order"])


def _strip(rows):
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]


def test_replicates_1_rows_identical_and_extension_resumes(tmp_path):
    kw = dict(controllers=("qp",), n_operators=2, seed=3, operators_fn=fakes.fake_operators, report=False)
    run_study("validation", tmp_path / "plain", episode_fn=fakes.fake_episode, **kw)
    run_study("validation", tmp_path / "r1", episode_fn=fakes.fake_episode, replicates=1, **kw)
    plain = read_rows(tmp_path / "plain/runs.csv")
    assert _strip(plain) == _strip(read_rows(tmp_path / "r1/runs.csv"))
    assert all(r["replicate"] == 0 for r in plain)
    # Growing to 3 replicates reuses replicate 0 and runs only the new ones.
    counting = fakes.Counting()
    counts = run_study("validation", tmp_path / "r1", episode_fn=counting, replicates=3, **kw)
    assert counts["skipped"] == len(plain) and counting.calls == 2 * len(plain)
    rows = read_rows(tmp_path / "r1/runs.csv")
    assert sorted({r["replicate"] for r in rows}) == [0, 1, 2]
    assert _strip([r for r in rows if r["replicate"] == 0]) == _strip(plain)


def test_csv_without_replicate_column_is_read_and_upgraded(tmp_path):
    src = ROOT / "docs" / "results" / "validation" / "runs.csv"
    legacy = [c for c in COLUMNS if c not in ("replicate", "drift_model")]  # the header before both existed
    csv = tmp_path / "runs.csv"
    if src.is_file() and src.read_text().splitlines()[0].split(",") == legacy:
        csv.write_text("\n".join(src.read_text().splitlines()[:4]) + "\n")
    else:  # build an old-style file by hand
        specs = plan_study("validation", ("qp",), 1, 0, fakes.fake_operators)[:3]
        lines = [",".join(legacy)]
        for s in specs:
            vals = {c: "" for c in legacy} | {
                "study": s.study, "operator": "0", "scenario": s.scenario, "condition": s.condition.name,
                "controller": s.controller, "seed": str(s.seed), "order": str(s.order), "success": "True",
            }
            lines.append(",".join(vals[c] for c in legacy))
        csv.write_text("\n".join(lines) + "\n")
    old = read_rows(csv)
    assert len(old) == 3 and all(r["replicate"] == 0 and r["drift_model"] == "frame-rotation" for r in old)
    append_row(csv, {c: "" for c in COLUMNS} | {"study": "x", "operator": 1, "seed": 2, "condition": "c",
                                                "controller": "qp", "replicate": 4})
    assert csv.read_text().splitlines()[0].split(",") == list(COLUMNS)
    new = read_rows(csv)
    assert len(new) == 4 and [r["replicate"] for r in new if r["study"] == "x"] == [4]
    assert _strip([r for r in new if r["study"] != "x"]) == _strip(old)


@pytest.fixture(scope="module")
def replicated(tmp_path_factory):
    """A small replicated validation study with fakes: --operators 6 --replicates 3, three controllers."""
    out = tmp_path_factory.mktemp("replicated")
    run_study(
        "validation", out, controllers=CTRLS, n_operators=6, seed=0, operators_fn=fakes.fake_operators,
        episode_fn=fakes.fake_episode, replicates=3, report=False,
    )
    rows = read_rows(out / "runs.csv")
    return rows, build_summary(rows)


def test_replication_records_schema_for_every_controller_and_hypothesis(replicated):
    rows, summary = replicated
    assert len(rows) == 3 * 6 * (1 + 7 * 3)
    records = summary["replication"]
    keys = {(r["controller"], r["hypothesis"], r["condition"], r["metric"]) for r in records}
    assert keys == {(c, h, cond, m) for c in CTRLS for h, cond, m in VALIDATION_KEYS}
    assert len(records) == len(CTRLS) * 12
    paper = {(h.condition, h.metric): h.paper_p < 0.05 for h in PAPER_HYPOTHESES if h.study == "validation"}
    for r in records:
        assert r["metric"] in ("time_s", "distance_m")
        assert r["condition"] in {c.name for c in VALIDATION_CONDITIONS}
        assert isinstance(r["paper_rejects"], bool) and r["paper_rejects"] == paper[(r["condition"], r["metric"])]
        assert isinstance(r["replicates"], int) and r["replicates"] == 3
        assert 0.0 <= r["rejection_rate"] <= 1.0 and 0.0 <= r["holm_rejection_rate"] <= r["rejection_rate"]
        assert isinstance(r["median_effect"], float)
        lo, hi = r["median_effect_ci95"]
        assert lo <= r["median_effect"] <= hi
    assert summary["studies"]["validation"]["replication"] == records
    json.dumps(summary, allow_nan=False)  # strict JSON


def test_replication_numbers_recomputed_from_rows(replicated):
    rows, summary = replicated
    rec = next(
        r for r in summary["replication"] if r["controller"] == "linear" and r["condition"] == "delay_1.0"
        and r["metric"] == "time_s"
    )
    # Median effect: every operator x replicate difference delay_1.0 - bsc of linear's runs.
    val = {(r["replicate"], r["operator"], r["condition"]): r["time_s"] for r in rows if r["controller"] == "linear"}
    diffs = [val[(k, o, "delay_1.0")] - val[(k, o, "bsc")] for k in range(3) for o in range(6)]
    assert rec["median_effect"] == pytest.approx(float(np.median(diffs)), abs=1e-12)
    # Rejection rate: the share of replicates whose test rejects, from the per-replicate tests.
    per = [
        t for rep in summary["studies"]["validation"]["replicate_tests"] for t in rep["tests"]
        if t["kind"] == "hypothesis" and t["controller"] == "linear" and t["condition"] == "delay_1.0"
        and t["metric"] == "time_s"
    ]
    assert len(per) == 3
    assert rec["rejection_rate"] == pytest.approx(sum(t["rejected"] for t in per) / 3)
    # Holm within a replicate: family = every finite test of the replicate.
    rep0 = summary["studies"]["validation"]["replicate_tests"][0]
    finite = [t for t in rep0["tests"] if t["p_value"] is not None]
    assert rep0["family_size"] == 36 + 2 * 7 * 8  # 12 x 3 paper tests + 2 others x 7 metrics x (pooled + 7)
    assert len(finite) == 36 + 2 * 7  # kept: the paper tests and the pooled comparisons
    assert all(t["p_holm"] >= t["p_value"] - 1e-15 for t in finite)


def test_summary_is_deterministic_and_r1_keeps_todays_hypotheses(replicated, tmp_path):
    rows, summary = replicated
    assert build_summary(rows) == summary
    one = build_summary([r for r in rows if r["replicate"] == 0])
    first = summary["studies"]["validation"]["paper_hypotheses"]
    assert one["studies"]["validation"]["paper_hypotheses"] == first
    assert one["studies"]["validation"]["replicates"] == 1
    assert all(r["replicates"] == 1 for r in one["replication"])


def test_replicated_dynamic_records_both_pair_selections(tmp_path):
    run_study(
        "dynamic", tmp_path, controllers=("qp", "linear"), n_operators=6, seed=1, operators_fn=fakes.fake_operators,
        episode_fn=fakes.fake_episode, replicates=2, report=False,
    )
    summary = build_summary(read_rows(tmp_path / "runs.csv"))
    recs = [r for r in summary["replication"] if r["study"] == "dynamic"]
    assert {(r["controller"], r["scenario"], r["pairs"]) for r in recs} == {
        (c, s, p) for c in ("qp", "linear") for s in ("construction", "lab") for p in ("finished_both", "all")
    }
    assert all(r["metric"] == "time_s" and r["condition"] == "bsc" and r["baseline"] == "manual" for r in recs)


def test_cli_replicates_option_and_any_simulator_controller(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        study_cli(["study", "validation", "--replicates", "0", "--out", str(tmp_path)])
    assert exc.value.code == 2
    assert "argument --replicates: must be an integer >= 1, got '0'" in capsys.readouterr().err
    from bsc_qp.recipes import BASES

    for name in BASES:
        if name != "manual":  # the manual condition's own controller
            assert parse_controllers(name) == (name,)
    assert parse_controllers("qp+estimator,adaptive") == ("qp+estimator", "adaptive")
    with pytest.raises(ValueError, match="autonomy"):
        parse_controllers("qp,lqr")
    with pytest.raises(ValueError, match="manual"):
        parse_controllers("manual+estimator")


def test_report_shows_replication_tables(replicated, tmp_path):
    from bsc_qp.study.report import render_markdown

    rows, summary = replicated
    text = render_markdown(summary, {})
    assert "### Replications (3 replicates" in text
    assert "rejection rate (raw)" in text and "rejection rate (Holm)" in text
    assert "p (Holm)" in text and "median diff [95 % CI]" in text
    assert "between" in text and "within" in text
    assert "Warning: too few pairs" not in text  # 6 operators can reject
    assert math.isfinite(summary["studies"]["validation"]["spread"][0]["time_s_mean"])



def test_drift_model_option_keeps_seeds_and_guards_the_folder(tmp_path, capsys):
    pytest.importorskip("bsc_qp.sim.disturbances")
    kw = dict(n_operators=2, seed=1, operators_fn=fakes.fake_operators)
    gyro = plan_study("validation", ("qp",), **kw)
    frame = plan_study("validation", ("qp",), drift_model="frame-rotation", **kw)
    assert {s.condition.drift_model for s in frame} == {"frame-rotation"}
    assert [s.seed for s in frame] == [s.seed for s in gyro]  # paired across drift models
    with pytest.raises(ValueError, match="gyro-bias"):
        plan_study("dynamic", ("qp",), drift_model="wobble", **kw)
    run_kw = dict(kw, controllers=("qp",), episode_fn=fakes.fake_episode, report=False)
    run_study("validation", tmp_path, drift_model="frame-rotation", **run_kw)
    assert {r["drift_model"] for r in read_rows(tmp_path / "runs.csv")} == {"frame-rotation"}
    with pytest.raises(ValueError, match="drift model frame-rotation"):
        run_study("validation", tmp_path, drift_model="gyro-bias", **run_kw)
    assert study_cli(["study", "dynamic", "--drift-model", "wobble", "--out", str(tmp_path / "x")]) == 2
    assert "unknown drift model 'wobble'" in capsys.readouterr().err


def test_rejection_rate_figure(replicated, tmp_path):
    from bsc_qp.study.replication_plot import rejection_heatmap

    _, summary = replicated
    assert rejection_heatmap(summary["replication"], tmp_path / "rep.png")
    assert (tmp_path / "rep.png").stat().st_size > 1000
    assert not rejection_heatmap([], tmp_path / "none.png") and not (tmp_path / "none.png").exists()
