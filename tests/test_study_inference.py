"""Holm, bootstrap intervals, the small-n rule, finished-both pairs, success and spread tables."""

from __future__ import annotations

import math

import numpy as np
import pytest
import test_study_fakes as fakes

from bsc_qp.study.replication import operator_spread, success_table
from bsc_qp.study.report import build_summary, render_markdown
from bsc_qp.study.stats import (
    PAPER_HYPOTHESES,
    bootstrap_median_ci,
    can_reject,
    cluster_bootstrap_median_ci,
    holm,
    hypothesis_pairs,
    min_pairs_to_reject,
    paired_test,
    paper_hypotheses,
)
from bsc_qp.study.store import read_rows
from bsc_qp.study.sweep import run_study


def test_holm_hand_computed():
    # m = 4 finite p: sorted 0.005, 0.01, 0.03, 0.04 -> x4, x3, x2, x1 = 0.02, 0.03, 0.06, 0.04;
    # running maximum: 0.02, 0.03, 0.06, 0.06. The NaN (a test without pairs) is not in the family.
    adj = holm([0.01, 0.04, 0.03, 0.005, math.nan])
    assert adj[:4] == pytest.approx([0.03, 0.06, 0.06, 0.02], abs=1e-15)
    assert math.isnan(adj[4])
    assert holm([0.5, 0.6]) == [1.0, 1.0]  # capped at 1
    assert holm([0.2]) == [0.2]
    assert holm([]) == []
    # Ties keep equal adjusted values whatever their input order.
    assert holm([0.01, 0.01, 0.2]) == pytest.approx([0.03, 0.03, 0.2])


def test_small_n_rule_matches_exact_wilcoxon():
    assert min_pairs_to_reject() == 6
    assert not can_reject(5) and can_reject(6)
    # All differences of one sign: the smallest exact p for n pairs is 2 / 2**n.
    for n in range(1, 8):
        res = paired_test(np.zeros(n), np.arange(1.0, n + 1))
        assert res.p_value == pytest.approx(2.0 / 2**n)
        assert res.rejected == can_reject(n)
    with pytest.raises(ValueError, match="alpha"):
        min_pairs_to_reject(1.5)


def test_bootstrap_interval_deterministic_and_sane():
    d = np.array([0.3, -0.1, 0.8, 1.2, 0.4, 0.5, 0.9, -0.2, 0.6])
    a = bootstrap_median_ci(d, seed=11)
    assert a == bootstrap_median_ci(d, seed=11)  # bit for bit
    x = np.random.default_rng(5).normal(size=40)
    assert len({bootstrap_median_ci(x, seed=k) for k in range(10)}) > 1  # the seed is used
    assert d.min() <= a[0] <= float(np.median(d)) <= a[1] <= d.max()
    assert bootstrap_median_ci([2.0, 2.0, 2.0], seed=1) == (2.0, 2.0)
    assert all(math.isnan(v) for v in bootstrap_median_ci([math.nan], seed=1))
    with pytest.raises(ValueError, match="resamples"):
        bootstrap_median_ci(d, seed=1, resamples=0)
    # Clusters: an operator's replicate differences are resampled together.
    c = cluster_bootstrap_median_ci([[1.0, 1.1], [2.0, 2.2], [3.0]], seed=3)
    assert c == cluster_bootstrap_median_ci([[1.0, 1.1], [2.0, 2.2], [3.0]], seed=3)
    assert 1.0 <= c[0] <= c[1] <= 3.0


def test_bootstrap_coverage_near_nominal():
    # 300 samples of n = 40 from N(1, 1): the percentile interval of the median should cover the
    # true median 1.0 about 95 % of the time (percentile intervals of a median run a little low).
    rng = np.random.default_rng(2024)
    hits = 0
    trials = 300
    for i in range(trials):
        lo, hi = bootstrap_median_ci(rng.normal(1.0, 1.0, 40), seed=i, resamples=1000)
        hits += lo <= 1.0 <= hi
    assert 0.88 <= hits / trials <= 0.99


def _row(op, scen, cond, ctrl, t, success=True, error="", rep=0):
    return {
        "study": "dynamic", "operator": op, "scenario": scen, "condition": cond, "controller": ctrl,
        "seed": 100 * rep + 10 * op + (cond == "bsc"), "replicate": rep, "time_s": t, "distance_m": 5.0,
        "success": success, "error": error, "collisions": 0, "robot_at_fault_collisions": 0,
        "min_clearance_m": 0.2, "operator_deviation": 0.1, "mean_alpha": 0.3, "fallback_count": 0,
    }


