"""The bsc-qp command line and the plots it writes."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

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

    from bsc_qp.sim.scenarios import load_scenario

    real = run_episode
    short = dataclasses.replace(load_scenario("doorway"), time_limit_s=2.0)  # keep the test fast

    def fast(scenario, controller, **kw):
        return real(short, controller, **kw)

    import bsc_qp.cli.sim as sim_cli

    monkeypatch.setattr(sim_cli, "run_episode", fast)
    assert main(["demo", "--out", str(tmp_path), "--no-progress"]) == 0
    text = capsys.readouterr().out
    # the table explains itself: abbreviations and manual's fallbacks (the first second, no command yet)
    assert "alpha_TV = total variation" in text and "op_dev = " in text and "mean_alpha = " in text
    assert "first 1 s (20 ticks at 20 Hz)" in text
    from bsc_qp.sim.demo import DEMO_CONTROLLERS

    specs = [spec for spec, _ in DEMO_CONTROLLERS]
    assert specs[0] == "qp+estimator" and {"qp", "linear", "manual"} <= set(specs)  # the recommended recipe first
    lines = text.splitlines()
    rows = [ln.split()[0] for ln in lines[2:2 + len(specs)]]
    assert rows == specs, text
    # the table lines up: every head fits its column (the row lines are as long as the head line), and the
    # legend explains every abbreviated head
    assert {len(ln) for ln in lines[1:2 + len(specs)]} == {len(lines[1])}, text
    legend = text[text.index("columns:"):]
    for head in lines[1].split()[1:]:
        assert head in legend, head
    readings = lines[lines.index("readings:") + 1:][:len(specs)]
    for spec, role in DEMO_CONTROLLERS:  # one reading per controller, in the table's order, worded from its metrics
        line = next(ln for ln in readings if ln.strip().startswith(f"{spec}: "))
        assert role in line and ("reached the goal" in line or "did not reach the goal within 2 s" in line)
        assert (tmp_path / f"doorway_{spec.replace(':', '_')}.png").is_file()
    assert (tmp_path / "doorway_overlay.png").is_file()


def test_demo_readings_say_what_each_controller_did() -> None:
    from bsc_qp.sim.demo import reading

    base = {"success": True, "time_s": 43.05, "distance_m": 9.44, "robot_at_fault_collisions": 0,
            "stalled_s": 6.05, "commanded_stall_s": 3.6}
    line = reading("qp", "the paper's law", base)
    assert line == ("qp: the paper's law; reached the goal in 43.0 s (9.4 m), no contact it drove into, stood still "
                    "for 6.0 s (3.6 s of it while the operator drove on); README: why the paper's law stalls.")
    calm = reading("adaptive", "recommended", {**base, "stalled_s": 0.0, "robot_at_fault_collisions": 2})
    assert "never stood still" in calm and "2 contact(s) it drove into" in calm and "README" not in calm
    lost = reading("manual", "alone", {**base, "success": False, "time_s": 90.0, "commanded_stall_s": 0.0})
    assert "did not reach the goal within 90 s" in lost and "README" not in lost and "drove on" not in lost


def test_user_errors_print_one_line_and_exit_2(tmp_path, capsys):
    import pytest

    with pytest.raises(SystemExit) as exc:
        main(["run", "--seed", "-5"])
    assert exc.value.code == 2
    assert "argument --seed: must be an integer >= 0, got '-5'" in capsys.readouterr().err
    for option in ("--physics-hz", "--control-hz"):
        with pytest.raises(SystemExit) as exc:
            main(["run", option, "0"])
        err = capsys.readouterr().err
        assert exc.value.code == 2 and f"argument {option}: must be > 0 [Hz], got '0'" in err
        assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert main(["run", "--physics-hz", "30"]) == 2  # not a multiple of the control rate: the episode says so
    assert "physics_hz" in capsys.readouterr().err
    assert main(["run", "--scenario", str(tmp_path / "missing.json")]) == 2
    assert capsys.readouterr().err.startswith("error: ")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    assert main(["run", "--scenario", str(bad)]) == 2
    with pytest.raises(SystemExit):  # the option the user typed is named, not the internal delay_s
        main(["run", "--delay", "-1"])
    assert "argument --delay: must be >= 0 [s], got '-1'" in capsys.readouterr().err


def test_study_stubs_explain_a_missing_study_package(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "bsc_qp.study", None)  # import of bsc_qp.study now raises ImportError
    monkeypatch.setitem(sys.modules, "bsc_qp.cli.study", None)
    parser = build_parser()
    assert "study" in parser.format_help() and "report" in parser.format_help()
    assert main(["study", "--anything"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: bsc-qp study needs the 'sim' extra") and len(err.strip().splitlines()) == 1
    assert main(["report"]) == 2



# --- a user's first hour (issue 10): one line and exit 2 for every bad invocation, no traceback ---------------
def _one_line_exit_2(capsys, argv: list[str]) -> str:
    import pytest

    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err and "usage:" not in err, err
    return err


def test_usage_errors_are_one_line(capsys):
    assert "argument --seed: must be an integer >= 0, got 'abc'" in _one_line_exit_2(capsys, ["run", "--seed",
                                                                                                   "abc"])
    assert "argument --controller: controller='foo' is invalid: a spec is BASE[:ALPHA][+AID...]" in _one_line_exit_2(
        capsys, ["run", "--controller", "foo"])
    assert "invalid choice: 'fly'" in _one_line_exit_2(capsys, ["fly"])
    assert "the following arguments are required: --out" in _one_line_exit_2(capsys, ["replay", "x.json"])
    assert "cannot write a .exe image" in _one_line_exit_2(capsys, ["run", "--plot", "p.exe"])


def test_help_shows_defaults_and_rates_and_version(capsys):
    import pytest

    with pytest.raises(SystemExit):
        main(["run", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "control rate [Hz]" in text and "(default: 20.0)" in text and "physics rate [Hz]" in text
    assert "(default: 100.0)" in text and "(default: doorway)" in text
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0 and capsys.readouterr().out.startswith("bsc-qp ")


def test_sim_exports_sample_operators():
    from bsc_qp.sim import OperatorParams, sample_operators

    assert len(sample_operators(2, 0)) == 2 and isinstance(sample_operators(1, 0)[0], OperatorParams)


def _no_episode(monkeypatch):
    import bsc_qp.cli.sim as sim_cli

    def refuse(*a, **k):
        raise AssertionError("the episode ran before the output path was checked")

    monkeypatch.setattr(sim_cli, "run_episode", refuse)


def test_output_paths_are_checked_before_any_work(tmp_path, capsys, monkeypatch):
    import os

    _no_episode(monkeypatch)
    assert main(["run", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err == f"error: {tmp_path} is a directory; give a file name\n"
    missing = tmp_path / "nonexistent" / "x" / "run.json"
    assert main(["run", "--out", str(missing)]) == 2
    err = capsys.readouterr().err
    assert str(missing) in err and ".tmp" not in err and "does not exist" in err
    assert main(["run", "--plot", str(tmp_path)]) == 2
    if os.path.isdir("/proc"):  # a folder that exists but takes no new files: found before the episode, too
        assert main(["run", "--out", "/proc/run.json"]) == 2
        assert "/proc/run.json: cannot write in folder /proc" in capsys.readouterr().err
    assert main(["plot", str(tmp_path / "r.json"), "--out", str(missing.with_suffix(".png"))]) == 2
    assert main(["replay", str(tmp_path / "r.json"), "--out", str(tmp_path / "no" / "a.gif")]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_atomic_writer_errors_name_the_users_path_and_files_get_umask_modes(tmp_path):
    import os

    import pytest

    from bsc_qp.sim.files import write_text_atomic

    old = os.umask(0o022)
    try:
        write_text_atomic(tmp_path / "run.json", "{}")
    finally:
        os.umask(old)
    assert (tmp_path / "run.json").stat().st_mode & 0o777 == 0o644  # like PNG/CSV outputs, not mkstemp's 0600
    assert [p.name for p in tmp_path.iterdir()] == ["run.json"]  # no temporary file left
    with pytest.raises(FileNotFoundError) as exc:
        write_text_atomic(tmp_path / "missing" / "run.json", "{}")
    assert exc.value.filename == str(tmp_path / "missing" / "run.json")


def test_record_and_plot_modes_and_a_plot_without_suffix(tmp_path):
    import os

    rec = _short_record()
    old = os.umask(0o022)
    try:
        rec.to_json(tmp_path / "run.json")
        out = plot_episode(rec, tmp_path / "p_noext")
    finally:
        os.umask(old)
    assert (tmp_path / "run.json").stat().st_mode & 0o777 == 0o644
    assert out == tmp_path / "p_noext" and out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"  # the path said, as PNG
    assert not (tmp_path / "p_noext.png").exists()


def _short_record(controller: str = "qp"):
    import dataclasses

    from bsc_qp.sim.scenarios import load_scenario

    short = dataclasses.replace(load_scenario("doorway"), time_limit_s=3.0)
    return run_episode(short, controller, seed=0, disturbance=Disturbance(delay_s=0.5))


def test_broken_pipe_is_quiet(capsys, monkeypatch):
    import io

    class Closed(io.StringIO):
        def write(self, s):
            raise BrokenPipeError(32, "Broken pipe")

        def fileno(self):
            raise OSError("no descriptor")

    monkeypatch.setattr(sys, "stdout", Closed())
    assert main(["run", "--scenario", "no_such_scenario_name_x"]) == 2  # errors still go to stderr
    monkeypatch.setattr("bsc_qp.cli.sim.run_episode", lambda *a, **k: _short_record())
    assert main(["run", "--no-progress"]) == 141
    assert "Traceback" not in capsys.readouterr().err


def test_core_only_install_explains_the_missing_extra(tmp_path):
    """Without pymunk (core-only install) --help works and every sim command says which extra to install."""
    study = ["study", "validation", "--operators", "1", "--no-progress", "--out", str(tmp_path / "s")]
    script = (
        "import sys\n"
        "sys.modules['pymunk'] = None  # as if not installed\n"
        "from bsc_qp.cli import main\n"
        f"codes = [main([c]) for c in ('run', 'demo', 'plot', 'replay')] + [main({study!r})]\n"
        "print('CODES', codes)\n"
    )
    res = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert "CODES [2, 2, 2, 2, 2]" in res.stdout
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 5 and all(ln.startswith("error: bsc-qp ") and "pip install -e '.[sim]'" in ln
                                    for ln in lines), res.stderr
    assert "Traceback" not in res.stderr
    helped = subprocess.run([sys.executable, "-c", "import sys; sys.modules['pymunk'] = None\n"
                             "from bsc_qp.cli import main; sys.exit(main(['--help']))"],
                            capture_output=True, text=True, timeout=120)
    assert helped.returncode == 0 and "run" in helped.stdout and "Traceback" not in helped.stderr


def test_progress_bar_shows_simulated_time():
    import io

    from bsc_qp.sim.progress import Progress

    buf = io.StringIO()
    bar = Progress(3.0, "doorway qp", enabled=True, file=buf)
    from types import SimpleNamespace

    for k in range(60):
        bar(SimpleNamespace(t=0.05 * k, dt=0.05))
    bar.close()
    assert "doorway qp" in buf.getvalue() and "sim s" in buf.getvalue()
    quiet = io.StringIO()
    Progress(3.0, "x", enabled=False, file=quiet).close()
    assert quiet.getvalue() == ""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="signals a process group")
def test_ctrl_c_on_a_study_is_one_line_and_keeps_finished_runs(tmp_path):
    """Ctrl-C reaches the whole foreground group (main, forkserver, workers): one line, exit 130, rows kept."""
    import os
    import signal
    import time

    from bsc_qp.study.store import read_rows

    out = tmp_path / "study"
    cmd = [sys.executable, "-m", "bsc_qp", "study", "validation", "--operators", "1", "--controllers", "qp",
           "--jobs", "2", "--no-progress", "--out", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    try:
        deadline = time.monotonic() + 120.0
        while not (out / "runs.csv").is_file() or not read_rows(out / "runs.csv"):
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "study made no progress"
            time.sleep(0.1)
        os.killpg(proc.pid, signal.SIGINT)  # what a terminal's Ctrl-C does
        _, err = proc.communicate(timeout=60.0)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    text = err.decode()
    assert proc.returncode == 130, text[-2000:]
    assert "Traceback" not in text and "KeyboardInterrupt" not in text, text[-2000:]
    assert text.strip().splitlines()[-1].startswith("terminated: finished runs are kept in")
    assert len(read_rows(out / "runs.csv")) >= 1


def test_help_shows_each_default_once_and_none_for_required_or_unset_options(capsys):
    """Issue 18: ``replay --help`` showed ``(default: None)`` for the required --out; ``plot --help`` had no
    description and two defaults for --out."""
    for command in ("run", "demo", "plot", "replay", "study", "sweep", "report", "replay-bag"):
        try:
            build_parser([command]).parse_args([command, "--help"])
        except SystemExit:
            pass
        text = " ".join(capsys.readouterr().out.split())
        assert "(default: None)" not in text and "(default: False)" not in text, (command, text)
        for chunk in text.split("--")[1:]:
            assert chunk.count("default") <= 1, (command, chunk)
    with pytest.raises(SystemExit):
        main(["plot", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert "Plot a saved episode record" in out and "(default: the record's name with .png)" in out
    with pytest.raises(SystemExit):
        main(["replay", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert "animation file: .gif or .mp4 --fps" in out  # --out's help without a default


def test_delay_and_delay_range_exclude_each_other(capsys):
    """Issue 18: ``--delay 1 --delay-range 0.5 1.5`` silently ignored --delay."""
    err = _one_line_exit_2(capsys, ["run", "--delay", "1", "--delay-range", "0.5", "1.5"])
    assert "argument --delay-range: not allowed with argument --delay" in err
    err = _one_line_exit_2(capsys, ["run", "--delay-range", "0.5", "-1.5"])
    assert "argument --delay-range: must be >= 0 [s], got '-1.5'" in err


def test_missing_module_messages_name_the_right_extra_or_debian_package(monkeypatch, capsys):
    from bsc_qp._extras import install_hint

    assert install_hint("rosbags.rosbag1") == "pip install -e '.[bag]'"
    assert install_hint("pymunk") == "pip install -e '.[sim]'"
    assert install_hint("distributed") == "pip install -e '.[cluster]'"
    assert "apt-get install python3-diagnostic-msgs" in install_hint("diagnostic_msgs.msg")
    assert "README" in install_hint("left_pad")

    def needs_rosbags(*_a, **_k):
        raise ModuleNotFoundError("No module named 'rosbags'", name="rosbags")

    monkeypatch.setattr("bsc_qp.cli.sim.run_episode", needs_rosbags)
    assert main(["run", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "'rosbags'" in err and "'.[bag]'" in err and "[sim]" not in err
