"""Statistics of the studies: paired Wilcoxon signed-rank tests and effect sizes.

The paper (Sec. VI) tests every hypothesis with a Wilcoxon signed-rank test at the
5 % level, paired per volunteer. :func:`paired_test` does the same with
:func:`scipy.stats.wilcoxon` (``zero_method="wilcox"``: zero differences are
dropped; exact distribution for small samples without ties, as scipy chooses),
and adds the matched-pairs rank-biserial correlation (Kerby 2014) as effect size.

Convention: differences are ``b - a`` (condition minus baseline, or other
controller minus ``qp``); a positive median difference / rank-biserial means
``b`` is larger.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

__all__ = [
    "ALPHA_LEVEL",
    "COMPARISON_METRICS",
    "PAPER_HYPOTHESES",
    "POOLED_SCOPE",
    "PairedResult",
    "PaperHypothesis",
    "controller_comparisons",
    "describe",
    "paired_test",
    "paper_hypotheses",
    "rank_biserial",
]

#: Significance level of every test (paper Sec. VI: "tested at the 5% significance level").
ALPHA_LEVEL: float = 0.05

#: Metrics of the paired controller comparisons.
COMPARISON_METRICS: tuple[str, ...] = (
    "success",
    "collisions",
    "robot_at_fault_collisions",
    "time_s",
    "distance_m",
    "min_clearance_m",
    "operator_deviation",
)


@dataclass(frozen=True)
class PairedResult:
    """Outcome of one paired comparison (differences ``b - a``).

    Attributes:
        n: Complete pairs (both values finite).
        n_nonzero: Pairs with a non-zero difference (those the test uses).
        median_a: Median of ``a`` over the complete pairs.
        median_b: Median of ``b`` over the complete pairs.
        median_diff: Median of ``b - a``.
        statistic: Wilcoxon statistic (smaller rank sum) or NaN.
        p_value: Two-sided p-value; 1.0 when every difference is zero; NaN without pairs.
        rank_biserial: Matched-pairs rank-biserial correlation in [-1, 1]; 0 when all zero.
        note: ``""``, ``"no difference"`` or ``"no pairs"``.
    """

    n: int
    n_nonzero: int
    median_a: float
    median_b: float
    median_diff: float
    statistic: float
    p_value: float
    rank_biserial: float
    note: str = ""

    @property
    def rejected(self) -> bool:
        """True when the null hypothesis (same distribution) is rejected at 5 %."""
        return bool(np.isfinite(self.p_value) and self.p_value < ALPHA_LEVEL)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able dict including ``rejected``."""
        return {**asdict(self), "rejected": self.rejected}


def rank_biserial(diff: Iterable[float]) -> float:
    """Matched-pairs rank-biserial correlation of paired differences (Kerby 2014).

    ``r = (T+ - T-) / (T+ + T-)`` with ``T+``/``T-`` the sums of the (average) ranks of
    ``|d|`` over the positive/negative non-zero differences.

    Returns:
        r in [-1, 1]; 0.0 when no difference is non-zero.
    """
    from scipy.stats import rankdata

    d = np.asarray(list(diff), dtype=float)
    d = d[np.isfinite(d) & (d != 0.0)]
    if d.size == 0:
        return 0.0
    ranks = rankdata(np.abs(d))
    t_plus = float(ranks[d > 0].sum())
    t_minus = float(ranks[d < 0].sum())
    return (t_plus - t_minus) / (t_plus + t_minus)


