"""Build ``summary.json``, ``report.md`` and the figures of a study folder from its files.

:func:`write_report` reads only ``DIR/runs.csv`` and the path files under
``DIR/runs/``, so ``bsc-qp report DIR`` rebuilds exactly what the study wrote.
Nothing time-dependent goes into ``summary.json`` or ``report.md`` (per-run wall
times stay in the CSV), so a rebuild gives the same text.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from .design import BSC_CONTROLLERS, DYNAMIC_DRIFT_RAD_PER_S, VALIDATION_CONDITIONS
from .plots import box_plot, trajectory_overlay
from .stats import ALPHA_LEVEL, POOLED_SCOPE, controller_comparisons, describe, paper_hypotheses
from .store import read_rows, write_bytes_atomic, write_json_atomic

__all__ = ["build_summary", "render_markdown", "write_report"]

_CONDITION_ORDER = [c.name for c in VALIDATION_CONDITIONS]
_STUDY_ORDER = ["validation", "dynamic"]

NOTES: dict[str, str] = {
    "pairing": (
        "A run's seed derives from (study, study seed, operator, condition), not from the controller: "
        "the BSC controllers are compared on identical operators, noise and scenario randomisation. "
        "Manual runs once per operator and is shared by every controller's comparisons."
    ),
    "order": (
        "Each operator's condition order is a seeded random permutation, recorded in the 'order' column. "
        "The simulated operator has no learning or fatigue, so order does not affect results; "
        "it is recorded as a design fact of the paper's protocol only."
    ),
    "failed_runs": (
        "Runs that end without reaching the goal (success = False) are kept with the simulator's metrics: "
        "time_s is when the episode ended (the time limit for a timeout), distance_m the distance driven until "
        "then. Runs whose episode raised an exception have empty metrics and the error text; they are left "
        "out of every pair (pairwise deletion) and counted as errors."
    ),
    "tests": (
        f"Two-sided Wilcoxon signed-rank tests (scipy.stats.wilcoxon, zero_method='wilcox'), level {ALPHA_LEVEL}; "
        "differences are condition - baseline (or other controller - qp). All-zero differences give p = 1 "
        "('no difference'). Effect size: matched-pairs rank-biserial correlation (Kerby 2014)."
    ),
    "controller_tests": (
        "Controller comparisons pair operators, as the paper's design does: per condition, one pair per operator "
        "(the two controllers' runs with the same seed); pooled, one pair per operator whose values are the "
        "operator's means over the BSC conditions. An operator's runs are not independent, so operator x "
        "condition units are never pooled into one test (that would overstate significance). No correction "
        "for multiple comparisons is applied."
    ),
    "dynamic": (
        "Dynamic study: input and visual delay drawn per message from 0.5-1.5 s (paper Sec. V), odometry "
        f"drift {DYNAMIC_DRIFT_RAD_PER_S} rad/s (paper: defective IMU, rate not measured); every run has its own "
        "seed, so randomised obstacles and people are placed anew per run."
    ),
}


def _clean(obj: Any) -> Any:
    """Replace NaN/inf by None recursively (strict JSON)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_clean(v) for v in obj]
    return obj


