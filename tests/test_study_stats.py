"""Statistics and study design: hand-computed Wilcoxon / rank-biserial, paper table, seeds."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from test_study_fakes import fake_operators

from bsc_qp.study.design import VALIDATION_CONDITIONS, derive_seed, parse_controllers
from bsc_qp.study.stats import (
    DESCRIBE_STATISTICS,
    PAPER_HYPOTHESES,
    SWEEP_STATISTICS,
    controller_comparisons,
    count_signs,
    describe,
    holm,
    pair_runs,
    paired_test,
    paper_hypotheses,
    rank_biserial,
    summarise,
    with_holm,
)
from bsc_qp.study.store import operator_sort_key, read_rows
from bsc_qp.study.sweep import plan_study
from bsc_qp.study.sweep_report import aggregate, paired_table


def test_wilcoxon_hand_computed_small_case():
    # d = [1, 2, 3, -4, 5]: ranks 1..5, T+ = 11, T- = 4, W = 4.
    # Exact null: subsets of {1..5} with rank sum <= 4 are {}, {1}, {2}, {3}, {4}, {1,2}, {1,3} -> 7 of 32.
    # Two-sided p = 2 * 7 / 32 = 0.4375. Rank-biserial = (11 - 4) / 15.
    a = np.zeros(5)
    b = np.array([1.0, 2.0, 3.0, -4.0, 5.0])
    res = paired_test(a, b)
    assert res.n == 5 and res.n_nonzero == 5
    assert res.statistic == pytest.approx(4.0)
    assert res.p_value == pytest.approx(0.4375, abs=1e-12)
    assert res.rank_biserial == pytest.approx(7.0 / 15.0, abs=1e-12)
    assert res.median_diff == pytest.approx(2.0)
    assert not res.rejected


def test_all_same_sign_n12_gives_paper_minimum_p():
    # The paper's 4.88e-4 is the exact two-sided minimum for n = 12: 2 / 2**12.
    a = np.arange(12.0)
    res = paired_test(a, a + np.arange(1.0, 13.0))
    assert res.p_value == pytest.approx(2.0 / 4096.0, rel=1e-9)
    assert res.rank_biserial == pytest.approx(1.0)
    assert res.rejected


def test_zero_differences_are_dropped():
    # zero_method="wilcox": d = [0, 1, 2, 3] is tested as [1, 2, 3] -> exact p = 2 / 8.
    res = paired_test([5.0, 5.0, 5.0, 5.0], [5.0, 6.0, 7.0, 8.0])
    assert res.n == 4 and res.n_nonzero == 3
    assert res.p_value == pytest.approx(0.25, abs=1e-12)
    assert res.rank_biserial == pytest.approx(1.0)


def test_all_zero_differences_no_crash():
    res = paired_test([1.0, 2.0, 3.0], [1.0, 2.0, 3.0])
    assert res.p_value == 1.0 and res.note == "no difference" and res.rank_biserial == 0.0
    assert not res.rejected


def test_nan_pairs_dropped_and_empty():
    res = paired_test([1.0, math.nan, 3.0], [2.0, 5.0, math.nan])
    assert res.n == 1
    empty = paired_test([], [])
    assert empty.n == 0 and math.isnan(empty.p_value) and empty.note == "no pairs"
    with pytest.raises(ValueError, match="shape"):
        paired_test([1.0], [1.0, 2.0])


def test_rank_biserial_ties_and_sign():
    # |d| = 1, 1, 2 -> ranks 1.5, 1.5, 3; T+ = 3, T- = 3 -> 0.
    assert rank_biserial([1.0, 1.0, -2.0]) == pytest.approx(0.0)
    assert rank_biserial([-1.0, -2.0]) == pytest.approx(-1.0)
    assert rank_biserial([0.0, 0.0]) == 0.0


def test_paper_table_matches_design_notes():
    ps = [h.paper_p for h in PAPER_HYPOTHESES]
    assert ps == [0.0269, 0.0269, 4.88e-4, 0.33, 0.56, 0.0093, 0.62, 0.17, 0.10, 0.51, 0.034, 4.88e-4, 0.8125, 0.0938]


def _rows(n_ops=6):
    rows = []
    for op in range(n_ops):
        for cond, ctrl, t in [
            ("manual", "manual", 10.0),
            ("bsc", "qp", 11.0),
            ("delay_2.0", "qp", 15.0 + op),
            ("bsc", "linear", 11.0),
            ("delay_2.0", "linear", 15.0 + op),
        ]:
            rows.append(
                {
                    "study": "validation",
                    "operator": op,
                    "scenario": "doorway",
                    "condition": cond,
                    "controller": ctrl,
                    "seed": op * 10 + len(cond),
                    "time_s": t,
                    "distance_m": 5.0,
                    "collisions": 0,
                    "robot_at_fault_collisions": 0,
                    "min_clearance_m": 0.2,
                    "operator_deviation": 0.1 if ctrl == "qp" else 0.2,
                    "error": "",
                    "success": True,
                }
            )
    return rows


def test_paper_hypotheses_and_controller_comparisons_on_rows():
    rows = _rows()
    hyps = paper_hypotheses(rows, ["qp", "linear"])
    h = next(x for x in hyps if x["condition"] == "delay_2.0" and x["metric"] == "time_s" and x["controller"] == "qp")
    assert h["n"] == 6 and h["p_value"] == pytest.approx(2 / 64) and h["rejected"] and h["agrees"]
    d = next(x for x in hyps if x["condition"] == "delay_2.0" and x["metric"] == "distance_m")
    assert d["p_value"] == 1.0 and d["note"] == "no difference"
    none = next(x for x in hyps if x["condition"] == "delay_0.5")
    assert none["n"] == 0 and none["agrees"] is None
    comps = controller_comparisons(rows, "validation", others=["linear"])
    dev = [c for c in comps if c["metric"] == "operator_deviation"]
    assert [c["scope"] for c in dev] == ["pooled", "bsc", "delay_2.0"]
    # 6 operators, every difference +0.1: one pair per operator in every test, so the exact
    # two-sided p is 2 / 2**6 -- not 2 / 2**12 as pooling operator x condition units would claim.
    for c in dev:
        assert c["n"] == 6 and c["p_value"] == pytest.approx(2 / 64)
        assert c["median_diff"] == pytest.approx(0.1) and c["rank_biserial"] == pytest.approx(1.0)
    col = next(c for c in comps if c["metric"] == "collisions")
    assert col["p_value"] == 1.0


def test_pooled_controller_test_uses_per_operator_means():
    rows = _rows(n_ops=3)
    for r in rows:
        if r["controller"] == "linear" and r["condition"] == "delay_2.0":
            r["time_s"] += 1.0 + r["operator"]  # diffs 1, 2, 3 in delay_2.0, 0 in bsc
        if r["controller"] == "linear" and r["condition"] == "bsc" and r["operator"] == 2:
            r["error"], r["time_s"] = "RuntimeError: boom", math.nan  # left out of operator 2's mean
    comps = controller_comparisons(rows, "validation", others=["linear"], metrics=["time_s"])
    pooled = comps[0]
    assert pooled["scope"] == "pooled" and pooled["n"] == 3
    # Operator means of the differences: (0 + 1) / 2, (0 + 2) / 2, 3 / 1 (bsc run raised).
    assert pooled["median_diff"] == pytest.approx(1.0)
    per = {c["scope"]: c for c in comps[1:]}
    assert per["bsc"]["n"] == 2 and per["bsc"]["note"] == "no difference"
    assert per["delay_2.0"]["n"] == 3 and per["delay_2.0"]["median_diff"] == pytest.approx(2.0)


def test_seeds_pair_controllers_and_order_is_a_permutation():
    specs = plan_study("validation", ("qp", "linear"), n_operators=3, seed=7, operators_fn=fake_operators)
    assert len(specs) == 3 * (1 + 7 * 2)
    by = {}
    for s in specs:
        by.setdefault((s.operator, s.condition.name), set()).add(s.seed)
        assert s.seed == derive_seed("validation", 7, s.operator, s.condition.name)
    assert all(len(v) == 1 for v in by.values())  # the controller does not change the seed
    assert len({next(iter(v)) for v in by.values()}) == len(by)  # distinct per (operator, condition)
    for op in range(3):
        orders = {s.condition.name: s.order for s in specs if s.operator == op}
        assert sorted(orders.values()) == list(range(1, len(VALIDATION_CONDITIONS) + 1))
    again = plan_study("validation", ("qp", "linear"), n_operators=3, seed=7, operators_fn=fake_operators)
    assert [(s.seed, s.order) for s in again] == [(s.seed, s.order) for s in specs]


def test_dynamic_plan_split_and_disturbance():
    specs = plan_study("dynamic", ("qp",), n_operators=14, seed=0, operators_fn=fake_operators)
    assert len(specs) == 28
    assert sum(1 for s in specs if s.scenario == "construction" and s.controller == "qp") == 7
    assert all(s.condition.delay_range_s == (0.5, 1.5) and s.condition.drift_rad_per_s == 0.1 for s in specs)


def test_parse_controllers():
    assert parse_controllers("qp, linear,qp") == ("qp", "linear")
    with pytest.raises(ValueError, match="linear-angular"):
        parse_controllers("qp,lqr")


# -- the one group summary (stats.summarise): the committed reports regenerate unchanged -------------------------
ROOT = Path(__file__).resolve().parents[1]
_SWEEP_GROUP_KEYS = ("scenario", "controller", "drift_model", "delay_s", "visual_delay_s", "drift_rad_per_s")


def _same(a: object, b: object) -> bool:
    """Equal as JSON (NaN equal to NaN; floats compared bit for bit through their repr)."""
    return json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)


@pytest.mark.parametrize("folder", sorted(p.parent.name for p in (ROOT / "docs" / "results").glob("*/summary.json")))
def test_describe_regenerates_the_committed_study_summaries(folder: str) -> None:
    """``describe`` (summarise with DESCRIBE_STATISTICS) of a committed study's runs.csv is its summary.json's."""
    base = ROOT / "docs" / "results" / folder
    committed = [d for s in json.loads((base / "summary.json").read_text())["studies"].values() for d in s["describe"]]
    assert _same(describe(read_rows(base / "runs.csv")), committed)


@pytest.mark.parametrize("report", ["control.json", "safety_heldout/safety_heldout.json",
                                    "arbitration_lab_latency/arbitration_lab_latency.json"])
def test_aggregate_regenerates_the_committed_sweep_tables(report: str) -> None:
    """Every pooled and cell group of a committed sweep report, recomputed from its runs.csv by ``aggregate``
    (summarise with SWEEP_STATISTICS); statistics added after the file was written are not in it."""
    path = ROOT / "benchmarks" / "results" / report
    runs = path.parent / ("control_runs" if report == "control.json" else ".") / "runs.csv"
    rows = read_rows(runs)
    summary = json.loads(path.read_text())
    groups = summary["pooled"] + summary["cells"]
    assert len(groups) > 10
    for group in groups:
        keys = {k: group[k] for k in _SWEEP_GROUP_KEYS if k in group}
        want = {k: v for k, v in group.items() if k not in keys}
        got = aggregate([r for r in rows if all(r[k] == v for k, v in keys.items())])
        assert _same({k: got[k] for k in want}, want), keys


def test_summarise_missing_values_and_rates() -> None:
    rows = [{"success": True, "error": "", "time_s": 10.0, "stalled_s": 0.0},
            {"success": False, "error": "", "time_s": 30.0, "stalled_s": math.nan},
            {"success": True, "error": "boom", "time_s": math.nan, "stalled_s": 2.0}]
    out = summarise(rows, SWEEP_STATISTICS, missing=None)
    assert (out["n"], out["errors"], out["success_rate"]) == (3, 1, 2 / 3)
    assert out["time_s_median"] == 20.0 and out["time_s_finished_median"] == 10.0
    assert out["no_stall_rate"] == 1 / 3  # over every run, NaN ones included
    assert out["robot_at_fault_runs"] == 0 and out["collisions_mean"] is None  # a count, and a column no run has
    assert math.isnan(summarise([], DESCRIBE_STATISTICS)["success_rate"])


# --- the one pairing of runs (pair_runs) and the four tables built on it ---------------------------------------

def _run(op: int | str, cond: str, ctrl: str, time_s: float, success: bool = True, error: str = "",
         scenario: str = "lab", replicate: int = 0) -> dict[str, Any]:
    return {"study": "s", "operator": op, "scenario": scenario, "condition": cond, "controller": ctrl,
            "seed": 100 + (op if isinstance(op, int) else 0), "replicate": replicate, "time_s": time_s,
            "success": success, "error": error, "drift_rad_per_s": 0.0}


def _grid(ctrl: str, shift: float) -> list[dict[str, Any]]:
    """3 operators x 2 conditions; time = 10 + operator + condition index + shift."""
    return [_run(op, cond, ctrl, 10.0 + op + i + shift) for op in range(3) for i, cond in enumerate(("c0", "c1"))]


def _cell(r: Mapping[str, Any]) -> tuple:
    return (r["condition"], r["operator"], r["replicate"])


def test_pair_runs_aligns_by_key_and_removing_a_run_removes_its_pair() -> None:
    a, b = _grid("qp", 0.0), _grid("linear", 1.5)
    p = pair_runs(a, b, _cell, "time_s")
    assert p.keys == tuple(sorted(_cell(r) for r in a)) and len(p) == 6
    assert np.array_equal(p.b - p.a, np.full(6, 1.5)) and (p.matched, p.finished_both) == (6, 6)
    gone = pair_runs(a, [r for r in b if not (r["operator"] == 1 and r["condition"] == "c1")], _cell, "time_s")
    assert gone.keys == tuple(k for k in p.keys if k != ("c1", 1, 0)) and gone.matched == 5
    assert np.array_equal(gone.a, np.delete(p.a, p.keys.index(("c1", 1, 0))))
    # a later row of the same key replaces an earlier one (as read_rows keeps a retried run's last row)
    again = pair_runs([*a, {**a[0], "time_s": 99.0}], b, _cell, "time_s")
    assert again.a[again.keys.index(_cell(a[0]))] == 99.0 and len(again) == 6
    with pytest.raises(ValueError, match="'runs'"):
        pair_runs(a, b, _cell, "time_s", unit="runs")  # type: ignore[arg-type]


def test_pair_runs_flipping_a_success_or_raising_changes_the_pairs() -> None:
    a, b = _grid("qp", 0.0), _grid("linear", 1.5)
    fin = pair_runs(a, b, _cell, "time_s", both_finished=True)
    assert len(fin) == 6
    b[3]["success"] = False  # operator 1, c1
    flipped = pair_runs(a, b, _cell, "time_s", both_finished=True)
    assert ("c1", 1, 0) not in flipped.keys and len(flipped) == 5
    assert (flipped.matched, flipped.finished_a, flipped.finished_b, flipped.finished_both) == (6, 6, 5, 5)
    assert len(pair_runs(a, b, _cell, "time_s")) == 6  # every pair still pairs
    b[3]["success"] = True
    a[0]["error"] = "RuntimeError: boom"  # operator 0, c0 raised: the pair stays, both sides NaN
    raised = pair_runs(a, b, _cell, "time_s")
    i = raised.keys.index(("c0", 0, 0))
    assert np.isnan(raised.a[i]) and np.isnan(raised.b[i]) and raised.finished_a == 5
    assert raised.test().n == 5 and int(np.isfinite(raised.b).sum()) == 5
    assert len(pair_runs(a, b, _cell, "time_s", both_finished=True)) == 5


def test_pair_runs_per_operator_means_and_many_to_one_match() -> None:
    a, b = _grid("qp", 0.0), _grid("linear", 0.0)
    for r in b:
        r["time_s"] += {0: 1.0, 1: 2.0, 2: 4.0}[r["operator"]] * (1 + (r["condition"] == "c1"))
    b[5]["error"] = "boom"  # operator 2, c1: left out of operator 2's means
    ops = pair_runs(a, b, _cell, "time_s", unit="operator")
    assert ops.keys == (0, 1, 2) and ops.matched == 6
    assert np.allclose(ops.b - ops.a, [1.5, 3.0, 4.0]) and np.allclose(ops.a, [10.5, 11.5, 12.0])
    # one manual run per operator pairs with each of that operator's runs
    manual = [_run(op, "manual", "manual", 20.0 + op) for op in range(3)]
    by_op = pair_runs(a, manual, _cell, "time_s", match=lambda r: (r["scenario"], r["operator"], r["replicate"]))
    assert len(by_op) == 6 and np.array_equal(by_op.b, [20.0, 21.0, 22.0, 20.0, 21.0, 22.0])
    # string pseudonyms sort after indices (operator_sort_key)
    people = pair_runs([_run("P1", "c0", "qp", 3.0), _run(0, "c0", "qp", 1.0)],
                       [_run("P1", "c0", "x", 4.0), _run(0, "c0", "x", 1.0)], _cell, "time_s", unit="operator",
                       order=lambda k: (k[0], operator_sort_key(k[1]), k[2]))
    assert people.keys == (0, "P1") and np.array_equal(people.b - people.a, [0.0, 1.0])


def test_count_signs_and_with_holm() -> None:
    a = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, math.nan]
    b = [0.0, 0.25, -0.25, 0.5, -0.5, 2.0, 1.0]
    assert count_signs(a, b) == (2, 1, 3)
    assert count_signs(a, b, tie=0.5) == (1, 3, 2)  # |d| < 0.5 tied; exactly 0.5 is not
    with pytest.raises(ValueError, match="tie"):
        count_signs(a, b, tie=-1.0)
    tests = [{"p": 0.01}, {"p": math.nan}, {"p": 0.04}, {"p": 0.03}]
    out = with_holm(tests)
    assert [t["p_holm"] for t in out[::2]] == [0.03, 0.06] and math.isnan(out[1]["p_holm"])
    assert "p_holm" not in tests[0] and out[3]["p_holm"] == holm([t["p"] for t in tests])[3]


def _jsonable(x: Any) -> Any:
    """As the summary writer stores it: NaN -> None, tuples -> lists."""
    return json.loads(json.dumps(x, allow_nan=True).replace("NaN", "null"))


@pytest.mark.parametrize("folder", sorted(p.parent.name for p in (ROOT / "docs" / "results").glob("*/summary.json")))
def test_paired_tests_regenerate_the_committed_study_summaries(folder: str) -> None:
    """The first replicate's paper tests and controller comparisons, paired by ``pair_runs``, are the committed
    summary.json's (bit for bit, before the Holm columns the replication adds)."""
    from bsc_qp.study.replication import rows_of_replicate

    base = ROOT / "docs" / "results" / folder
    rows = read_rows(base / "runs.csv")
    for study, s in json.loads((base / "summary.json").read_text())["studies"].items():
        rs = [r for r in rows_of_replicate(rows, 0) if r["study"] == study]
        comps = controller_comparisons(rs, study, others=[c for c in s["controllers"] if c != "qp"])
        hyps = paper_hypotheses(rs, s["controllers"])
        for got, want in ((comps, s["controller_comparisons"]), (hyps, s["paper_hypotheses"])):
            assert len(got) == len(want) > 0
            strip = [{k: v for k, v in t.items() if k not in ("p_holm", "rejected_holm")} for t in want]
            assert _same(_jsonable(got), strip)


