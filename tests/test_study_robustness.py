"""Study runner robustness: a worker that dies, SIGTERM, order-independent outputs, bad folders."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import test_study_fakes as fakes

from bsc_qp.cli import main as study_cli
from bsc_qp.study.runner import execute_runs
from bsc_qp.study.store import COLUMNS, read_rows
from bsc_qp.study.sweep import plan_study, run_study

TESTS_DIR = Path(__file__).resolve().parent


def test_dead_worker_costs_only_its_own_run(tmp_path):
    specs = plan_study("validation", ("qp", "linear"), 2, 3, fakes.fake_operators)
    bad = next(s for s in specs if s.operator == 0 and s.condition.name == "delay_1.0" and s.controller == "qp")
    counts = execute_runs(specs, tmp_path, episode_fn=fakes.ExitForSeed(bad.seed, "qp"), jobs=2)
    assert counts["done"] == len(specs) and counts["errors"] == 1
    rows = read_rows(tmp_path / "runs.csv")
    assert len(rows) == len(specs)
    failed = [r for r in rows if r["error"]]
    assert [(r["operator"], r["condition"], r["controller"]) for r in failed] == [(0, "delay_1.0", "qp")]
    assert "worker process died" in failed[0]["error"] and failed[0]["success"] is False
    # The run paired with it (same seed, other controller) is fine.
    assert any(r["seed"] == bad.seed and r["controller"] == "linear" and not r["error"] for r in rows)
    # Resume: nothing to do; retrying with a healthy episode function replaces the error row.
    again = fakes.Counting()
    assert execute_runs(specs, tmp_path, episode_fn=again)["done"] == 0
    execute_runs(specs, tmp_path, episode_fn=again, retry_errors=True)
    assert again.calls == 1 and not any(r["error"] for r in read_rows(tmp_path / "runs.csv"))


def _descendants(pid: int) -> set[int]:
    """Pids of all descendants of ``pid`` (Linux /proc)."""
    parent: dict[int, int] = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            stat = Path(f"/proc/{entry}/stat").read_text()
        except OSError:
            continue
        parent[int(entry)] = int(stat.rsplit(")", 1)[1].split()[1])
    out: set[int] = set()
    frontier = {pid}
    while frontier:
        frontier = {p for p, pp in parent.items() if pp in frontier} - out
        out |= frontier
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state not in ("Z", "X")  # a zombie is dead (reaped by whoever adopted it)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="uses /proc to find the worker processes")
def test_sigterm_stops_workers_and_keeps_finished_rows(tmp_path):
    out = tmp_path / "study"
    script = (
        "import sys\n"
        f"sys.path.insert(0, {str(TESTS_DIR)!r})\n"
        "import test_study_fakes as fakes\n"
        "from bsc_qp.study.sweep import run_study\n"
        f"run_study('validation', {str(out)!r}, controllers=('qp',), n_operators=4, seed=3, jobs=2, report=False,\n"
        "          operators_fn=fakes.fake_operators, episode_fn=fakes.Slow(0.25))\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 60.0
        while len(read_rows(out / "runs.csv")) < 3:
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "study made no progress"
            time.sleep(0.05)
        children = _descendants(proc.pid)
        assert len(children) >= 2  # forkserver and workers
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=30.0)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 143, err.decode()[-2000:]
    deadline = time.monotonic() + 10.0
    while any(_alive(p) for p in children) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not [p for p in children if _alive(p)], "orphaned worker/forkserver processes"
    csv_text = (out / "runs.csv").read_text()
    assert csv_text.endswith("\n")
    rows = read_rows(out / "runs.csv")
    n_done = len(rows)
    assert 3 <= n_done < 32 and len(csv_text.splitlines()) == n_done + 1
    assert not any(r["error"] for r in rows)
    # Resume in this process finishes exactly the rest.
    counting = fakes.Counting()
    run_study(
        "validation",
        out,
        controllers=("qp",),
        n_operators=4,
        seed=3,
        operators_fn=fakes.fake_operators,
        episode_fn=counting,
        report=False,
    )
    assert counting.calls == 32 - n_done
    assert len(read_rows(out / "runs.csv")) == 32


def test_sigterm_handler_is_restored(tmp_path):
    before = signal.getsignal(signal.SIGTERM)
    execute_runs(plan_study("validation", ("qp",), 1, 0, fakes.fake_operators)[:2], tmp_path,
                 episode_fn=fakes.fake_episode)
    assert signal.getsignal(signal.SIGTERM) is before


def test_outputs_do_not_depend_on_jobs(tmp_path):
    kw = {"controllers": ("qp", "linear"), "n_operators": 3, "seed": 5, "operators_fn": fakes.fake_operators}
    run_study("validation", tmp_path / "j1", episode_fn=fakes.fake_episode, jobs=1, **kw)
    run_study("validation", tmp_path / "j2", episode_fn=fakes.fake_episode, jobs=2, **kw)
    for name in ("summary.json", "report.md"):
        assert (tmp_path / "j1" / name).read_text() == (tmp_path / "j2" / name).read_text(), name
    text = (tmp_path / "j1" / "summary.json").read_text() + (tmp_path / "j1" / "report.md").read_text()
    assert "wall_s" not in text and "wall" not in text
    # read_rows gives plan order whatever the completion order was.
    keys = [(r["operator"], r["condition"], r["controller"]) for r in read_rows(tmp_path / "j2" / "runs.csv")]
    assert keys == [
        (s.operator, s.condition.name, s.controller)
        for s in plan_study("validation", **kw)
    ]


def test_report_on_bad_header_or_missing_folder_is_one_line_error(tmp_path, capsys):
    (tmp_path / "runs.csv").write_text("study,operator,colour\nvalidation,0,red\n")
    assert study_cli(["report", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and len(err.splitlines()) == 1
    assert str(tmp_path / "runs.csv") in err and "colour" in err and "missing columns" in err and "scenario" in err
    assert study_cli(["report", str(tmp_path / "nope")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and len(err.splitlines()) == 1 and "nope" in err
    assert len(COLUMNS) > 3


def _png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()[16:24]  # IHDR width, height (big-endian)
    return int.from_bytes(data[:4], "big"), int.from_bytes(data[4:], "big")


def test_report_from_csv_alone_skips_the_overlay_and_says_so(tmp_path):
    kw = {"controllers": ("qp",), "n_operators": 2, "seed": 3, "operators_fn": fakes.fake_operators}
    run_study("validation", tmp_path, episode_fn=fakes.fake_episode, **kw)
    overlay = tmp_path / "validation_doorway_paths.png"
    width, height = _png_size(overlay)
    assert width <= 1400 and height >= 400  # 8 panels wrapped 4 to a row, not one 2080 x 260 strip
    assert "![validation_doorway_paths.png]" in (tmp_path / "report.md").read_text()
    # Keep runs.csv only.
    for f in (tmp_path / "runs").iterdir():
        f.unlink()
    overlay.unlink()
    assert study_cli(["report", str(tmp_path)]) == 0
    report = (tmp_path / "report.md").read_text()
    assert "doorway: no path files found: trajectory overlay skipped" in report
    assert "validation_doorway_paths.png" not in report and not overlay.exists()
    assert "![validation_time_box.png](validation_time_box.png)" in report  # box plots need the CSV only
    # --no-figures links only figures that exist.
    (tmp_path / "validation_time_box.png").unlink()
    assert study_cli(["report", str(tmp_path), "--no-figures"]) == 0
    report = (tmp_path / "report.md").read_text()
    assert "](validation_time_box.png)" not in report and "](validation_distance_box.png)" in report