def paired_test(a: Sequence[float], b: Sequence[float]) -> PairedResult:
    """Two-sided Wilcoxon signed-rank test of paired samples, differences ``b - a``.

    Pairs with a non-finite value (e.g. a run that raised) are dropped. Never raises on
    degenerate input: all-zero differences give ``p = 1.0`` ("no difference"), no pairs
    give ``p = NaN`` ("no pairs").

    Args:
        a: Baseline values, one per pair.
        b: Compared values, same length and pairing.

    Returns:
        The result.

    Raises:
        ValueError: ``a`` and ``b`` differ in length.
    """
    from scipy.stats import wilcoxon

    xa = np.asarray(a, dtype=float)
    xb = np.asarray(b, dtype=float)
    if xa.shape != xb.shape:
        raise ValueError(f"paired samples differ in shape: {xa.shape=} but {xb.shape=}")
    ok = np.isfinite(xa) & np.isfinite(xb)
    xa, xb = xa[ok], xb[ok]
    n = int(xa.size)
    if n == 0:
        nan = math.nan
        return PairedResult(0, 0, nan, nan, nan, nan, nan, nan, "no pairs")
    d = xb - xa
    n_nonzero = int(np.count_nonzero(d))
    med_a, med_b, med_d = float(np.median(xa)), float(np.median(xb)), float(np.median(d))
    if n_nonzero == 0:
        return PairedResult(n, 0, med_a, med_b, med_d, math.nan, 1.0, 0.0, "no difference")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = wilcoxon(d, zero_method="wilcox", alternative="two-sided")
    p = float(res.pvalue)
    if not math.isfinite(p):  # defensive: scipy gives NaN for some degenerate inputs
        p = 1.0
    return PairedResult(n, n_nonzero, med_a, med_b, med_d, float(res.statistic), p, rank_biserial(d))


@dataclass(frozen=True)
class PaperHypothesis:
    """One of the paper's tests with its reported p-value.

    Attributes:
        hypothesis: Label, e.g. ``"H1 delay: time"``.
        study: ``"validation"`` or ``"dynamic"``.
        scenario: Scenario the test is restricted to, or None for all of the study's.
        baseline: Condition the comparison is against (``"bsc"`` or ``"manual"``).
        condition: Compared condition.
        metric: Metric column.
        paper_p: p-value reported in the paper.
    """

    hypothesis: str
    study: str
    scenario: str | None
    baseline: str
    condition: str
    metric: str
    paper_p: float


def _paper_table() -> tuple[PaperHypothesis, ...]:
    # Paper Sec. VI-A (validation, n = 12) and Sec. VI-B (dynamic, 7 + 7); see DESIGN.md.
    rows: list[PaperHypothesis] = []
    for cond, p in zip(("delay_0.5", "delay_1.0", "delay_2.0"), (0.0269, 0.0269, 4.88e-4), strict=True):
        rows.append(PaperHypothesis("H1 delay: time", "validation", None, "bsc", cond, "time_s", p))
    for cond, p in zip(("delay_0.5", "delay_1.0", "delay_2.0"), (0.33, 0.56, 0.0093), strict=True):
        rows.append(PaperHypothesis("H2 delay: distance", "validation", None, "bsc", cond, "distance_m", p))
    for cond, p in zip(("drift_0.1", "drift_0.3", "drift_0.5"), (0.62, 0.17, 0.10), strict=True):
        rows.append(PaperHypothesis("H3 drift: distance", "validation", None, "bsc", cond, "distance_m", p))
    for cond, p in zip(("drift_0.1", "drift_0.3", "drift_0.5"), (0.51, 0.034, 4.88e-4), strict=True):
        rows.append(PaperHypothesis("H4 drift: time", "validation", None, "bsc", cond, "time_s", p))
    rows.append(PaperHypothesis("H5 manual vs BSC: time", "dynamic", "construction", "manual", "bsc", "time_s", 0.8125))
    rows.append(PaperHypothesis("H5 manual vs BSC: time", "dynamic", "lab", "manual", "bsc", "time_s", 0.0938))
    return tuple(rows)


#: The paper's hypotheses and reported p-values, in the paper's order.
PAPER_HYPOTHESES: tuple[PaperHypothesis, ...] = _paper_table()


def _rows_by_operator(
    rows: Iterable[Mapping[str, Any]], study: str, scenario: str | None, condition: str, controller: str
) -> dict[int, Mapping[str, Any]]:
    out: dict[int, Mapping[str, Any]] = {}
    for r in rows:
        if r["study"] != study or r["condition"] != condition or r["controller"] != controller:
            continue
        if scenario is not None and r["scenario"] != scenario:
            continue
        out[int(r["operator"])] = r
    return out