def _controllers(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    present = [r["controller"] for r in rows if r["controller"] != "manual"]
    return [c for c in BSC_CONTROLLERS if c in present] + sorted({c for c in present if c not in BSC_CONTROLLERS})


def _ordered_unique(values: Sequence[str], preferred: Sequence[str]) -> list[str]:
    seen = list(dict.fromkeys(values))
    return [v for v in preferred if v in seen] + sorted(v for v in seen if v not in preferred)


def _sorted_rows(rows: Sequence[Mapping[str, Any]]) -> list[Mapping[str, Any]]:
    """Rows in a canonical order (independent of completion order in a parallel run)."""
    cond_rank = {c: i for i, c in enumerate(_CONDITION_ORDER)}
    ctrl_rank = {c: i for i, c in enumerate(("manual", *BSC_CONTROLLERS))}
    study_rank = {s: i for i, s in enumerate(_STUDY_ORDER)}
    return sorted(
        rows,
        key=lambda r: (
            study_rank.get(r["study"], 99),
            r["study"],
            r["scenario"],
            cond_rank.get(r["condition"], 99),
            r["condition"],
            ctrl_rank.get(r["controller"], 99),
            r["controller"],
            int(r["operator"]),
            int(r["seed"]),
        ),
    )


def build_summary(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """All numbers of the report as a JSON-able dict (NaN as None).

    Returns:
        ``{"n_runs", "notes", "studies": {study: {...}}}``; each study has ``operators``,
        ``scenarios``, ``conditions``, ``controllers``, ``n_runs``, ``errors`` (list of
        ``{operator, condition, controller, seed, error}``), ``describe``,
        ``paper_hypotheses``, ``paper_agreement`` (per controller: decisions agreeing with the
        paper / decisions tested) and ``controller_comparisons`` (per condition, and pooled over
        per-operator means; ``scope`` tells which, see :func:`bsc_qp.study.stats.controller_comparisons`).
        Rows are taken in a canonical order, so the summary does not depend on the CSV's
        (completion) order; per-run wall times are not included.
    """
    rows = _sorted_rows(rows)
    studies = _ordered_unique([r["study"] for r in rows], _STUDY_ORDER)
    out: dict[str, Any] = {"n_runs": len(rows), "notes": NOTES, "studies": {}}
    for study in studies:
        rs = [r for r in rows if r["study"] == study]
        ctrls = _controllers(rs)
        hyps = paper_hypotheses(rs, ctrls)
        agreement = {
            c: {
                "agree": sum(1 for h in hyps if h["controller"] == c and h["agrees"]),
                "tested": sum(1 for h in hyps if h["controller"] == c and h["agrees"] is not None),
            }
            for c in ctrls
        }
        out["studies"][study] = {
            "n_runs": len(rs),
            "operators": len({int(r["operator"]) for r in rs}),
            "scenarios": _ordered_unique([r["scenario"] for r in rs], []),
            "conditions": _ordered_unique([r["condition"] for r in rs], _CONDITION_ORDER),
            "controllers": ctrls,
            "errors": [
                {k: r[k] for k in ("operator", "condition", "controller", "seed", "error")} for r in rs if r["error"]
            ],
            "describe": describe(rs),
            "paper_hypotheses": hyps,
            "paper_agreement": agreement,
            "controller_comparisons": controller_comparisons(rs, study, others=[c for c in ctrls if c != "qp"]),
        }
    return _clean(out)


def _f(value: Any, fmt: str = ".2f") -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return format(value, fmt) if math.isfinite(value) else "-"
    return str(value)


def _p(value: Any) -> str:
    if value is None:
        return "-"
    return f"{value:.3g}"


def _table(header: Sequence[str], body: Sequence[Sequence[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(row) + " |" for row in body]
    return lines


def render_markdown(summary: Mapping[str, Any], figures: Mapping[str, Sequence[str | Mapping[str, str]]]) -> str:
    """Render the report text from a summary (see :func:`build_summary`).

    Args:
        summary: The summary dict.
        figures: Per study, its figures: a PNG file name, or ``{"file": name, "note": text}``
            (note optional), or ``{"note": text}`` for a figure that was skipped (no link).
    """
    lines = ["# bsc_qp simulated user studies", ""]
    lines += [f"{summary['n_runs']} runs. Source of truth: `runs.csv`; paths under `runs/`.", ""]
    lines += ["## Method notes", ""]
    lines += [f"- **{k}**: {v}" for k, v in summary["notes"].items()]
    for study, s in summary["studies"].items():
        lines += ["", f"## Study: {study}", ""]
        lines += [
            f"{s['operators']} simulated operators, scenarios {', '.join(s['scenarios'])}, conditions "
            f"{', '.join(s['conditions'])}, BSC controllers {', '.join(s['controllers']) or '-'}; "
            f"{s['n_runs']} runs, {len(s['errors'])} raised an error.",
            "",
            "### Runs per condition",
            "",
        ]
        body = [
            [
                d["scenario"],
                d["condition"],
                d["controller"],
                str(d["n"]),
                _f(d["success_rate"], ".0%"),
                f"{_f(d['time_s_median'], '.1f')} [{_f(d['time_s_q1'], '.1f')}, {_f(d['time_s_q3'], '.1f')}]",
                f"{_f(d['distance_m_median'])} [{_f(d['distance_m_q1'])}, {_f(d['distance_m_q3'])}]",
                _f(d["collisions_mean"]),
                _f(d["robot_at_fault_collisions_mean"]),
                _f(d["min_clearance_m_median"], ".3f"),
                _f(d["mean_alpha_median"]),
                str(d["errors"]),
            ]
            for d in s["describe"]
        ]
        lines += _table(
            [
                "scenario",
                "condition",
                "controller",
                "n",
                "success",
                "time [s] median [IQR]",
                "distance [m] median [IQR]",
                "collisions (mean)",
                "robot-at-fault (mean)",
                "min clearance [m] (median)",
                "alpha (median)",
                "errors",
            ],
            body,
        )
        if s["paper_hypotheses"]:
            lines += ["", "### The paper's hypotheses (Wilcoxon signed-rank, paired per operator, 5 %)", ""]
            body = [
                [
                    h["hypothesis"],
                    h["controller"],
                    (h["scenario"] + ": " if h["scenario"] else "") + f"{h['baseline']} vs {h['condition']}",
                    h["metric"],
                    f"{h['n']} ({h['n_nonzero']})",
                    f"{_f(h['success_rate_baseline'], '.0%')} / {_f(h['success_rate_condition'], '.0%')}",
                    _f(h["median_diff"]),
                    _p(h["p_value"]) + (f" ({h['note']})" if h["note"] else ""),
                    "rejected" if h["rejected"] else "not rejected",
                    _p(h["paper_p"]),
                    "rejected" if h["paper_rejected"] else "not rejected",
                    _f(h["agrees"]),
                    _f(h["rank_biserial"]),
                ]
                for h in s["paper_hypotheses"]
            ]
            lines += [
                "Same decision as the paper: "
                + "; ".join(f"{c} {a['agree']} of {a['tested']}" for c, a in s["paper_agreement"].items())
                + ".",
                "",
            ]
            lines += _table(
                [
                    "hypothesis",
                    "controller",
                    "comparison",
                    "metric",
                    "pairs (non-zero)",
                    "success (base / cond)",
                    "median diff",
                    "p (sim)",
                    "H0 (sim)",
                    "p (paper)",
                    "H0 (paper)",
                    "agrees",
                    "rank-biserial",
                ],
                body,
            )
        if s["controller_comparisons"]:
            lines += _controller_tables(s["controller_comparisons"])
        if s["errors"]:
            lines += ["", "### Runs that raised", ""]
            lines += [
                f"- operator {e['operator']}, {e['condition']}, {e['controller']}, seed {e['seed']}: `{e['error']}`"
                for e in s["errors"]
            ]
        figs = figures.get(study) or []
        if figs:
            lines += ["", "### Figures", ""]
            for fig in figs:
                if isinstance(fig, str):
                    lines.append(f"![{fig}]({fig})")
                elif fig.get("file"):
                    lines.append(f"![{fig['file']}]({fig['file']})")
                    if fig.get("note"):
                        lines.append(f"({fig['note']})")
                else:
                    lines.append(f"- {fig['note']}")
                lines.append("")
            lines.pop()
    return "\n".join(lines) + "\n"


def _controller_tables(comparisons: Sequence[Mapping[str, Any]]) -> list[str]:
    """Pooled (one pair per operator) table, then per-condition p-values and effect sizes."""
    pooled = [c for c in comparisons if c["scope"] == POOLED_SCOPE]
    per_cond = [c for c in comparisons if c["scope"] != POOLED_SCOPE]
    lines = [
        "",
        "### Controller comparisons (diff = other - qp)",
        "",
        "Pooled test: one pair per operator, each side the operator's mean over the BSC conditions "
        "(pairs are operators, not operator x condition units).",
        "",
    ]
    body = [
        [
            c["other"],
            c["metric"],
            f"{c['n']} ({c['n_nonzero']})",
            _f(c["median_a"], ".3g"),
            _f(c["median_b"], ".3g"),
            _f(c["median_diff"], ".3g"),
            _p(c["p_value"]) + (f" ({c['note']})" if c["note"] else ""),
            "yes" if c["rejected"] else "no",
            _f(c["rank_biserial"]),
        ]
        for c in pooled
    ]
    lines += _table(
        [
            "other",
            "metric",
            "operators (non-zero)",
            "median qp (operator means)",
            "median other",
            "median diff",
            "p",
            "p < 0.05",
            "rank-biserial",
        ],
        body,
    )
    if per_cond:
        conds = list(dict.fromkeys(c["scope"] for c in per_cond))
        cell = {(c["other"], c["metric"], c["scope"]): c for c in per_cond}
        lines += [
            "",
            "Per condition, paired per operator: p / rank-biserial / pairs (non-zero differences).",
            "",
        ]
        body = []
        for other, metric in dict.fromkeys((c["other"], c["metric"]) for c in per_cond):
            row = [other, metric]
            for cond in conds:
                c = cell.get((other, metric, cond))
                row.append("-" if c is None else f"{_p(c['p_value'])} / {_f(c['rank_biserial'])} / {c['n_nonzero']}")
            body.append(row)
        lines += _table(["other", "metric", *conds], body)
    return lines


def _figure_entry(name: str, ok: bool, drawn: bool, skipped_note: str) -> dict[str, str]:
    if ok:
        return {"file": name}
    if drawn:
        return {"note": skipped_note}
    return {"note": f"{name} not found (figures not drawn, --no-figures): skipped"}


def _missing_paths(rows: Sequence[Mapping[str, Any]], out: Path, study: str, scenario: str) -> tuple[int, int] | None:
    """(runs without a readable path file, runs) of a scenario; None when all have one."""
    rs = [r for r in rows if r["study"] == study and r["scenario"] == scenario]
    missing = sum(1 for r in rs if not r["path_file"] or not (out / r["path_file"]).is_file())
    return (missing, len(rs)) if missing else None


def write_report(out_dir: str | os.PathLike[str], figures: bool = True) -> dict[str, Any]:
    """Rebuild ``summary.json``, ``report.md`` and (optionally) the PNG figures of a study folder.

    Args:
        out_dir: Folder holding ``runs.csv`` (and ``runs/``).
        figures: Also draw the figures.

    Returns:
        The summary dict.

    Raises:
        FileNotFoundError: The folder or its ``runs.csv`` is missing.
        bsc_qp.study.store.CsvHeaderError: ``runs.csv`` has another header (a ``ValueError``).
    """
    out = Path(out_dir)
    csv_path = out / "runs.csv"
    if not out.is_dir():
        raise FileNotFoundError(f"{out}: no such folder")
    if not csv_path.is_file():
        raise FileNotFoundError(f"{csv_path} not found: not a study folder")
    rows = _sorted_rows(read_rows(csv_path))
    summary = build_summary(rows)
    figs: dict[str, list[dict[str, str]]] = {}
    for study, s in summary["studies"].items():
        entries: list[dict[str, str]] = []
        for metric in ("distance_m", "time_s"):
            if study == "dynamic" and metric == "distance_m":
                continue  # the paper recorded time only in the dynamic study
            name = f"{study}_{metric.split('_')[0]}_box.png"
            if figures:
                ok = box_plot(rows, study, metric, out / name, s["controllers"], s["conditions"])
            else:
                ok = (out / name).is_file()
            entries.append(_figure_entry(name, ok, figures, f"no finite {metric} values: box plot skipped"))
        for scenario in s["scenarios"]:
            name = f"{study}_{scenario}_paths.png"
            if figures:
                ok = trajectory_overlay(rows, out, study, scenario, out / name, s["controllers"], s["conditions"])
            else:
                ok = (out / name).is_file()
            entry = _figure_entry(name, ok, figures, f"{scenario}: no path files found: trajectory overlay skipped")
            if ok:
                missing = _missing_paths(rows, out, study, scenario)
                if missing:
                    entry["note"] = f"{missing[0]} of {missing[1]} runs have no path file and are not drawn"
            entries.append(entry)
        figs[study] = entries
    write_json_atomic(out / "summary.json", summary)
    write_bytes_atomic(out / "report.md", render_markdown(summary, figs).encode())
    return summary