def test_finished_both_pairs_and_success_table():
    rows = []
    for op in range(4):
        rows.append(_row(op, "lab", "manual", "manual", 30.0 + op))
        rows.append(_row(op, "lab", "bsc", "qp", 32.0 + op))
    rows[3] = _row(1, "lab", "bsc", "qp", 120.0, success=False)  # timed out
    rows[4] = _row(2, "lab", "manual", "manual", math.nan, success=False, error="RuntimeError: boom")
    h = next(x for x in PAPER_HYPOTHESES if x.scenario == "lab")
    ops_all, a, b, counts = hypothesis_pairs(rows, h, "qp", "all")
    assert ops_all == [0, 1, 2, 3] and b[1] == 120.0 and math.isnan(a[2])
    assert counts == {"operators_both": 4, "finished_baseline": 3, "finished_condition": 3, "finished_both": 2}
    ops_fin, a, b, _ = hypothesis_pairs(rows, h, "qp", "finished_both")
    assert ops_fin == [0, 3] and list(b - a) == [2.0, 2.0]
    hyps = {x["pairs"]: x for x in paper_hypotheses(rows, ["qp"]) if x["scenario"] == "lab"}
    assert hyps["finished_both"]["n"] == 2 and hyps["finished_both"]["median_diff"] == 2.0
    # All runs: the raised run is dropped, the timed-out one enters at its 120 s.
    assert hyps["all"]["n"] == 3 and hyps["all"]["median_diff"] == 2.0 and hyps["all"]["median_b"] == 35.0
    assert not hyps["all"]["can_reject"] and hyps["all"]["agrees"] is None
    table = {(d["condition"], d["controller"]): d for d in success_table(rows)}
    assert table[("bsc", "qp")] == table[("bsc", "qp")] | {"runs": 4, "finished": 3, "timed_out": 1, "errors": 0}
    assert table[("manual", "manual")] | {} == table[("manual", "manual")] | {"finished": 3, "timed_out": 0,
                                                                              "errors": 1}


def test_operator_spread_between_and_within():
    # Two operators x two replicates, manual: op 0 drives 10, 12 s, op 1 drives 20, 22 s.
    rows = [_row(op, "lab", "manual", "manual", t, rep=rep) for op, rep, t in
            [(0, 0, 10.0), (0, 1, 12.0), (1, 0, 20.0), (1, 1, 22.0)]]
    rows.append(_row(2, "lab", "manual", "manual", 120.0, success=False, rep=0))  # timed out: left out
    (d,) = operator_spread(rows)
    assert d["runs"] == 5 and d["finished"] == 4 and d["time_s_mean"] == pytest.approx(16.0)
    # within: each operator's variance is 2 -> SD sqrt(2) over the grand mean 16.
    assert d["time_s_within_cv"] == pytest.approx(math.sqrt(2.0) / 16.0)
    # between: per replicate SD / mean across operators: sqrt(50)/15 and sqrt(50)/17, median of the two.
    assert d["time_s_between_cv"] == pytest.approx(np.median([math.sqrt(50) / 15, math.sqrt(50) / 17]))
    (one,) = operator_spread([r for r in rows if r["replicate"] == 0])
    assert one["time_s_within_cv"] is None


def test_two_operators_warn_and_claim_no_agreement(tmp_path):
    run_study(
        "validation", tmp_path, controllers=("qp",), n_operators=2, seed=0, operators_fn=fakes.fake_operators,
        episode_fn=fakes.fake_episode, report=False,
    )
    summary = build_summary(read_rows(tmp_path / "runs.csv"))
    s = summary["studies"]["validation"]
    assert s["paper_agreement"]["qp"] == {"agree": 0, "tested": 0, "cannot_reject": 12}
    assert all(h["agrees"] is None for h in s["paper_hypotheses"])
    text = render_markdown(summary, {})
    assert "Warning: too few pairs" in text and "minimum p = 2/2^n" in text
    assert "Same decision as the paper" not in text
    assert "No agreement with the paper is claimed" in text


def test_exact_tied_path_equals_scipy_permutation():
    # paired_test answers samples with ties or zeros (n <= 13) itself; scipy enumerates the sign
    # flips with permutation_test. Same statistic and p, bit for bit.
    import warnings

    from scipy.stats import wilcoxon

    rng = np.random.default_rng(7)
    for _ in range(25):
        n = int(rng.integers(2, 11))
        d = rng.integers(-3, 4, size=n).astype(float) * 0.05
        if not np.any(d):
            continue
        res = paired_test(np.zeros(n), d)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ref = wilcoxon(d, zero_method="wilcox", alternative="two-sided")
        assert res.p_value == float(ref.pvalue) and res.statistic == float(ref.statistic), d
