"""Study runner with a fake episode function: files, resume, truncated CSV, rebuild, errors."""

from __future__ import annotations

import json

import pytest
import test_study_fakes as fakes

from bsc_qp.cli import main as study_cli
from bsc_qp.study.rebuild import write_report
from bsc_qp.study.runner import execute_runs
from bsc_qp.study.store import COLUMNS, append_row, load_path, read_rows
from bsc_qp.study.sweep import plan_study, run_study

KW = {"controllers": ("qp",), "n_operators": 2, "seed": 3, "operators_fn": fakes.fake_operators}
N_RUNS = 2 * (1 + 7)


def test_reduced_study_writes_every_file(tmp_path):
    counts = run_study("validation", tmp_path, episode_fn=fakes.Counting(), **KW)
    assert counts == {"planned": N_RUNS, "skipped": 0, "done": N_RUNS, "errors": 0}
    rows = read_rows(tmp_path / "runs.csv")
    assert len(rows) == N_RUNS
    for name in (
        "summary.json",
        "report.md",
        "operators.json",
        "validation_distance_box.png",
        "validation_time_box.png",
        "validation_doorway_paths.png",
    ):
        assert (tmp_path / name).is_file(), name
    assert not (tmp_path / "validation_replication.png").exists()  # one replicate: no rejection-rate figure
    p = load_path(tmp_path / rows[0]["path_file"])
    assert p is not None and p["x"].shape == (20,)
    summary = json.loads((tmp_path / "summary.json").read_text())
    hyps = summary["studies"]["validation"]["paper_hypotheses"]
    assert len(hyps) == 12 and all(h["n"] == 2 for h in hyps)
    assert "H1 delay: time" in (tmp_path / "report.md").read_text()
    assert {r["order"] for r in rows if r["operator"] == 0} == set(range(1, 9))


def test_resume_after_interrupt_recomputes_nothing(tmp_path):
    k = 5
    with pytest.raises(KeyboardInterrupt):
        run_study("validation", tmp_path, episode_fn=fakes.Interrupt(k), **KW)
    assert len(read_rows(tmp_path / "runs.csv")) == k
    counting = fakes.Counting()
    counts = run_study("validation", tmp_path, episode_fn=counting, **KW)
    assert counting.calls == N_RUNS - k
    assert counts["skipped"] == k and counts["done"] == N_RUNS - k
    # A complete rerun does nothing.
    again = fakes.Counting()
    run_study("validation", tmp_path, episode_fn=again, **KW)
    assert again.calls == 0
    # Same numbers as an uninterrupted study (runs are deterministic; order of rows may differ).
    ref = tmp_path / "ref"
    run_study("validation", ref, episode_fn=fakes.Counting(), **KW)
    strip = lambda rows: sorted((r["condition"], r["operator"], r["time_s"], r["distance_m"]) for r in rows)  # noqa: E731
    assert strip(read_rows(tmp_path / "runs.csv")) == strip(read_rows(ref / "runs.csv"))
    assert (tmp_path / "summary.json").read_text() == (ref / "summary.json").read_text()


def test_truncated_last_line_is_ignored_and_repaired(tmp_path):
    specs = plan_study("validation", ("qp",), 2, 3, fakes.fake_operators)
    execute_runs(specs[:4], tmp_path, episode_fn=fakes.fake_episode)
    csv_path = tmp_path / "runs.csv"
    data = csv_path.read_bytes()
    csv_path.write_bytes(data[:-15])  # crash in the middle of the 4th row
    rows = read_rows(csv_path)
    assert len(rows) == 3
    counting = fakes.Counting()
    execute_runs(specs, tmp_path, episode_fn=counting)
    assert counting.calls == len(specs) - 3
    rows = read_rows(csv_path)
    assert len(rows) == len(specs)
    lines = csv_path.read_text().splitlines()
    assert len(lines) == len(specs) + 1 and all(len(line.split(",")) >= len(COLUMNS) for line in lines[1:])


def test_malformed_row_with_newline_is_skipped(tmp_path):
    csv_path = tmp_path / "runs.csv"
    specs = plan_study("validation", ("qp",), 1, 0, fakes.fake_operators)
    execute_runs(specs[:2], tmp_path, episode_fn=fakes.fake_episode)
    with open(csv_path, "a") as fh:
        fh.write("validation,0,doorway\n")  # too few fields
    assert len(read_rows(csv_path)) == 2
    append_row(
        csv_path,
        {c: "" for c in COLUMNS} | {"study": "x", "operator": 1, "seed": 2, "condition": "c", "controller": "qp"},
    )
    assert len(read_rows(csv_path)) == 3


