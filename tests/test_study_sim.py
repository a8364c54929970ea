"""End to end with the real simulator on a reduced study (skipped while the simulator is missing)."""

from __future__ import annotations

import json

import pytest

pytest.importorskip("bsc_qp.sim.runner")

from bsc_qp.study.rebuild import write_report  # noqa: E402
from bsc_qp.study.runner import execute_runs  # noqa: E402
from bsc_qp.study.store import read_rows  # noqa: E402
from bsc_qp.study.sweep import plan_study  # noqa: E402

KEEP = {"manual", "bsc", "delay_2.0", "drift_0.5"}


def test_reduced_validation_study_with_real_simulator(tmp_path):
    specs = [s for s in plan_study("validation", ("qp",), n_operators=2, seed=0) if s.condition.name in KEEP]
    counts = execute_runs(specs, tmp_path, jobs=2)
    assert counts["done"] == len(specs) == 8
    rows = read_rows(tmp_path / "runs.csv")
    assert len(rows) == 8
    assert not [r["error"] for r in rows if r["error"]]
    assert all(r["time_s"] > 0 and r["distance_m"] >= 0 for r in rows)
    summary = write_report(tmp_path)
    for name in (
        "report.md",
        "summary.json",
        "validation_time_box.png",
        "validation_distance_box.png",
        "validation_doorway_paths.png",
    ):
        assert (tmp_path / name).is_file(), name
    hyps = summary["studies"]["validation"]["paper_hypotheses"]
    h = next(x for x in hyps if x["condition"] == "delay_2.0" and x["metric"] == "time_s")
    assert h["n"] == 2
    assert len(hyps) == 12  # every hypothesis is listed; those without data have n = 0
    assert sum(x["n"] == 2 for x in hyps) == 4
    # Rebuild from files gives the same summary; a rerun recomputes nothing.
    text = (tmp_path / "summary.json").read_text()
    write_report(tmp_path, figures=False)
    assert json.loads((tmp_path / "summary.json").read_text()) == json.loads(text)
    assert execute_runs(specs, tmp_path)["done"] == 0
