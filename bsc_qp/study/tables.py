"""Markdown sections of the study report: success, spread, hypotheses, replications.

Every function takes one study's part of ``summary.json`` (see
:func:`bsc_qp.study.report.build_summary`) and returns report lines; nothing is
computed here that the summary does not hold.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from .stats import ALPHA_LEVEL, BOOTSTRAP_RESAMPLES, PAIRS_ALL, PAIRS_FINISHED, POOLED_SCOPE

__all__ = [
    "controller_section",
    "fmt",
    "fmt_p",
    "hypotheses_section",
    "replication_section",
    "small_n_warning",
    "spread_section",
    "success_section",
    "table",
]

#: How a pair selection reads in the report.
PAIRS_LABEL: dict[str, str] = {
    PAIRS_FINISHED: "finished in both",
    PAIRS_ALL: "all runs (timed-out at the limit)",
}


def fmt(value: Any, spec: str = ".2f") -> str:
    """A value for a table cell: ``-`` for None/NaN, yes/no for booleans."""
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return format(value, spec) if math.isfinite(value) else "-"
    return str(value)


def fmt_p(value: Any) -> str:
    """A p-value with 3 significant digits; ``-`` for None/NaN."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    return f"{value:.3g}"


def _ci(ci: Any, spec: str = ".2f") -> str:
    if not ci or ci[0] is None or ci[1] is None:
        return "-"
    return f"[{fmt(ci[0], spec)}, {fmt(ci[1], spec)}]"


def _effect(value: Any, ci: Any, spec: str = ".2f") -> str:
    """A median difference with its interval; ``-`` without pairs."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    return f"{fmt(value, spec)} {_ci(ci, spec)}"


def table(header: Sequence[str], body: Sequence[Sequence[str]]) -> list[str]:
    """A markdown table."""
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(row) + " |" for row in body]
    return lines


def _comparison(h: Mapping[str, Any]) -> str:
    return (h["scenario"] + ": " if h["scenario"] else "") + f"{h['baseline']} vs {h['condition']}"


def small_n_warning(s: Mapping[str, Any]) -> list[str]:
    """A plain warning when some of the paper's tests have too few pairs to reject at 5 % at all."""
    need = int(s["min_pairs_to_reject"])
    tests = [t for rep in s["replicate_tests"] for t in rep["tests"] if t["kind"] == "hypothesis"]
    tested = [t for t in tests if t["p_value"] is not None]
    small = [t for t in tested if int(t["n_nonzero"]) < need]
    if not small:
        return []
    fewest = min(int(t["n_nonzero"]) for t in small)
    share = "None" if len(small) == len(tested) else f"{len(small)} of {len(tested)}"
    return [
        "",
        f"**Warning: too few pairs.** {share} of the paper's tests here (over all replicates) have at most "
        f"{need - 1} pairs with a non-zero difference (fewest: {fewest}). An exact two-sided Wilcoxon "
        f"signed-rank test with n pairs has minimum p = 2/2^n (n = {need - 1}: {2 / 2 ** (need - 1):.4g}), so "
        f"with n <= {need - 1} it cannot reject at {ALPHA_LEVEL:.0%} whatever the data: such a 'not rejected' "
        "is no evidence of no effect, and those tests are left out of the agreement with the paper."
        if share != "None"
        else f"**Warning: too few pairs.** Every paper test here has at most {need - 1} pairs with a non-zero "
        f"difference (fewest: {fewest}). An exact two-sided Wilcoxon signed-rank test with n pairs has minimum "
        f"p = 2/2^n (n = {need - 1}: {2 / 2 ** (need - 1):.4g}), so no test can reject at {ALPHA_LEVEL:.0%} "
        "whatever the data. No agreement with the paper's decisions is claimed.",
    ]


def success_section(s: Mapping[str, Any]) -> list[str]:
    """Finished within the time limit, per scenario, condition and controller (all replicates)."""
    lines = [
        "",
        "### Success (finished within the time limit)",
        "",
        "Runs over all replicates. A timed-out run ended at the scenario's time limit without reaching the goal.",
        "",
    ]
    body = [
        [
            d["scenario"],
            d["condition"],
            d["controller"],
            f"{d['finished']} / {d['runs']}",
            fmt(d["success_rate"], ".0%"),
            str(d["timed_out"]),
            str(d["errors"]),
        ]
        for d in s["success"]
    ]
    header = ["scenario", "condition", "controller", "finished / runs", "success", "timed out", "raised"]
    return lines + table(header, body)


