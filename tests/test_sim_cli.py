"""The bsc-qp command line and the plots it writes."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np

from bsc_qp.cli import build_parser, main
from bsc_qp.sim.metrics import METRIC_NAMES
from bsc_qp.sim.plotting import plot_episode, plot_overlay
from bsc_qp.sim.runner import Disturbance, EpisodeRecord, run_episode


def test_run_writes_json_with_the_metric_names(tmp_path, capsys):
    out = tmp_path / "run.json"
    png = tmp_path / "run.png"
    code = main(["run", "--scenario", "doorway", "--controller", "autonomy", "--delay", "0.5", "--drift", "0.1",
                 "--seed", "0", "--out", str(out), "--plot", str(png)])
    assert code == 0
    text = capsys.readouterr().out
    for name in METRIC_NAMES:
        assert name in text
    data = json.loads(out.read_text())
    assert tuple(data["metrics"]) == METRIC_NAMES
    assert data["disturbance"]["delay_s"] == 0.5 and data["disturbance"]["drift_rad_per_s"] == 0.1
    assert data["disturbance"]["drift_model"] == "gyro-bias"  # the default model
    assert png.stat().st_size > 10_000
    assert EpisodeRecord.from_dict(data).metrics["success"] is data["metrics"]["success"]


def test_parser_lists_the_subcommands():
    parser = build_parser()
    help_text = parser.format_help()
    assert "run" in help_text and "demo" in help_text


def test_python_dash_m_works():
    res = subprocess.run([sys.executable, "-m", "bsc_qp", "--help"], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0 and "run" in res.stdout


def test_plots_are_written(tmp_path):
    recs = [run_episode("construction", c, seed=0, disturbance=Disturbance(delay_s=0.0)) for c in ("autonomy",)]
    rec = recs[0]
    rec.collision_events.append({"t": 1.0, "x": 5.0, "y": 5.0, "impulse": 1.0, "robot_at_fault": True,
                                 "other": "static", "approach_speed_m_s": 0.3})
    p = plot_episode(rec, tmp_path / "ep.png")
    assert p.stat().st_size > 10_000
    q = plot_overlay([rec, rec], tmp_path / "ov.png", labels=["a", "b"])
    assert q.stat().st_size > 10_000
    assert np.all(np.isfinite(rec.series["x"]))


def test_demo_writes_a_table_and_pngs(tmp_path, capsys, monkeypatch):
    import dataclasses

    import bsc_qp.sim.runner as runner
    from bsc_qp.sim.scenarios import load_scenario

    real = runner.run_episode
    short = dataclasses.replace(load_scenario("doorway"), time_limit_s=2.0)  # keep the test fast

    def fast(scenario, controller, **kw):
        return real(short, controller, **kw)

    monkeypatch.setattr(runner, "run_episode", fast)
    assert main(["demo", "--out", str(tmp_path)]) == 0
    text = capsys.readouterr().out
    for ctrl in ("qp", "linear", "manual"):
        assert f"\n{ctrl} " in text
        assert (tmp_path / f"doorway_{ctrl}.png").is_file()
    assert (tmp_path / "doorway_overlay.png").is_file()


def test_user_errors_print_one_line_and_exit_2(tmp_path, capsys):
    import pytest

    with pytest.raises(SystemExit) as exc:
        main(["run", "--seed", "-5"])
    assert exc.value.code == 2
    assert "--seed must be >= 0" in capsys.readouterr().err
    assert main(["run", "--physics-hz", "0"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "physics_hz" in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
    assert main(["run", "--control-hz", "0"]) == 2
    assert "control_hz" in capsys.readouterr().err
    assert main(["run", "--scenario", str(tmp_path / "missing.json")]) == 2
    assert capsys.readouterr().err.startswith("error: ")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    assert main(["run", "--scenario", str(bad)]) == 2
    assert main(["run", "--delay", "-1"]) == 2
    assert "delay_s" in capsys.readouterr().err


def test_study_stubs_explain_a_missing_study_package(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "bsc_qp.study", None)  # import of bsc_qp.study now raises ImportError
    monkeypatch.setitem(sys.modules, "bsc_qp.study.cli", None)
    parser = build_parser()
    assert "study" in parser.format_help() and "report" in parser.format_help()
    assert main(["study", "--anything"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: study needs the 'sim' extra") and len(err.strip().splitlines()) == 1
    assert main(["report"]) == 2
