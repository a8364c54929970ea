"""Build ``summary.json``, ``report.md`` and the figures of a study folder from its files.

:func:`bsc_qp.study.rebuild.write_report` (``bsc-qp report DIR``) reads only ``DIR/runs.csv``,
``operators.json`` and the path files under ``DIR/runs/`` and calls :func:`write_study_report`, so it
rebuilds exactly what the study wrote.
Nothing time-dependent goes into ``summary.json`` or ``report.md`` (per-run wall
times stay in the CSV), so a rebuild gives the same text.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from .design import BSC_CONTROLLERS, DYNAMIC_DRIFT_RAD_PER_S
from .plots import box_plot, trajectory_overlay
from .replication import (
    HOLM_FAMILY,
    controller_replication,
    operator_spread,
    replicate_tests,
    replicates_of,
    replication_records,
    success_table,
)
from .replication_plot import rejection_heatmap
from .stats import ALPHA_LEVEL, BOOTSTRAP_RESAMPLES, PAIRS_BY_STUDY, POOLED_SCOPE, describe, min_pairs_to_reject
from .store import (
    CONDITION_ORDER,
    CONTROLLER_ORDER,
    SOURCES,
    STUDY_ORDER,
    operator_sort_key,
    order_rank,
    write_bytes_atomic,
    write_json_atomic,
)
from .tables import (
    controller_section,
    fmt,
    hypotheses_section,
    replication_section,
    small_n_warning,
    spread_section,
    success_section,
    table,
)

__all__ = ["NotAStudyFolder", "PAPER_STUDIES", "build_summary", "recorded_labels", "regenerate_commands",
           "render_markdown", "sorted_rows", "study_figures", "write_study_report"]


NOTES: dict[str, str] = {
    "pairing": (
        "A run's seed derives from (study, study seed, operator, condition, replicate), not from the controller: "
        "the BSC controllers are compared on identical operators, noise and scenario randomisation. "
        "Manual runs once per operator and replicate and is shared by every controller's comparisons."
    ),
    "replications": (
        "With --replicates R the study is run R times with the same simulated operators and new run seeds and "
        "session orders (replicate 0 is the unreplicated study). Every test is done inside one replicate (pairs "
        "are operators); the replication table gives how often each test rejects over the replicates."
    ),
    "order": (
        "Each operator's condition order is a seeded random permutation per replicate, recorded in the 'order' "
        "column. The simulated operators learn over the session and tire (bsc_qp.sim.population), so the order "
        "matters; every replicate is a fresh session."
    ),
    "failed_runs": (
        "Runs that end without reaching the goal (success = False: timed out) are kept with the simulator's "
        "metrics: time_s is when the episode ended (the time limit), distance_m the distance driven until then. "
        "Such a time is a censored value, not a performance: the dynamic study's time test is run on the pairs "
        "that finished in both conditions, with the all-runs version (timed-out runs at the limit) beside it, "
        "both labelled; the validation tests use all runs, as the paper's protocol did (their 'finished' column "
        "shows how many timed out); the spread table uses finished runs only. Runs whose episode raised an "
        "exception have empty metrics and the error text; they are left out of every pair (pairwise deletion) "
        "and counted."
    ),
    "tests": (
        f"Two-sided Wilcoxon signed-rank tests (scipy.stats.wilcoxon, zero_method='wilcox'), level {ALPHA_LEVEL}; "
        "differences are condition - baseline (or other controller - qp). All-zero differences give p = 1 "
        "('no difference'). With n non-zero pairs the smallest exact two-sided p is 2/2^n, so a test with "
        f"n < {min_pairs_to_reject()} cannot reject at 5 % and is not counted as agreeing or disagreeing with the "
        "paper. Effect sizes: the median paired difference (metric units) with a 95 % percentile bootstrap "
        f"interval ({BOOTSTRAP_RESAMPLES} resamples, seeded per test), and the matched-pairs rank-biserial "
        "correlation (Kerby 2014)."
    ),
    "multiple_testing": (
        "Holm's step-down correction (Holm 1979) within each replicate of each study; the family is "
        f"{HOLM_FAMILY}. Raw and Holm p-values are both shown; decisions compared with the paper use raw p, as "
        "the paper did (it applied no correction)."
    ),
    "controller_tests": (
        "Controller comparisons pair operators, as the paper's design does: per condition, one pair per operator "
        "(the two controllers' runs with the same seed); pooled, one pair per operator whose values are the "
        "operator's means over the BSC conditions. An operator's runs are not independent, so operator x "
        "condition units are never pooled into one test (that would overstate significance)."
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
    return sorted(set(values), key=lambda v: order_rank(v, preferred))


def sorted_rows(rows: Sequence[Mapping[str, Any]]) -> list[Mapping[str, Any]]:
    """Rows in a canonical order (independent of completion order in a parallel run)."""
    return sorted(
        rows,
        key=lambda r: (
            order_rank(r["study"], STUDY_ORDER),
            r["scenario"],
            order_rank(r["condition"], CONDITION_ORDER),
            order_rank(r["controller"], CONTROLLER_ORDER),
            order_rank(r.get("source", "sim"), SOURCES),
            operator_sort_key(r["operator"]),
            int(r["seed"]),
        ),
    )


def _compact(test: Mapping[str, Any], kind: str) -> dict[str, Any]:
    """The fields of one test kept for every replicate in ``replicate_tests``."""
    keys = (
        ("hypothesis", "scenario", "baseline", "condition", "controller", "pairs")
        if kind == "hypothesis"
        else ("baseline", "other", "scope")
    )
    common = ("metric", "n", "n_nonzero", "median_diff", "p_value", "p_holm", "rejected", "rejected_holm")
    return {"kind": kind, **{k: test[k] for k in (*keys, *common)}}


def _agreement(hyps: Sequence[Mapping[str, Any]], ctrls: Sequence[str], pairs: str) -> dict[str, dict[str, int]]:
    """Per controller: decisions agreeing with the paper among the tests that could reject at all."""
    out = {}
    for c in ctrls:
        hs = [h for h in hyps if h["controller"] == c and h["pairs"] == pairs and h["p_value"] is not None]
        hs = [h for h in hs if math.isfinite(h["p_value"])]
        able = [h for h in hs if h["can_reject"]]
        out[c] = {
            "agree": sum(1 for h in able if h["agrees"]),
            "tested": len(able),
            "cannot_reject": len(hs) - len(able),
        }
    return out


def build_summary(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """All numbers of the report as a JSON-able dict (NaN as None).

    Returns:
        ``{"n_runs", "notes", "studies": {study: {...}}, "replication": [...]}``. Each study has
        ``operators``, ``scenarios``, ``conditions``, ``controllers``, ``n_runs``, ``replicates``,
        ``errors`` (list of ``{replicate, operator, condition, controller, seed, error}``),
        ``describe``, ``success`` and ``spread`` (see :mod:`bsc_qp.study.replication`), the tests
        of the first replicate (``paper_hypotheses``, ``controller_comparisons``, with Holm
        p-values ``p_holm``), ``paper_agreement`` (per controller over the primary pair
        selection: ``agree`` of ``tested`` decisions among tests that can reject at 5 %,
        ``cannot_reject`` too few pairs), ``holm_family``, ``replicate_tests`` (per replicate its
        family size and its paper tests and pooled controller comparisons, compact; the
        per-condition comparisons are counted in the family but not kept there), ``replication``
        (its records) and ``controller_replication``. The top-level ``replication`` joins every study's records
        (:func:`bsc_qp.study.replication.replication_records`). Rows are taken in a canonical
        order, so the summary does not depend on the CSV's (completion) order; per-run wall times
        are not included.
    """
    rows = sorted_rows(rows)
    studies = _ordered_unique([r["study"] for r in rows], STUDY_ORDER)
    out: dict[str, Any] = {"n_runs": len(rows), "notes": NOTES, "studies": {}, "replication": []}
    for study in studies:
        rs = [r for r in rows if r["study"] == study]
        ctrls = _controllers(rs)
        per_rep = [replicate_tests(rs, study, ctrls, rep) for rep in replicates_of(rs)]
        first = per_rep[0]
        records = replication_records(rs, study, ctrls, per_rep)
        out["replication"] += records
        out["studies"][study] = {
            "n_runs": len(rs),
            "operators": len({r["operator"] for r in rs}),
            "replicates": len(per_rep),
            "scenarios": _ordered_unique([r["scenario"] for r in rs], []),
            "conditions": _ordered_unique([r["condition"] for r in rs], CONDITION_ORDER),
            "controllers": ctrls,
            "drift_models": sorted({str(r["drift_model"]) for r in rs}),
            "errors": [
                {k: r[k] for k in ("replicate", "operator", "condition", "controller", "seed", "error")}
                for r in rs
                if r["error"]
            ],
            "describe": describe(rs),
            "success": success_table(rs),
            "spread": operator_spread(rs),
            "min_pairs_to_reject": min_pairs_to_reject(),
            "holm_family": HOLM_FAMILY,
            "paper_hypotheses": first["paper_hypotheses"],
            "paper_agreement": _agreement(first["paper_hypotheses"], ctrls, PAIRS_BY_STUDY.get(study, ("all",))[0]),
            "controller_comparisons": first["controller_comparisons"],
            "replicate_tests": [
                {
                    "replicate": rep["replicate"],
                    "family_size": rep["family_size"],
                    "tests": [_compact(t, "hypothesis") for t in rep["paper_hypotheses"]]
                    + [_compact(t, "comparison") for t in rep["controller_comparisons"] if t["scope"] == POOLED_SCOPE],
                }
                for rep in per_rep
            ],
            "replication": records,
            "controller_replication": controller_replication(per_rep),
        }
    return _clean(out)


def render_markdown(summary: Mapping[str, Any], figures: Mapping[str, Sequence[str | Mapping[str, str]]], *,
                    title: str = "# bsc_qp simulated user studies", who: str = "simulated operators",
                    heading: str = "##", commands: Mapping[str, str] | None = None,
                    labels: Mapping[str, str] | None = None) -> str:
    """Render the report text from a summary (see :func:`build_summary`).

    Args:
        summary: The summary dict.
        figures: Per study, its figures: a PNG file name, or ``{"file": name, "note": text}``
            (note optional), or ``{"note": text}`` for a figure that was skipped (no link).
        title: The first line (a Markdown heading).
        who: What the study's operators are (``"participants"`` for people in the browser kit).
        heading: Markdown level of the sections (``"###"`` to nest the report in another).
        commands: Per study, the command that regenerates its runs (``operators.json``'s ``command``, see
            :func:`bsc_qp.study.sweep.study_command`); given first.
        labels: Controller labels of the rows that the command spells otherwise (``operators.json``'s
            ``labels``: results made before the recipes call today's ``adaptive`` ``qp:adaptive``).
    """
    lines = [title, ""]
    for study, command in (commands or {}).items():
        lines += [f"Regenerate the {study} runs (the same seeds give the same rows but the wall times, and the per-run "
                  f"path files under `runs/`, which are not kept in git; bit for bit where numpy and the CPU features "
                  f"match the recording machine's, see `tests/golden`): `{command}`", ""]
    if labels:
        lines += ["Labels: " + "; ".join(f"the rows' `{old}` is the command's `{new}`" for old, new in labels.items())
                  + " (the runs were made before the recipes of `bsc_qp.recipes` renamed it; same episodes).", ""]
    lines += [f"{summary['n_runs']} runs. Source of truth: `runs.csv`; per-run paths under `runs/`.", ""]
    lines += [f"{heading} Method notes", ""]
    lines += [f"- **{k}**: {v}" for k, v in summary["notes"].items()]
    for study, s in summary["studies"].items():
        lines += ["", f"{heading} Study: {study}", ""]
        lines += [
            f"{s['operators']} {who}, scenarios {', '.join(s['scenarios'])}, conditions "
            f"{', '.join(s['conditions'])}, BSC controllers {', '.join(s['controllers']) or '-'}, odometry drift "
            f"model {', '.join(s['drift_models'])}; "
            f"{s['n_runs']} runs, {len(s['errors'])} raised an error"
            + (f"; {s['replicates']} replicates (same operators, new run seeds)." if s["replicates"] > 1 else "."),
            *small_n_warning(s),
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
                fmt(d["success_rate"], ".0%"),
                f"{fmt(d['time_s_median'], '.1f')} [{fmt(d['time_s_q1'], '.1f')}, {fmt(d['time_s_q3'], '.1f')}]",
                f"{fmt(d['distance_m_median'])} [{fmt(d['distance_m_q1'])}, {fmt(d['distance_m_q3'])}]",
                fmt(d["collisions_mean"]),
                fmt(d["robot_at_fault_collisions_mean"]),
                fmt(d["min_clearance_m_median"], ".3f"),
                fmt(d["mean_alpha_median"]),
                str(d["errors"]),
            ]
            for d in s["describe"]
        ]
        lines += table(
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
        lines += success_section(s)
        lines += spread_section(s)
        lines += hypotheses_section(s)
        lines += replication_section(s)
        if s["controller_comparisons"]:
            lines += controller_section(s["controller_comparisons"], s["replicates"])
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


#: The studies ``bsc-qp report`` understands (:mod:`bsc_qp.study.design`).
PAPER_STUDIES: tuple[str, ...] = ("validation", "dynamic")


class NotAStudyFolder(ValueError):
    """``write_report`` was pointed at a folder that holds no study of its own (a sweep, a benchmark grid)."""


def write_study_report(out: Path, rows: Sequence[Mapping[str, Any]], figures: bool = True,
                       say: Callable[[str], None] = lambda _m: None) -> dict[str, Any]:
    """Write ``summary.json``, ``report.md`` and the figures of a folder of simulated study runs.

    :func:`bsc_qp.study.rebuild.write_report` checks the folder and calls this (or, for people's runs,
    :func:`bsc_qp.study.human_report.write_human_report`).

    Args:
        out: The study folder.
        rows: Its ``runs.csv`` rows, sorted (:func:`sorted_rows`).
        figures: Also draw the figures.
        say: Called with a short line at each stage.

    Returns:
        The summary dict.
    """
    say(f"report: {len(rows)} runs read; statistics ...")
    summary = build_summary(rows)
    figs = study_figures(rows, summary, out, figures, say)
    say("report: writing summary.json and report.md")
    write_json_atomic(out / "summary.json", summary)
    text = render_markdown(summary, figs, commands=regenerate_commands(out, summary["studies"]),
                           labels=recorded_labels(out, summary["studies"]))
    write_bytes_atomic(out / "report.md", text.encode())
    return summary


def regenerate_commands(out: Path, studies: Sequence[str]) -> dict[str, str]:
    """Per study of the folder, the command recorded in ``operators.json`` that regenerates its runs.

    Studies without one (run by tests with fake episodes, or before commands were recorded) are left out.
    """
    path = out / "operators.json"
    if not path.is_file():
        return {}
    recorded = json.loads(path.read_text())
    return {st: recorded[st]["command"] for st in studies if isinstance(recorded.get(st), dict)
            and recorded[st].get("command")}


def recorded_labels(out: Path, studies: Sequence[str]) -> dict[str, str]:
    """Row label -> the command's spec, for labels that changed since the runs were made (``operators.json``)."""
    path = out / "operators.json"
    if not path.is_file():
        return {}
    recorded = json.loads(path.read_text())
    found: dict[str, str] = {}
    for st in studies:
        if isinstance(recorded.get(st), dict):
            found.update(recorded[st].get("labels", {}))
    return found


def study_figures(rows: Sequence[Mapping[str, Any]], summary: Mapping[str, Any], out: Path, figures: bool,
                  say: Callable[[str], None], prefix: str = "") -> dict[str, list[dict[str, str]]]:
    """Draw (or, without ``figures``, look for) each study's box plots, path overlays and replication figure.

    Returns:
        Per study, its figure entries for :func:`render_markdown`; file names start with ``prefix``.
    """
    figs: dict[str, list[dict[str, str]]] = {}
    for study, s in summary["studies"].items():
        entries: list[dict[str, str]] = []
        for metric in ("distance_m", "time_s"):
            if study == "dynamic" and metric == "distance_m":
                continue  # the paper recorded time only in the dynamic study
            name = f"{prefix}{study}_{metric.split('_')[0]}_box.png"
            if figures:
                say(f"report: figure {name}")
                ok = box_plot(rows, study, metric, out / name, s["controllers"], s["conditions"])
            else:
                ok = (out / name).is_file()
            entries.append(_figure_entry(name, ok, figures, f"no finite {metric} values: box plot skipped"))
        for scenario in s["scenarios"]:
            name = f"{prefix}{study}_{scenario}_paths.png"
            missing = _missing_paths(rows, out, study, scenario)
            if missing is not None and missing[0] == missing[1] and (out / name).is_file():
                # no path file at all (a folder from git): keep the figure that was drawn from them
                entries.append({"file": name, "note": "drawn from the per-run path files, which are not kept in git; "
                                "the command at the top rebuilds them, then `bsc-qp report` redraws this figure"})
                continue
            if figures:
                say(f"report: figure {name}")
                ok = trajectory_overlay(rows, out, study, scenario, out / name, s["controllers"], s["conditions"])
            else:
                ok = (out / name).is_file()
            entry = _figure_entry(name, ok, figures, f"{scenario}: no path files found: trajectory overlay skipped")
            if ok:
                missing = _missing_paths(rows, out, study, scenario)
                if missing:
                    entry["note"] = f"{missing[0]} of {missing[1]} runs have no path file and are not drawn"
            entries.append(entry)
        if s["replicates"] >= 2:
            name = f"{prefix}{study}_replication.png"
            ok = rejection_heatmap(s["replication"], out / name) if figures else (out / name).is_file()
            entries.append(_figure_entry(name, ok, figures, "no replication records: rejection-rate figure skipped"))
        figs[study] = entries
    return figs