def _pct(value: Any) -> str:
    return "-" if value is None else f"{100.0 * value:.1f} %"


def spread_section(s: Mapping[str, Any]) -> list[str]:
    """Between- and within-operator coefficients of variation per condition, manual first."""
    rows = sorted(
        s["spread"], key=lambda d: (s["scenarios"].index(d["scenario"]) if d["scenario"] in s["scenarios"] else 99)
    )
    manual_first = [d for d in rows if d["controller"] == "manual"] + [d for d in rows if d["controller"] != "manual"]
    by_scenario: list[Mapping[str, Any]] = []
    for scen in s["scenarios"]:
        by_scenario += [d for d in manual_first if d["scenario"] == scen]
    within_note = (
        "within = pooled SD across the replicates of the same operator and condition / mean"
        if s["replicates"] >= 2
        else "within needs --replicates >= 2 (one run per operator and condition here)"
    )
    lines = [
        "",
        "### Operator spread (coefficient of variation, finished runs)",
        "",
        "between = SD across operators / mean, one run each (as the paper's data), median over replicates; "
        f"{within_note}. Compare each BSC row with the manual row above it; the paper gives its volunteers' "
        "spread only as box plots (its Figs. of the doorway study), no numbers.",
        "",
    ]
    body = [
        [
            d["scenario"],
            d["condition"],
            d["controller"],
            f"{d['finished']} / {d['runs']}",
            fmt(d["time_s_mean"], ".1f"),
            _pct(d["time_s_between_cv"]),
            _pct(d["time_s_within_cv"]),
            fmt(d["distance_m_mean"], ".2f"),
            _pct(d["distance_m_between_cv"]),
            _pct(d["distance_m_within_cv"]),
        ]
        for d in by_scenario
    ]
    header = [
        "scenario",
        "condition",
        "controller",
        "finished / runs",
        "time mean [s]",
        "time between",
        "time within",
        "distance mean [m]",
        "distance between",
        "distance within",
    ]
    return lines + table(header, body)


def _agreement_line(s: Mapping[str, Any]) -> list[str]:
    parts, blocked = [], 0
    for c, a in s["paper_agreement"].items():
        blocked += a["cannot_reject"]
        if a["tested"]:
            extra = f" ({a['cannot_reject']} more have too few pairs to reject)" if a["cannot_reject"] else ""
            parts.append(f"{c} {a['agree']} of {a['tested']}{extra}")
    if not parts:
        return ["No agreement with the paper is claimed: no test has enough pairs to reject at 5 %.", ""]
    label = "first replicate, " if s["replicates"] > 1 else ""
    return [f"Same decision as the paper ({label}tests that can reject at 5 %): " + "; ".join(parts) + ".", ""]


def hypotheses_section(s: Mapping[str, Any]) -> list[str]:
    """The paper's tests on the first replicate, raw and Holm p, bootstrap interval of the median difference."""
    hyps = s["paper_hypotheses"]
    if not hyps:
        return []
    rep = ", first replicate" if s["replicates"] > 1 else ""
    family = s["replicate_tests"][0]["family_size"] if s["replicate_tests"] else 0
    lines = [
        "",
        f"### The paper's hypotheses{rep}: Wilcoxon signed-rank, paired per operator, 5 %",
        "",
        f"p (Holm): Holm-adjusted within the family of {family} tests: {s['holm_family']}. "
        f"95 % CI: percentile bootstrap of the median paired difference ({BOOTSTRAP_RESAMPLES} resamples of the "
        "pairs, seeded per test). '(n<6)': too few non-zero pairs for the test to reject at all.",
        "",
    ]
    lines += _agreement_line(s)
    show_pairs = any(h["pairs"] != PAIRS_ALL for h in hyps)
    body = []
    for h in hyps:
        row = [h["hypothesis"], h["controller"], _comparison(h), h["metric"]]
        if show_pairs:
            row.append(PAIRS_LABEL.get(h["pairs"], h["pairs"]))
        small = "" if h["can_reject"] or h["p_value"] is None else " (n<6)"
        row += [
            f"{h['n']} ({h['n_nonzero']})",
            f"{fmt(h['success_rate_baseline'], '.0%')} / {fmt(h['success_rate_condition'], '.0%')}",
            _effect(h["median_diff"], h["median_diff_ci95"]),
            fmt_p(h["p_value"]) + (f" ({h['note']})" if h["note"] else "") + small,
            fmt_p(h["p_holm"]),
            "-" if h["p_value"] is None else ("rejected" if h["rejected"] else "not rejected"),
            fmt_p(h["paper_p"]),
            "rejected" if h["paper_rejected"] else "not rejected",
            fmt(h["agrees"]) if h["agrees"] is not None or h["p_value"] is None else "n/a (n<6)",
            fmt(h["rank_biserial"]),
        ]
        body.append(row)
    header = ["hypothesis", "controller", "comparison", "metric"]
    if show_pairs:
        header.append("pairs")
    header += [
        "pairs (non-zero)",
        "finished (base / cond)",
        "median diff [95 % CI]",
        "p (sim)",
        "p (Holm)",
        "H0 (sim, raw p)",
        "p (paper)",
        "H0 (paper)",
        "agrees",
        "rank-biserial",
    ]
    return lines + table(header, body)