def test_paired_table_regenerates_the_committed_sweep_table() -> None:
    """``paired_table`` over the committed held-out safety sweep's runs is its report's paired table, bit for bit."""
    path = ROOT / "benchmarks" / "results" / "safety_heldout" / "safety_heldout.json"
    want = json.loads(path.read_text())["paired"]
    scenarios = list(dict.fromkeys(t["scenario"] for t in want))
    controllers = ["qp", *dict.fromkeys(t["baseline"] for t in want)]
    got = paired_table(read_rows(path.parent / "runs.csv"), scenarios, controllers, "qp",
                       {t["metric"] for t in want})
    assert len(got) == len(want) > 50 and _same(_jsonable(got), want)
    assert sum(t["qp_better"] + t["qp_worse"] for t in got) > 0


def _benchmark(name: str) -> Any:
    import importlib.util

    spec = importlib.util.spec_from_file_location(name, ROOT / "benchmarks" / f"{name}.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_arbitration_evidence_pairs_as_pair_runs_does() -> None:
    """The arbitration tables pair the candidate's runs by (scenario, condition, seed, replicate) or per operator,
    a study's manual run by operator; a test per (scenario, controller, metric), Holm over the table."""
    mod = _benchmark("arbitration_evidence")
    cand, other = mod.CANDIDATE, "linear"
    rows = []
    for op in range(6):
        for i, cond in enumerate(("c0", "c1")):
            rows.append({**_run(op, cond, cand, 10.0 + op + i), "seed": 10 * op + i})
            rows.append({**_run(op, cond, other, 11.0 + 2 * op + i), "seed": 10 * op + i})
        rows.append({**_run(op, "manual", "manual", 30.0 + op), "seed": 999})
    for r in rows:
        r.update(stalled_s=0.0, commanded_stall_s=0.0, robot_at_fault_collisions=0, operator_deviation=0.1)

    def time_rows(lines: list[str]) -> dict[str, list[str]]:
        cells = [[c.strip() for c in line.strip("|").split("|")] for line in lines[2:]]
        return {c[1]: c for c in cells if c[2].startswith("time_s")}

    by_run = time_rows(mod._paired_rows(rows, by_operator=False))
    assert by_run[other][3] == "12" and by_run["manual"][3] == "12"  # 12 run pairs; manual pairs with each run
    assert float(by_run[other][6]) == pytest.approx(float(np.median(np.arange(6) + 1.0)))
    by_op = time_rows(mod._paired_rows(rows, by_operator=True))
    assert by_op[other][3] == "6" and float(by_op[other][7]) == pytest.approx(2 / 64, rel=0.01)
    rows[1]["success"] = False  # the other's run of operator 0, c0 no longer finished: one time pair fewer
    assert time_rows(mod._paired_rows(rows, by_operator=False))[other][3] == "11"


def test_ablation_pairs_as_pair_runs_does() -> None:
    """The ablation pairs an aid off against on by (scenario, condition, operator, replicate), pools several couples
    into one test and counts ties within one tick."""
    mod = _benchmark("ablation_aids")
    off = [_run(op, c, "qp", 20.0) for op in range(4) for c in ("c0", "c1")]
    on = [{**r, "controller": "qp+estimator", "time_s": 20.0 + d}
          for r, d in zip(off, (0.0, 0.04, -0.05, -1.0, 2.0, -3.0, 0.05, -0.5), strict=True)]
    on[4]["success"] = False
    by = {"qp": off, "qp+estimator": on}
    e = mod._paired(by, [("qp", "qp+estimator")], 0.0)
    assert (e["n"], e["ties"], e["faster"], e["slower"], e["fin_off"], e["fin_on"]) == (8, 2, 4, 2, 8, 7)
    assert e["median_diff"] == pytest.approx(-0.025)
    twice = mod._paired(by, [("qp", "qp+estimator"), ("qp", "qp+estimator")], 0.0)
    assert twice["n"] == 16 and twice["ties"] == 4
    del by["qp+estimator"][0]
    assert mod._paired(by, [("qp", "qp+estimator")], None)["ties"] == 1
    assert mod._paired(by, [("qp", "qp+estimator")], 0.3)["n"] == 0