def _controller_of(condition_is_manual: bool, controller: str) -> str:
    return "manual" if condition_is_manual else controller


def _pair(
    rows: Sequence[Mapping[str, Any]],
    study: str,
    scenario: str | None,
    cond_a: str,
    ctrl_a: str,
    cond_b: str,
    ctrl_b: str,
    metric: str,
) -> tuple[PairedResult, float, float]:
    """Paired test plus the success rates of both sides over the operators run in both."""
    ra = _rows_by_operator(rows, study, scenario, cond_a, ctrl_a)
    rb = _rows_by_operator(rows, study, scenario, cond_b, ctrl_b)
    ops = sorted(set(ra) & set(rb))
    res = paired_test([float(ra[o][metric]) for o in ops], [float(rb[o][metric]) for o in ops])
    if not ops:
        return res, math.nan, math.nan
    succ_a = sum(bool(ra[o]["success"]) for o in ops) / len(ops)
    succ_b = sum(bool(rb[o]["success"]) for o in ops) / len(ops)
    return res, succ_a, succ_b


def paper_hypotheses(rows: Sequence[Mapping[str, Any]], controllers: Sequence[str]) -> list[dict[str, Any]]:
    """The paper's tests on simulated data, for each controller, beside the paper's p-values.

    Only hypotheses whose study appears in ``rows`` are evaluated.

    Returns:
        One dict per (hypothesis, controller) with the :class:`PaperHypothesis` fields, the
        controller, ``paper_rejected``, the :class:`PairedResult` fields, ``rejected``,
        ``success_rate_baseline`` / ``success_rate_condition`` (over the paired operators) and
        ``agrees`` (same decision as the paper; None without pairs).
    """
    studies = {r["study"] for r in rows}
    out: list[dict[str, Any]] = []
    for h in PAPER_HYPOTHESES:
        if h.study not in studies:
            continue
        for ctrl in controllers:
            res, succ_a, succ_b = _pair(
                rows,
                h.study,
                h.scenario,
                h.baseline,
                _controller_of(h.baseline == "manual", ctrl),
                h.condition,
                ctrl,
                h.metric,
            )
            paper_rejected = h.paper_p < ALPHA_LEVEL
            out.append(
                {
                    **asdict(h),
                    "controller": ctrl,
                    "paper_rejected": paper_rejected,
                    **res.to_dict(),
                    "success_rate_baseline": succ_a,
                    "success_rate_condition": succ_b,
                    "agrees": (res.rejected == paper_rejected) if np.isfinite(res.p_value) else None,
                }
            )
    return out


#: ``scope`` of the pooled controller comparison (one pair per operator).
POOLED_SCOPE: str = "pooled"


def _value(row: Mapping[str, Any], metric: str) -> float:
    """A run's metric as a float; NaN for a run that raised (pairwise deletion, also for ``success``)."""
    if row.get("error"):
        return math.nan
    try:
        return float(row[metric])
    except (TypeError, ValueError):
        return math.nan