def replication_section(s: Mapping[str, Any]) -> list[str]:
    """Rejection rates over the replicates beside the paper's decisions, then every replicate's p-values."""
    records = s["replication"]
    if not records:
        return []
    r_total = s["replicates"]
    if r_total < 2:
        return [
            "",
            "### Replications",
            "",
            "One replication: the rejection rates below are 0 or 1. Rerun with `--replicates R` for rates over "
            "independent replications (same operators, new run seeds).",
        ]
    show_pairs = any(r["pairs"] != PAIRS_ALL for r in records)
    lines = [
        "",
        f"### Replications ({r_total} replicates: same operators, new run seeds)",
        "",
        "Rejection rate = share of the replicates whose test rejects at 5 % (raw p; Holm: within each "
        "replicate's family). Agreement = same decision as the paper, over the replicates with enough pairs to "
        "reject. Median effect = median of every operator x replicate paired difference (metric units); 95 % CI: "
        f"percentile bootstrap resampling operators (clusters: an operator's replicates stay together), "
        f"{BOOTSTRAP_RESAMPLES} resamples.",
        "",
    ]
    body = []
    for r in records:
        row = [r["hypothesis"], r["controller"], _comparison(r), r["metric"]]
        if show_pairs:
            row.append(PAIRS_LABEL.get(r["pairs"], r["pairs"]))
        row += [
            "rejects" if r["paper_rejects"] else "does not reject",
            f"{fmt(r['rejection_rate'], '.0%')} of {r['replicates']}"
            + (" (none can reject: n<6)" if r["replicates"] and not r["replicates_can_reject"] else ""),
            fmt(r["holm_rejection_rate"], ".0%"),
            fmt(r["agreement_rate"], ".0%") + ("" if r["replicates_can_reject"] == r["replicates"] else
                                               f" (of {r['replicates_can_reject']})"),
            fmt_p(r["median_p"]),
            f"{r['pairs_min']}-{r['pairs_max']}",
            _effect(r["median_effect"], r["median_effect_ci95"]),
        ]
        body.append(row)
    header = ["hypothesis", "controller", "comparison", "metric"]
    if show_pairs:
        header.append("pairs")
    header += [
        "paper",
        "rejection rate (raw)",
        "rejection rate (Holm)",
        "agreement",
        "median p",
        "non-zero pairs",
        "median effect [95 % CI]",
    ]
    lines += table(header, body)
    lines += _per_replicate_p(s)
    if s["controller_replication"]:
        lines += ["", "Pooled controller comparisons over the replicates (other - qp, operator means):", ""]
        lines += table(
            ["other", "metric", "rejection rate (raw)", "rejection rate (Holm)", "median of median diffs"],
            [
                [
                    c["other"],
                    c["metric"],
                    f"{fmt(c['rejection_rate'], '.0%')} of {c['replicates']}",
                    fmt(c["holm_rejection_rate"], ".0%"),
                    fmt(c["median_of_median_diff"], ".3g"),
                ]
                for c in s["controller_replication"]
            ],
        )
    return lines