def test_report_rebuilt_from_files_matches(tmp_path):
    run_study("validation", tmp_path, episode_fn=fakes.Counting(), **KW)
    report = (tmp_path / "report.md").read_text()
    summary = (tmp_path / "summary.json").read_text()
    for name in ("report.md", "summary.json", "validation_time_box.png"):
        (tmp_path / name).unlink()
    assert study_cli(["report", str(tmp_path)]) == 0
    assert (tmp_path / "report.md").read_text() == report
    assert (tmp_path / "summary.json").read_text() == summary
    assert (tmp_path / "validation_time_box.png").is_file()
    assert study_cli(["report", str(tmp_path / "nothing")]) == 2


def test_exception_in_one_run_is_recorded_and_study_continues(tmp_path):
    specs = plan_study("validation", ("qp",), 2, 3, fakes.fake_operators)
    bad = specs[3].seed
    counting = fakes.Counting(bad_seed=bad)
    counts = execute_runs(specs, tmp_path, episode_fn=counting)
    assert counts["done"] == len(specs) and counts["errors"] == 1
    rows = read_rows(tmp_path / "runs.csv")
    failed = [r for r in rows if r["error"]]
    assert len(failed) == 1 and failed[0]["success"] is False
    assert failed[0]["error"].startswith("RuntimeError: boom second line, with, commas")
    summary = write_report(tmp_path)
    assert len(summary["studies"]["validation"]["errors"]) == 1
    # Error runs are skipped on resume unless retry_errors is set; a retried run replaces its row.
    again = fakes.Counting()
    execute_runs(specs, tmp_path, episode_fn=again)
    assert again.calls == 0
    execute_runs(specs, tmp_path, episode_fn=again, retry_errors=True)
    assert again.calls == 1
    rows = read_rows(tmp_path / "runs.csv")
    assert len(rows) == len(specs) and not any(r["error"] for r in rows)


def test_parallel_jobs_match_serial(tmp_path):
    kw = dict(KW, n_operators=1)
    run_study("validation", tmp_path / "serial", episode_fn=fakes.fake_episode, **kw)
    run_study("validation", tmp_path / "par", episode_fn=fakes.fake_episode, jobs=2, **kw)
    assert (tmp_path / "serial/summary.json").read_text() == (tmp_path / "par/summary.json").read_text()


def test_dynamic_study_with_fake(tmp_path):
    run_study(
        "dynamic",
        tmp_path,
        episode_fn=fakes.fake_episode,
        controllers=("qp", "linear"),
        n_operators=4,
        seed=1,
        operators_fn=fakes.fake_operators,
    )
    summary = json.loads((tmp_path / "summary.json").read_text())
    hyps = summary["studies"]["dynamic"]["paper_hypotheses"]
    # The time test on pairs that finished in both conditions first, the all-runs version beside it.
    assert [(h["scenario"], h["controller"], h["pairs"]) for h in hyps] == [
        (scen, ctrl, pairs)
        for scen in ("construction", "lab")
        for ctrl in ("qp", "linear")
        for pairs in ("finished_both", "all")
    ]
    assert all(h["n"] == 2 for h in hyps if h["pairs"] == "all")
    assert all(h["n"] == h["finished_both"] <= 2 for h in hyps if h["pairs"] == "finished_both")
    assert (tmp_path / "dynamic_time_box.png").is_file() and (tmp_path / "dynamic_lab_paths.png").is_file()


def test_interrupt_in_parallel_workers_keeps_csv_valid(tmp_path):
    specs = plan_study("validation", ("qp",), 2, 3, fakes.fake_operators)
    with pytest.raises(KeyboardInterrupt):
        execute_runs(specs, tmp_path, episode_fn=fakes.InterruptInProcess(2), jobs=2)
    done = len(read_rows(tmp_path / "runs.csv"))
    assert 0 < done < len(specs)
    counting = fakes.Counting()
    execute_runs(specs, tmp_path, episode_fn=counting)
    assert counting.calls == len(specs) - done
    assert len(read_rows(tmp_path / "runs.csv")) == len(specs)