def controller_comparisons(
    rows: Sequence[Mapping[str, Any]],
    study: str,
    baseline: str = "qp",
    others: Sequence[str] = ("linear", "linear-angular"),
    metrics: Sequence[str] = COMPARISON_METRICS,
) -> list[dict[str, Any]]:
    """Paired comparisons of ``baseline`` against each other controller (differences ``other - baseline``).

    Two kinds of test per (other, metric), told apart by ``scope``:

    - per condition (``scope`` = the condition's name): one pair per operator, the two
      controllers' runs of that condition (same seed) -- the paper's operator-paired design;
    - ``scope = "pooled"`` (:data:`POOLED_SCOPE`): one pair per operator, each side the
      operator's mean over the BSC conditions both controllers completed.

    An operator's runs under different conditions share the operator, so they are not
    independent pairs; pooling operator x condition units into one test would overstate the
    evidence, hence the per-operator means. Runs that raised are left out (pairwise deletion).

    Returns:
        One dict per (other, metric, scope), pooled first and then the conditions in plan
        order: ``study``, ``baseline``, ``other``, ``metric``, ``scope``, ``unit`` (what a pair
        is), ``n_conditions`` and the :class:`PairedResult` fields. Empty if ``baseline`` was
        not run.
    """
    from .design import VALIDATION_CONDITIONS

    units: dict[str, dict[tuple[int, str, int], Mapping[str, Any]]] = {}
    for r in rows:
        if r["study"] == study and r["controller"] != "manual":
            units.setdefault(r["controller"], {})[(int(r["operator"]), str(r["condition"]), int(r["seed"]))] = r
    out: list[dict[str, Any]] = []
    if baseline not in units:
        return out
    known = [c.name for c in VALIDATION_CONDITIONS]
    for other in others:
        if other not in units:
            continue
        keys = sorted(set(units[baseline]) & set(units[other]))
        present = {k[1] for k in keys}
        conditions = [c for c in known if c in present] + sorted(present - set(known))
        operators = sorted({k[0] for k in keys})
        for metric in metrics:
            a = {k: _value(units[baseline][k], metric) for k in keys}
            b = {k: _value(units[other][k], metric) for k in keys}
            head = {"study": study, "baseline": baseline, "other": other, "metric": metric}
            mean_a, mean_b = [], []
            for op in operators:
                both = [k for k in keys if k[0] == op and math.isfinite(a[k]) and math.isfinite(b[k])]
                mean_a.append(float(np.mean([a[k] for k in both])) if both else math.nan)
                mean_b.append(float(np.mean([b[k] for k in both])) if both else math.nan)
            out.append(
                {
                    **head,
                    "scope": POOLED_SCOPE,
                    "unit": "operator (mean over conditions)",
                    "n_conditions": len(conditions),
                    **paired_test(mean_a, mean_b).to_dict(),
                }
            )
            for cond in conditions:
                ks = [k for k in keys if k[1] == cond]
                res = paired_test([a[k] for k in ks], [b[k] for k in ks])
                out.append({**head, "scope": cond, "unit": "operator", "n_conditions": 1, **res.to_dict()})
    return out


def _q(values: np.ndarray, q: float) -> float:
    return float(np.quantile(values, q)) if values.size else math.nan


def describe(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Per (study, scenario, condition, controller): counts, success rate, medians and IQRs.

    Returns:
        One dict per group, in first-appearance order: ``n``, ``errors`` (runs that raised),
        ``success_rate``, ``time_s_median``/``_q1``/``_q3``, ``distance_m_median``/``_q1``/``_q3``,
        ``collisions_mean``, ``robot_at_fault_collisions_mean``, ``min_clearance_m_median``,
        ``mean_alpha_median``, ``fallback_count_mean``.
    """
    groups: dict[tuple, list[Mapping[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["study"], r["scenario"], r["condition"], r["controller"]), []).append(r)
    out: list[dict[str, Any]] = []
    for (study, scenario, condition, controller), rs in groups.items():

        def col(name: str, rs: list[Mapping[str, Any]] = rs) -> np.ndarray:
            v = np.array([float(r[name]) for r in rs], dtype=float)
            return v[np.isfinite(v)]

        d: dict[str, Any] = {
            "study": study,
            "scenario": scenario,
            "condition": condition,
            "controller": controller,
            "n": len(rs),
            "errors": sum(1 for r in rs if r["error"]),
            "success_rate": sum(1 for r in rs if r["success"]) / len(rs),
        }
        for name in ("time_s", "distance_m"):
            v = col(name)
            d[f"{name}_median"] = _q(v, 0.5)
            d[f"{name}_q1"] = _q(v, 0.25)
            d[f"{name}_q3"] = _q(v, 0.75)
        for name in ("collisions", "robot_at_fault_collisions", "fallback_count"):
            v = col(name)
            d[f"{name}_mean"] = float(v.mean()) if v.size else math.nan
        for name in ("min_clearance_m", "mean_alpha"):
            d[f"{name}_median"] = _q(col(name), 0.5)
        out.append(d)
    return out