def _per_replicate_p(s: Mapping[str, Any]) -> list[str]:
    reps = s["replicate_tests"]
    cells: dict[tuple, dict[int, Mapping[str, Any]]] = {}
    for rep in reps:
        for t in rep["tests"]:
            if t["kind"] == "hypothesis":
                key = (t["hypothesis"], t["controller"], t["scenario"], t["baseline"], t["condition"], t["metric"],
                       t["pairs"])
                cells.setdefault(key, {})[int(rep["replicate"])] = t
    idx = [int(rep["replicate"]) for rep in reps]
    labelled = any(key[-1] != PAIRS_ALL for key in cells)
    families = ", ".join(f"{rep['family_size']}" for rep in reps)
    lines = [
        "",
        "Every replicate's p-values of the paper's tests, raw / Holm (family sizes per replicate: "
        f"{families}; {s['holm_family']}). * = raw p < 5 %.",
        "",
    ]
    body = []
    for key, by_rep in cells.items():
        hyp, ctrl, scen, base, cond, metric, pairs = key
        label = f"{hyp}: {(scen + ': ') if scen else ''}{base} vs {cond}" + (
            f" ({PAIRS_LABEL.get(pairs, pairs)})" if labelled else ""
        )
        row = [label, ctrl]
        for i in idx:
            t = by_rep.get(i)
            if t is None or t["p_value"] is None:
                row.append("-")
            else:
                star = "*" if t["rejected"] else ""
                row.append(f"{fmt_p(t['p_value'])}{star} / {fmt_p(t['p_holm'])}")
        body.append(row)
    return lines + table(["test", "controller", *[f"r{i}" for i in idx]], body)


def controller_section(comparisons: Sequence[Mapping[str, Any]], replicates: int = 1) -> list[str]:
    """Pooled (one pair per operator) table, then per-condition p-values and effect sizes (first replicate)."""
    pooled = [c for c in comparisons if c["scope"] == POOLED_SCOPE]
    per_cond = [c for c in comparisons if c["scope"] != POOLED_SCOPE]
    rep = ", first replicate" if replicates > 1 else ""
    lines = [
        "",
        f"### Controller comparisons (diff = other - qp{rep})",
        "",
        "Pooled test: one pair per operator, each side the operator's mean over the BSC conditions "
        "(pairs are operators, not operator x condition units). p (Holm): adjusted within the replicate's "
        f"family (see the hypotheses). 95 % CI: percentile bootstrap of the median difference, "
        f"{BOOTSTRAP_RESAMPLES} resamples of the operators.",
        "",
    ]
    body = [
        [
            c["other"],
            c["metric"],
            f"{c['n']} ({c['n_nonzero']})",
            fmt(c["median_a"], ".3g"),
            fmt(c["median_b"], ".3g"),
            _effect(c["median_diff"], c.get("median_diff_ci95"), ".3g"),
            fmt_p(c["p_value"]) + (f" ({c['note']})" if c["note"] else ""),
            fmt_p(c.get("p_holm")),
            "yes" if c["rejected"] else "no",
            fmt(c["rank_biserial"]),
        ]
        for c in pooled
    ]
    header = [
        "other",
        "metric",
        "operators (non-zero)",
        "median qp (operator means)",
        "median other",
        "median diff [95 % CI]",
        "p",
        "p (Holm)",
        "p < 0.05 (raw)",
        "rank-biserial",
    ]
    lines += table(header, body)
    if per_cond:
        conds = list(dict.fromkeys(c["scope"] for c in per_cond))
        cell = {(c["other"], c["metric"], c["scope"]): c for c in per_cond}
        lines += [
            "",
            "Per condition, paired per operator: p / p (Holm) / rank-biserial / pairs (non-zero differences).",
            "",
        ]
        body = []
        for other, metric in dict.fromkeys((c["other"], c["metric"]) for c in per_cond):
            row = [other, metric]
            for cond in conds:
                c = cell.get((other, metric, cond))
                row.append(
                    "-"
                    if c is None
                    else f"{fmt_p(c['p_value'])} / {fmt_p(c.get('p_holm'))} / {fmt(c['rank_biserial'])} / "
                    f"{c['n_nonzero']}"
                )
            body.append(row)
        lines += table(["other", "metric", *conds], body)
    return lines
