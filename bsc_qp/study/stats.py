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
import zlib
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any, Literal

import numpy as np

from .store import operator_id, operator_sort_key

__all__ = [
    "ALPHA_LEVEL",
    "BOOTSTRAP_RESAMPLES",
    "CLOSE_M",
    "DESCRIBE_STATISTICS",
    "EXACT_PERMUTATION_MAX_N",
    "COMPARISON_METRICS",
    "PAIRS_ALL",
    "PAIRS_BY_STUDY",
    "PAIRS_FINISHED",
    "PAIR_UNITS",
    "PAPER_HYPOTHESES",
    "POOLED_SCOPE",
    "PairedResult",
    "Pairs",
    "PaperHypothesis",
    "SWEEP_STATISTICS",
    "Statistic",
    "bootstrap_median_ci",
    "can_reject",
    "cluster_bootstrap_median_ci",
    "controller_comparisons",
    "count_signs",
    "describe",
    "exact_signed_rank",
    "holm",
    "hypothesis_label",
    "hypothesis_pairs",
    "min_pairs_to_reject",
    "pair_runs",
    "paired_test",
    "paper_hypotheses",
    "rank_biserial",
    "stable_seed",
    "summarise",
    "with_holm",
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


def paired_test(a: Sequence[float] | np.ndarray, b: Sequence[float] | np.ndarray) -> PairedResult:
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
    nz = d[d != 0.0]
    tied = np.unique(np.abs(nz)).size < nz.size
    if (tied or n_nonzero < n) and n <= EXACT_PERMUTATION_MAX_N:
        statistic, p = exact_signed_rank(nz)
    else:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = wilcoxon(d, zero_method="wilcox", alternative="two-sided")
        statistic, p = float(res.statistic), float(res.pvalue)
    if not math.isfinite(p):  # defensive: scipy gives NaN for some degenerate inputs
        p = 1.0
    return PairedResult(n, n_nonzero, med_a, med_b, med_d, statistic, p, rank_biserial(d))


#: Up to this many pairs (zeros included) scipy's ``wilcoxon`` answers a sample with ties or
#: zeros by enumerating all 2**n sign flips (a ``permutation_test``, ~30 ms a call); above it, by
#: the normal approximation. :func:`paired_test` computes the same exact p by
#: :func:`exact_signed_rank` (microseconds) and calls scipy for everything else.
EXACT_PERMUTATION_MAX_N: int = 13


def exact_signed_rank(d: np.ndarray) -> tuple[float, float]:
    """Exact two-sided Wilcoxon signed-rank test of non-zero differences, ties allowed.

    The null distribution of ``T+`` (sum of the average ranks of ``|d|`` over the positive
    differences) over all ``2**n`` equally likely sign patterns, by dynamic programming over
    the doubled (integer) ranks; ``p = min(1, 2 min(P(T+ <= t), P(T+ >= t)))``. This is the
    p-value scipy's ``wilcoxon`` gets by enumerating the sign flips with
    ``scipy.stats.permutation_test`` (tested equal).

    Args:
        d: Non-zero finite differences (1-D).

    Returns:
        ``(min(T+, T-), p)``.
    """
    from scipy.stats import rankdata

    ranks2 = np.rint(2.0 * rankdata(np.abs(d))).astype(np.int64)  # average ranks are k/2
    t_obs = int(ranks2[d > 0].sum())
    counts = np.zeros(int(ranks2.sum()) + 1, dtype=np.float64)  # counts <= 2**n: exact in float64 for n <= 53
    counts[0] = 1.0
    for r in ranks2:
        counts[r:] = counts[r:] + counts[: counts.size - r].copy()
    total = float(2 ** d.size)
    p_le = counts[: t_obs + 1].sum() / total
    p_ge = counts[t_obs:].sum() / total
    t_plus = t_obs / 2.0
    t_minus = ranks2.sum() / 2.0 - t_plus
    return float(min(t_plus, t_minus)), float(min(1.0, 2.0 * min(p_le, p_ge)))


def min_pairs_to_reject(alpha: float = ALPHA_LEVEL) -> int:
    """Fewest non-zero pairs with which a two-sided exact Wilcoxon signed-rank test can reject at ``alpha``.

    With n non-zero pairs the smallest attainable exact two-sided p is ``2 / 2**n`` (every
    difference of one sign), so the answer is the smallest n with ``2 / 2**n < alpha``: 6 at
    5 % (2/64 = 0.031; n = 5 gives 2/32 = 0.0625).

    Raises:
        ValueError: ``alpha`` not in (0, 1).
    """
    if not 0.0 < alpha < 1.0:
        raise ValueError(f"alpha must be in (0, 1), got {alpha}")
    n = 1
    while 2.0 / 2.0**n >= alpha:
        n += 1
    return n


def can_reject(n_nonzero: int, alpha: float = ALPHA_LEVEL) -> bool:
    """False when ``n_nonzero`` pairs are too few for any exact Wilcoxon test to reject at ``alpha``."""
    return int(n_nonzero) >= min_pairs_to_reject(alpha)


def holm(p_values: Sequence[float]) -> list[float]:
    """Holm's step-down adjusted p-values (Holm 1979), controlling the family-wise error rate.

    The family is every finite p in ``p_values``; NaN entries (tests without pairs) stay NaN and
    do not count. With the m finite p sorted ascending, ``p_(i)`` is adjusted to
    ``max_{j <= i} min(1, (m - j + 1) p_(j))`` (1-based); reject where the adjusted p < alpha.

    Returns:
        Adjusted p-values in the input order.
    """
    p = np.asarray(p_values, dtype=float)
    out = np.full(p.shape, math.nan)
    idx = np.flatnonzero(np.isfinite(p))
    m = idx.size
    if m == 0:
        return out.tolist()
    order = idx[np.argsort(p[idx], kind="stable")]
    scaled = np.minimum(1.0, (m - np.arange(m)) * p[order])
    out[order] = np.maximum.accumulate(scaled)
    return out.tolist()


#: What a pair is in :func:`pair_runs`: two runs, or one operator (the means over that operator's pairs).
PAIR_UNITS: tuple[str, ...] = ("run", "operator")

Row = Mapping[str, Any]


def _value(row: Row, metric: str) -> float:
    """A run's metric as a float; NaN for a run that raised (pairwise deletion, also for ``success``) or without it."""
    if row.get("error"):
        return math.nan
    v = row.get(metric)  # absent (an older file): unknown
    try:
        return float(v) if v is not None else math.nan
    except (TypeError, ValueError):
        return math.nan


def _finished(row: Row) -> bool:
    return bool(row["success"]) and not row.get("error")


@dataclass(frozen=True, eq=False)
class Pairs:
    """Aligned paired values of one metric (:func:`pair_runs`): pair ``i`` is ``(a[i], b[i])``, named ``keys[i]``.

    Attributes:
        keys: The pairs' keys (unit ``"run"``: the ``key`` of the ``rows_a`` run; unit ``"operator"``: the operator),
            in order.
        a: The ``rows_a`` side's values (NaN where the run lacks the metric, and on both sides where a run of
            the pair raised).
        b: The ``rows_b`` side's values, same pairing.
        matched: Run pairs matched, before the ``both_finished`` selection (runs that raised included).
        finished_a: Of those, pairs whose ``rows_a`` run finished (reached the goal, did not raise).
        finished_b: Pairs whose ``rows_b`` run finished.
        finished_both: Pairs whose two runs finished.
    """

    keys: tuple[Any, ...]
    a: np.ndarray
    b: np.ndarray
    matched: int
    finished_a: int
    finished_b: int
    finished_both: int

    def __len__(self) -> int:
        """Number of pairs."""
        return len(self.keys)

    def where(self, keep: Sequence[bool] | np.ndarray) -> Pairs:
        """The pairs where ``keep`` (one flag a pair) is true, in the same order (the counts stay those given).

        Raises:
            ValueError: ``keep`` has another length than the pairs.
        """
        if len(keep) != len(self.keys):
            raise ValueError(f"keep has {len(keep)} flags for {len(self.keys)} pairs")
        idx = [i for i, k in enumerate(keep) if k]
        return Pairs(tuple(self.keys[i] for i in idx), self.a[idx], self.b[idx], self.matched, self.finished_a,
                     self.finished_b, self.finished_both)

    def test(self) -> PairedResult:
        """:func:`paired_test` of the pairs (differences ``b - a``)."""
        return paired_test(self.a, self.b)


def pair_runs(
    rows_a: Iterable[Row],
    rows_b: Iterable[Row],
    key: Callable[[Row], Any],
    metric: str,
    *,
    match: Callable[[Row], Any] | None = None,
    order: Callable[[Any], Any] | None = None,
    both_finished: bool = False,
    unit: Literal["run", "operator"] = "run",
) -> Pairs:
    """The one pairing of runs: ``rows_a``'s runs against ``rows_b``'s, aligned on a key (differences ``b - a``).

    A run of ``rows_a`` (one per ``key``; a later row of the same key replaces an earlier one) pairs with the run of
    ``rows_b`` of the same ``match`` (default ``key``), so several runs of ``rows_a`` may share one of ``rows_b``
    (a study's manual run pairs with each of that operator's controller runs). A pair with a run that raised is
    kept with NaN on both sides (pairwise deletion: :func:`paired_test`, the operator means and any mean over a
    side leave it out; the ``finished_*`` counts count that run unfinished), so callers that leave such rows out
    beforehand get the same tests.

    Args:
        rows_a: The baseline side's runs (``runs.csv`` rows).
        rows_b: The compared side's runs.
        key: A run's pair key, e.g. ``(scenario, condition, operator, replicate)``.
        metric: The column paired (``success`` counts 1.0 / 0.0).
        match: The key ``rows_b``'s runs are found by, applied to both sides (default ``key``).
        order: Sort key of the pair keys (default their natural order).
        both_finished: Only the pairs whose two runs finished (reached the goal, did not raise).
        unit: ``"run"``: a pair per ``rows_a`` run; ``"operator"``: a pair per operator (the ``rows_a`` run's
            ``operator``, in :func:`~bsc_qp.study.store.operator_sort_key` order), each side the mean over that
            operator's pairs whose two values are finite (NaN without any). One operator's runs are not independent
            pairs; their means are.

    Returns:
        The aligned values.

    Raises:
        ValueError: Unknown ``unit``.
    """
    if unit not in PAIR_UNITS:
        raise ValueError(f"unknown pair unit {unit!r}; choose from {list(PAIR_UNITS)}")
    link = key if match is None else match
    index_a = {key(r): r for r in rows_a}
    index_b = {link(r): r for r in rows_b}
    matched = [(k, ra, rb) for k, ra in index_a.items() if (rb := index_b.get(link(ra))) is not None]
    matched.sort(key=lambda t: t[0] if order is None else order(t[0]))
    fin = [(_finished(ra), _finished(rb)) for _, ra, rb in matched]
    counts = {"matched": len(matched), "finished_a": sum(fa for fa, _ in fin), "finished_b": sum(fb for _, fb in fin),
              "finished_both": sum(fa and fb for fa, fb in fin)}
    chosen = [m for m, (fa, fb) in zip(matched, fin, strict=True) if fa and fb] if both_finished else matched
    keys = tuple(k for k, _, _ in chosen)
    raised = np.array([bool(ra.get("error") or rb.get("error")) for _, ra, rb in chosen], dtype=bool)
    a = np.array([_value(ra, metric) for _, ra, _ in chosen], dtype=float)
    b = np.array([_value(rb, metric) for _, _, rb in chosen], dtype=float)
    a[raised] = b[raised] = math.nan  # pairwise deletion: a pair with a run that raised has no values
    if unit == "run":
        return Pairs(keys, a, b, **counts)
    groups: dict[int | str, list[int]] = {}
    for i, (_, ra, _) in enumerate(chosen):
        groups.setdefault(operator_id(ra["operator"]), []).append(i)
    ops = sorted(groups, key=operator_sort_key)
    mean_a, mean_b = [], []
    for op in ops:
        both = [i for i in groups[op] if math.isfinite(a[i]) and math.isfinite(b[i])]
        mean_a.append(float(np.mean(a[both])) if both else math.nan)
        mean_b.append(float(np.mean(b[both])) if both else math.nan)
    return Pairs(tuple(ops), np.array(mean_a, dtype=float), np.array(mean_b, dtype=float), **counts)


def count_signs(a: Sequence[float] | np.ndarray, b: Sequence[float] | np.ndarray,
                tie: float = 0.0) -> tuple[int, int, int]:
    """Pairs where ``b`` is below, level with or above ``a``: ``(b - a <= -tie, |b - a| < tie, b - a >= tie)``.

    With ``tie = 0`` only an equal pair is level. A pair with a NaN counts in none of the three.

    Args:
        a: Baseline values.
        b: Compared values, same pairing.
        tie: Half-width of the band counted level, in the metric's units (>= 0).

    Returns:
        ``(lower, level, higher)``.

    Raises:
        ValueError: ``tie`` negative or NaN, or ``a`` and ``b`` differ in shape.
    """
    if not tie >= 0.0:
        raise ValueError(f"tie must be >= 0, got {tie}")
    xa, xb = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if xa.shape != xb.shape:
        raise ValueError(f"paired samples differ in shape: {xa.shape=} but {xb.shape=}")
    d = xb - xa
    level = (np.abs(d) < tie) | (d == 0.0)
    return int(np.sum((d < 0.0) & ~level)), int(np.sum(level)), int(np.sum((d > 0.0) & ~level))


def with_holm(tests: Sequence[Mapping[str, Any]], p: str = "p", out: str = "p_holm") -> list[dict[str, Any]]:
    """A table of tests with Holm's adjusted p (:func:`holm` over the whole table) added under ``out``.

    Args:
        tests: One dict per test, its p-value under ``p`` (NaN: no test; it stays NaN and does not count).
        p: The p-value's key.
        out: The adjusted p-value's key.

    Returns:
        New dicts, in the same order.
    """
    return [{**t, out: ph} for t, ph in zip(tests, holm([t[p] for t in tests]), strict=True)]


#: Resamples of every bootstrap interval (percentile method, 95 %).
BOOTSTRAP_RESAMPLES: int = 2000


def stable_seed(*parts: Any) -> int:
    """A deterministic 32-bit seed from text parts (CRC-32 of ``"|".join(parts)``); same parts, same seed."""
    return zlib.crc32("|".join(str(p) for p in parts).encode())


def bootstrap_median_ci(
    diff: Sequence[float] | np.ndarray, seed: int, resamples: int = BOOTSTRAP_RESAMPLES, level: float = 0.95
) -> tuple[float, float]:
    """Percentile bootstrap interval of the median paired difference.

    Resamples the pairs with replacement ``resamples`` times (``numpy.random.default_rng(seed)``),
    takes each resample's median and returns the ``(1 - level) / 2`` and ``(1 + level) / 2``
    quantiles. With 2-3 pairs the interval is little more than the range of the differences.

    Args:
        diff: Paired differences (non-finite entries dropped).
        seed: RNG seed (same seed, same interval).
        resamples: Bootstrap resamples (>= 1).
        level: Coverage in (0, 1).

    Returns:
        ``(low, high)`` in the units of ``diff``; ``(nan, nan)`` without differences.

    Raises:
        ValueError: ``resamples < 1`` or ``level`` outside (0, 1).
    """
    d = np.asarray(diff, dtype=float)
    return cluster_bootstrap_median_ci([[v] for v in d[np.isfinite(d)]], seed, resamples, level)


def cluster_bootstrap_median_ci(
    groups: Sequence[Sequence[float]], seed: int, resamples: int = BOOTSTRAP_RESAMPLES, level: float = 0.95
) -> tuple[float, float]:
    """Percentile bootstrap interval of the median over clustered values, resampling whole clusters.

    Used for an operator's differences over replications: they share the operator, so the
    operators (not the operator x replicate pairs) are resampled, with replacement, and the
    median of all values of the drawn operators is taken.

    Args:
        groups: One sequence of values per cluster (non-finite entries dropped; empty clusters ignored).
        seed: RNG seed.
        resamples: Bootstrap resamples (>= 1).
        level: Coverage in (0, 1).

    Returns:
        ``(low, high)``; ``(nan, nan)`` without values.

    Raises:
        ValueError: ``resamples < 1`` or ``level`` outside (0, 1).
    """
    if int(resamples) < 1:
        raise ValueError(f"resamples must be >= 1, got {resamples}")
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must be in (0, 1), got {level}")
    clean = [g[np.isfinite(g)] for g in (np.asarray(x, dtype=float) for x in groups)]
    clean = [g for g in clean if g.size]
    if not clean:
        return (math.nan, math.nan)
    width = max(g.size for g in clean)
    table = np.full((len(clean), width), math.nan)
    for i, g in enumerate(clean):
        table[i, : g.size] = g
    rng = np.random.default_rng(int(seed))
    draws = table[rng.integers(0, len(clean), size=(int(resamples), len(clean)))].reshape(int(resamples), -1)
    if width == 1:
        medians = np.median(draws, axis=1)
    else:
        medians = np.nanmedian(draws, axis=1)
    lo, hi = np.quantile(medians, [(1.0 - level) / 2.0, (1.0 + level) / 2.0])
    return (float(lo), float(hi))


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


def _runs_of(
    rows: Iterable[Mapping[str, Any]], study: str, scenario: str | None, condition: str, controller: str
) -> list[Mapping[str, Any]]:
    return [r for r in rows if r["study"] == study and r["condition"] == condition and r["controller"] == controller
            and (scenario is None or r["scenario"] == scenario)]


def _controller_of(condition_is_manual: bool, controller: str) -> str:
    return "manual" if condition_is_manual else controller


#: Which runs enter a hypothesis test (``pairs`` field): every paired run, a timed-out run
#: counted at the scenario's time limit ...
PAIRS_ALL: str = "all"
#: ... or only the pairs whose two runs both finished within the time limit.
PAIRS_FINISHED: str = "finished_both"

#: Pair selections tested per study, the first one primary (it counts for the agreement with the
#: paper). The dynamic study's timed-out runs would otherwise enter the time test at 120 s.
PAIRS_BY_STUDY: dict[str, tuple[str, ...]] = {
    "validation": (PAIRS_ALL,),
    "dynamic": (PAIRS_FINISHED, PAIRS_ALL),
}


def hypothesis_pairs(
    rows: Sequence[Mapping[str, Any]], h: PaperHypothesis, controller: str, pairs: str = PAIRS_ALL
) -> tuple[list[int | str], np.ndarray, np.ndarray, dict[str, int]]:
    """The paired values of one hypothesis for one controller (rows of a single replicate).

    Args:
        rows: Runs of one replicate.
        h: The hypothesis.
        controller: BSC controller (the manual baseline runs with ``manual``).
        pairs: :data:`PAIRS_ALL` or :data:`PAIRS_FINISHED`.

    Returns:
        ``(operators, a, b, counts)``: the operators run in both conditions (after the
        selection), baseline and condition values (NaN on both sides where a run raised), and counts
        ``{"operators_both", "finished_baseline", "finished_condition", "finished_both"}`` over
        the operators run in both conditions before the selection.

    Raises:
        ValueError: Unknown ``pairs``.
    """
    if pairs not in (PAIRS_ALL, PAIRS_FINISHED):
        raise ValueError(f"unknown pairs selection {pairs!r}; choose {PAIRS_ALL!r} or {PAIRS_FINISHED!r}")
    ctrl_a = _controller_of(h.baseline == "manual", controller)
    p = pair_runs(_runs_of(rows, h.study, h.scenario, h.baseline, ctrl_a),
                  _runs_of(rows, h.study, h.scenario, h.condition, controller),
                  key=lambda r: operator_id(r["operator"]), metric=h.metric, order=operator_sort_key,
                  both_finished=pairs == PAIRS_FINISHED)
    counts = {
        "operators_both": p.matched,
        "finished_baseline": p.finished_a,
        "finished_condition": p.finished_b,
        "finished_both": p.finished_both,
    }
    ops, a, b = list(p.keys), p.a, p.b
    return ops, a, b, counts


def hypothesis_label(h: PaperHypothesis, controller: str, pairs: str) -> str:
    """Stable text naming one test (seeds its bootstrap)."""
    return f"{h.study}|{h.hypothesis}|{h.scenario}|{h.baseline}|{h.condition}|{h.metric}|{controller}|{pairs}"


def paper_hypotheses(
    rows: Sequence[Mapping[str, Any]],
    controllers: Sequence[str],
    pairs_by_study: Mapping[str, Sequence[str]] | None = None,
    replicate: int = 0,
) -> list[dict[str, Any]]:
    """The paper's tests on simulated data (one replicate), for each controller, beside the paper's p-values.

    Only hypotheses whose study appears in ``rows`` are evaluated. ``rows`` must hold one
    replicate (an operator has one run per condition and controller).

    Args:
        rows: Runs of one replicate.
        controllers: BSC controllers.
        pairs_by_study: Pair selections per study; default :data:`PAIRS_BY_STUDY`.
        replicate: Replicate index (seeds the bootstrap intervals; recorded).

    Returns:
        One dict per (hypothesis, controller, pairs) with the :class:`PaperHypothesis` fields, the
        controller, ``pairs``, ``replicate``, ``paper_rejected``, the :class:`PairedResult` fields,
        ``rejected``, ``can_reject`` (enough non-zero pairs for p < 5 % to be possible, see
        :func:`can_reject`), ``median_diff_ci95`` (percentile bootstrap interval of the median
        paired difference, :data:`BOOTSTRAP_RESAMPLES` resamples of the pairs, seeded by the
        test's label), ``success_rate_baseline`` / ``success_rate_condition`` (over the
        operators run in both), the :func:`hypothesis_pairs` counts, and ``agrees`` (same
        decision as the paper; None without pairs or when the test cannot reject at all).
    """
    table = PAIRS_BY_STUDY if pairs_by_study is None else pairs_by_study
    studies = {r["study"] for r in rows}
    out: list[dict[str, Any]] = []
    for h in PAPER_HYPOTHESES:
        if h.study not in studies:
            continue
        for ctrl in controllers:
            for pairs in table.get(h.study, (PAIRS_ALL,)):
                _, a, b, counts = hypothesis_pairs(rows, h, ctrl, pairs)
                res = paired_test(a, b)
                ok = np.isfinite(a) & np.isfinite(b)
                ci = bootstrap_median_ci(b[ok] - a[ok], stable_seed(hypothesis_label(h, ctrl, pairs), replicate))
                n_both = counts["operators_both"]
                paper_rejected = h.paper_p < ALPHA_LEVEL
                out.append(
                    {
                        **asdict(h),
                        "controller": ctrl,
                        "pairs": pairs,
                        "replicate": int(replicate),
                        "paper_rejected": paper_rejected,
                        **res.to_dict(),
                        "can_reject": can_reject(res.n_nonzero),
                        "median_diff_ci95": list(ci),
                        "success_rate_baseline": counts["finished_baseline"] / n_both if n_both else math.nan,
                        "success_rate_condition": counts["finished_condition"] / n_both if n_both else math.nan,
                        **counts,
                        "agrees": (res.rejected == paper_rejected)
                        if np.isfinite(res.p_value) and can_reject(res.n_nonzero)
                        else None,
                    }
                )
    return out


#: ``scope`` of the pooled controller comparison (one pair per operator).
POOLED_SCOPE: str = "pooled"


def controller_comparisons(
    rows: Sequence[Mapping[str, Any]],
    study: str,
    baseline: str = "qp",
    others: Sequence[str] = ("linear", "linear-angular"),
    metrics: Sequence[str] = COMPARISON_METRICS,
    replicate: int = 0,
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
    ``rows`` must hold one replicate; ``replicate`` only seeds the bootstrap intervals
    (``median_diff_ci95``: percentile bootstrap of the median difference, pairs resampled).

    Returns:
        One dict per (other, metric, scope), pooled first and then the conditions in plan
        order: ``study``, ``baseline``, ``other``, ``metric``, ``scope``, ``unit`` (what a pair
        is), ``n_conditions`` and the :class:`PairedResult` fields. Empty if ``baseline`` was
        not run.
    """
    from .design import VALIDATION_CONDITIONS

    runs: dict[str, list[Mapping[str, Any]]] = {}
    for r in rows:
        if r["study"] == study and r["controller"] != "manual":
            runs.setdefault(r["controller"], []).append(r)
    out: list[dict[str, Any]] = []
    if baseline not in runs:
        return out
    known = [c.name for c in VALIDATION_CONDITIONS]

    def key(r: Mapping[str, Any]) -> tuple[int | str, str, int]:
        return (operator_id(r["operator"]), str(r["condition"]), int(r["seed"]))

    def order(k: tuple[int | str, str, int]) -> tuple[Any, ...]:
        return (operator_sort_key(k[0]), *k[1:])

    for other in others:
        if other not in runs:
            continue
        for metric in metrics:
            by_run = pair_runs(runs[baseline], runs[other], key, metric, order=order)
            pooled = pair_runs(runs[baseline], runs[other], key, metric, order=order, unit="operator")
            present = {k[1] for k in by_run.keys}
            conditions = [c for c in known if c in present] + sorted(present - set(known))
            head = {"study": study, "baseline": baseline, "other": other, "metric": metric}
            label = f"{study}|{baseline}|{other}|{metric}"
            out.append(
                {
                    **head,
                    "scope": POOLED_SCOPE,
                    "unit": "operator (mean over conditions)",
                    "n_conditions": len(conditions),
                    **pooled.test().to_dict(),
                    "median_diff_ci95": list(
                        bootstrap_median_ci(pooled.b - pooled.a, stable_seed(label, POOLED_SCOPE, replicate))
                    ),
                }
            )
            for cond in conditions:
                sel = by_run.where([k[1] == cond for k in by_run.keys])
                ci = bootstrap_median_ci(sel.b - sel.a, stable_seed(label, cond, replicate))
                out.append(
                    {
                        **head,
                        "scope": cond,
                        "unit": "operator",
                        "n_conditions": 1,
                        **sel.test().to_dict(),
                        "median_diff_ci95": list(ci),
                    }
                )
    return out


@dataclass(frozen=True)
class Statistic:
    """One number of a group summary (:func:`summarise`): ``reduce`` of the group's ``metric`` values.

    Attributes:
        key: Its name in the summary, e.g. ``"time_s_median"``.
        metric: The runs' column, e.g. ``"time_s"`` (a run without it counts as NaN).
        reduce: Values -> the number (a Python float or int).
        finished_only: Over the runs that reached the goal only.
        finite: Over the finite values only (False: every run's value, NaN included, e.g. a rate over all runs).
        always: Reduce an empty array too (a count); else a group without a value gets the summary's ``missing``.
    """

    key: str
    metric: str
    reduce: Callable[[np.ndarray], Any]
    finished_only: bool = False
    finite: bool = True
    always: bool = False


def _median(v: np.ndarray) -> float:
    return float(np.median(v))


def _mean(v: np.ndarray) -> float:
    return float(np.mean(v))


def _quantile(q: float) -> Callable[[np.ndarray], float]:
    def reduce(v: np.ndarray) -> float:
        return float(np.quantile(v, q))
    return reduce


def _column(rows: Sequence[Mapping[str, Any]], metric: str) -> np.ndarray:
    return np.array([float(v) if (v := r.get(metric)) is not None else math.nan for r in rows], dtype=float)


def summarise(rows: Sequence[Mapping[str, Any]], statistics: Sequence[Statistic], *,
              missing: float | None = math.nan) -> dict[str, Any]:
    """The one group summary: ``n``, ``errors`` (runs that raised), ``success_rate``, then each statistic.

    Args:
        rows: The group's runs (``runs.csv`` rows).
        statistics: What to compute, in the order of the result's keys.
        missing: The value of a statistic (and of ``success_rate``) without any value to reduce.
    """
    n = len(rows)
    finished = [r for r in rows if r["success"]]
    out: dict[str, Any] = {"n": n, "errors": sum(1 for r in rows if r["error"]),
                           "success_rate": len(finished) / n if n else missing}
    for s in statistics:
        v = _column(finished if s.finished_only else rows, s.metric)
        if s.finite:
            v = v[np.isfinite(v)]
        out[s.key] = s.reduce(v) if v.size or s.always else missing
    return out


#: :func:`describe`'s statistics (the study reports' ``summary.json``).
DESCRIBE_STATISTICS: tuple[Statistic, ...] = (
    *(Statistic(f"{m}_{q}", m, _quantile(f)) for m in ("time_s", "distance_m")
      for q, f in (("median", 0.5), ("q1", 0.25), ("q3", 0.75))),
    *(Statistic(f"{m}_mean", m, _mean) for m in ("collisions", "robot_at_fault_collisions", "fallback_count")),
    *(Statistic(f"{m}_median", m, _quantile(0.5)) for m in ("min_clearance_m", "mean_alpha")),
)

#: The safety distance the close-rate statistics count against [m] (the obstacle barrier's default,
#: ``World.close_distance_m``).
CLOSE_M = 0.05

#: A sweep report's statistics of a group (its ``pooled`` and ``cells`` tables, ``bsc_qp.study.sweep_report``).
SWEEP_STATISTICS: tuple[Statistic, ...] = (
    Statistic("collisions_mean", "collisions", _mean),
    Statistic("robot_at_fault_collisions_mean", "robot_at_fault_collisions", _mean),
    Statistic("robot_at_fault_runs", "robot_at_fault_collisions", lambda v: int(np.sum(v > 0)), always=True),
    Statistic("person_approaching_collisions_mean", "person_approaching_collisions", _mean),
    *(Statistic(f"{who}_approaching_close_rate", f"{who}_approaching_min_clearance_m",
                lambda v: float(np.mean(v < CLOSE_M))) for who in ("robot", "person")),
    Statistic("time_s_median", "time_s", _median),
    Statistic("time_s_finished_median", "time_s", _median, finished_only=True),
    Statistic("stalled_s_median", "stalled_s", _median),
    Statistic("stalled_s_max", "stalled_s", lambda v: float(np.max(v))),
    Statistic("no_stall_rate", "stalled_s", lambda v: int(np.sum(v == 0.0)) / v.size, finite=False),
    *(Statistic(f"{m}_median", m, _median) for m in ("operator_deviation", "distance_m", "min_clearance_m")),
)


def describe(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Per (study, scenario, condition, controller): counts, success rate, medians and IQRs.

    Returns:
        One dict per group, in first-appearance order: ``study``, ``scenario``, ``condition``,
        ``controller`` and :func:`summarise` with :data:`DESCRIBE_STATISTICS`: ``n``, ``errors`` (runs
        that raised), ``success_rate``, ``time_s_median``/``_q1``/``_q3``, ``distance_m_median``/``_q1``/
        ``_q3``, ``collisions_mean``, ``robot_at_fault_collisions_mean``, ``fallback_count_mean``,
        ``min_clearance_m_median``, ``mean_alpha_median`` (NaN without a value).
    """
    groups: dict[tuple, list[Mapping[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["study"], r["scenario"], r["condition"], r["controller"]), []).append(r)
    return [{"study": study, "scenario": scenario, "condition": condition, "controller": controller,
             **summarise(rs, DESCRIBE_STATISTICS)}
            for (study, scenario, condition, controller), rs in groups.items()]