def test_cli_through_top_level_parser(tmp_path, capsys):
    cli = pytest.importorskip("bsc_qp.cli")
    run_study("validation", tmp_path, episode_fn=fakes.fake_episode, **dict(KW, n_operators=1))
    (tmp_path / "report.md").unlink()
    assert cli.main(["report", str(tmp_path), "--no-figures"]) == 0
    assert (tmp_path / "report.md").is_file()
    assert cli.main(["study", "validation", "--controllers", "qp,lqr", "--out", str(tmp_path / "x")]) == 2
    assert "linear-angular" in capsys.readouterr().err


def test_rerun_with_another_seed_into_same_folder_is_refused(tmp_path):
    run_study("validation", tmp_path, episode_fn=fakes.fake_episode, **dict(KW, n_operators=1))
    with pytest.raises(ValueError, match="another study seed"):
        run_study("validation", tmp_path, episode_fn=fakes.fake_episode, **dict(KW, n_operators=1, seed=4))
    # More operators and another controller with the same seed extend the folder.
    counting = fakes.Counting()
    counts = run_study("validation", tmp_path, episode_fn=counting, **dict(KW, controllers=("qp", "linear")))
    assert counts["skipped"] == 8 and counting.calls == 2 * 15 - 8


def test_cli_controllers_take_recipe_specs(tmp_path, capsys, monkeypatch):
    cli = pytest.importorskip("bsc_qp.cli")
    import bsc_qp.study.sweep as runner_mod

    seen = {}

    def fake_run_study(study, out, **kw):
        seen.update(kw)
        return {"planned": 0, "skipped": 0, "done": 0, "errors": 0}

    monkeypatch.setattr(runner_mod, "run_study", fake_run_study)
    cli.main(["study", "validation", "--controllers", "qp:adaptive,operator-cbf,linear+estimator,adaptive",
              "--out", str(tmp_path / "a"), "--no-progress"])
    assert tuple(seen["controllers"]) == ("qp:adaptive", "operator-cbf", "linear+estimator", "adaptive")
    assert cli.main(["study", "validation", "--controllers", "qp:magic", "--out", str(tmp_path / "b")]) == 2
    assert "magic" in capsys.readouterr().err


def test_report_names_the_command_and_keeps_path_figures_without_runs(tmp_path):
    """A folder from git has no runs/: the report gives the command that rebuilds them first and keeps the figure."""
    import shutil

    from bsc_qp.study.sweep import study_command

    run_study("validation", tmp_path, episode_fn=fakes.Counting(), **KW)
    ops = json.loads((tmp_path / "operators.json").read_text())
    assert "command" not in ops["validation"]  # fake episodes: no command would rebuild them
    ops["validation"]["command"] = study_command("validation", tmp_path, ["qp"], 2, 3, 1, None)
    (tmp_path / "operators.json").write_text(json.dumps(ops))
    shutil.rmtree(tmp_path / "runs")
    write_report(tmp_path)
    lines = (tmp_path / "report.md").read_text().splitlines()
    assert lines[2].startswith("Regenerate the validation runs (the same seeds give the same rows")
    assert lines[2].endswith(
        f"`bsc-qp study validation --controllers qp --operators 2 --seed 3 --replicates 1 --out {tmp_path.as_posix()}`")
    i = lines.index("![validation_doorway_paths.png](validation_doorway_paths.png)")
    assert "not kept in git" in lines[i + 1]
    (tmp_path / "validation_doorway_paths.png").unlink()  # gone too: said, not linked
    write_report(tmp_path)
    assert "doorway: no path files found: trajectory overlay skipped" in (tmp_path / "report.md").read_text()


def test_report_refuses_a_folder_that_holds_no_study(tmp_path, capsys):
    """A sweep folder, or runs of another study (a benchmark grid): one line that points to the sweep command."""
    execute_runs(plan_study("validation", ["qp"], 1, 3, fakes.fake_operators)[:2], tmp_path,
                 episode_fn=fakes.fake_episode)
    rows = read_rows(tmp_path / "runs.csv")
    assert {r["study"] for r in rows} == {"validation"}
    (tmp_path / "sweep.json").write_text(json.dumps({"name": "grid"}))
    assert study_cli(["report", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert "holds the sweep 'grid' (sweep.json), not a study" in err and "--report-only" in err
    assert len(err.splitlines()) == 1 and not (tmp_path / "report.md").exists()
    (tmp_path / "sweep.json").unlink()
    text = (tmp_path / "runs.csv").read_text().replace("\nvalidation,", "\nbench_control,")
    (tmp_path / "runs.csv").write_text(text)
    assert study_cli(["report", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert "holds runs of 'bench_control', not of the paper's studies (validation, dynamic)" in err
    assert not (tmp_path / "report.md").exists()
