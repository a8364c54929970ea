"""``bsc-qp sweep``: file checking, expansion, pairing, resume, and equality with the control benchmark's runs."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from test_study_fakes import Interrupt, fake_episode, fake_operators

from bsc_qp.cli import main
from bsc_qp.study.design import Condition, RunSpec, derive_seed
from bsc_qp.study.store import read_rows
from bsc_qp.study.sweep import ScenarioEpisode, SweepFileError, load_sweep, parse_sweep, plan_sweep, run_sweep

ROOT = Path(__file__).resolve().parents[1]
BASE = {"scenarios": ["doorway"], "controllers": ["qp", "manual"], "delays": [0, 1], "drifts": [0, 0.3], "seeds": 2}


def _write(tmp_path: Path, data: object, name: str = "grid.json") -> Path:
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    return path


@pytest.mark.parametrize(
    ("change", "named"),
    [
        ({"colour": "red"}, "colour"),
        ({"delays": [0, -1]}, "delays[1]=-1"),
        ({"delays": "soon"}, "delays[0]='soon'"),
        ({"drifts": [0, float("nan")]}, "drifts[1]"),
        ({"drifts": [9.0]}, "drifts[0]=9.0"),
        ({"delays": [0, 0.0]}, "delays[1]=0.0"),
        ({"controllers": ["qp", "nav2"]}, "controllers[1]='nav2'"),
        ({"controllers": ["qp:greedy"]}, "controllers[0]='qp:greedy'"),
        ({"controllers": []}, "controllers=[]"),
        ({"alphas": ["adaptive", "psychic"]}, "alphas[1]='psychic'"),
        ({"drift_models": ["magnetic"]}, "drift_models[0]='magnetic'"),
        ({"scenarios": ["moon"]}, "scenarios[0]='moon'"),
        ({"scenarios": ["nowhere/room.json"]}, "scenarios[0]='nowhere/room.json'"),
        ({"seeds": 0}, "seeds=0"),
        ({"seeds": True}, "seeds=True"),
        ({"seeds": [1, 1]}, "seeds[1]=1"),
        ({"seeds": "3"}, "seeds='3'"),
        ({"replicates": 1.5}, "replicates=1.5"),
        ({"seed_base": -2}, "seed_base=-2"),
        ({"save_paths": "yes"}, "save_paths='yes'"),
        ({"name": "a/b"}, "name='a/b'"),
        ({"report": {"plots": ["pie"]}}, "report.plots[0]='pie'"),
        ({"report": {"reference": "linear"}}, "report.reference='linear'"),
        ({"report": {"font": 3}}, "report.font=3"),
        ({"report": {"box_metrics": ["success"]}}, "report.box_metrics[0]='success'"),
        ({"report": []}, "report=[]"),
    ],
)
def test_a_bad_sweep_file_is_one_error_naming_key_and_value(tmp_path, capsys, change, named) -> None:
    path = _write(tmp_path, {**BASE, **change})
    code = main(["sweep", str(path), "--out", str(tmp_path / "out"), "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("error: ") and err.count("\n") == 1 and "Traceback" not in err, err
    assert named in err, err
    assert not (tmp_path / "out").exists()  # nothing ran


def test_missing_key_bad_json_and_not_an_object_are_named(tmp_path, capsys) -> None:
    for data, named in [({k: v for k, v in BASE.items() if k != "seeds"}, "seeds=None"),
                        ("{\"scenarios\": [", "not valid JSON"), ([1, 2], "must be an object")]:
        assert main(["sweep", str(_write(tmp_path, data)), "--out", str(tmp_path / "o")]) == 2
        err = capsys.readouterr().err
        assert named in err and err.count("\n") == 1, err
    assert main(["sweep", str(tmp_path / "absent.json")]) == 2
    assert "cannot read" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        main(["sweep", str(_write(tmp_path, BASE)), "--jobs", "0"])
    assert exc.value.code == 2 and "argument --jobs: must be an integer >= 1, got '0'" in capsys.readouterr().err


def test_yaml_sweep_file_reads_like_json(tmp_path) -> None:
    yaml = pytest.importorskip("yaml")
    a = load_sweep(_write(tmp_path, BASE, "grid.json"))
    b = load_sweep(_write(tmp_path, yaml.safe_dump(BASE), "grid.yaml"))
    assert plan_sweep(a, fake_operators) == plan_sweep(b, fake_operators)
    with pytest.raises(SweepFileError, match="not valid YAML"):
        load_sweep(_write(tmp_path, "scenarios: [doorway\n", "bad.yaml"))


def test_expansion_counts_alphas_and_seed_lists() -> None:
    data = {**BASE, "controllers": ["qp", "linear:adaptive", "operator-cbf", "manual"], "alphas": ["enes-book",
            "adaptive"], "drift_models": ["gyro-bias", "frame-rotation"], "visual_delays": [0, 0.5], "seeds": [4, 1],
            "replicates": 2}
    sweep = parse_sweep(data)
    assert sweep.controllers == ("qp", "qp:adaptive", "linear:adaptive", "operator-cbf", "manual")
    specs = plan_sweep(sweep, fake_operators)
    assert len(specs) == sweep.n_runs == 1 * 5 * (2 * 2 * 2 * 2) * 2 * 2
    assert len({s.key for s in specs}) == len(specs)
    assert {s.operator for s in specs} == {4, 1} and sweep.n_population == 5
    assert {s.condition.name for s in specs} >= {"doorway_d0_r0", "doorway_d1_r0.3_v0.5_frame-rotation"}
    assert {s.replicate for s in specs} == {0, 1}


def test_seeds_pair_controllers_and_do_not_depend_on_them() -> None:
    specs = plan_sweep(parse_sweep({**BASE, "controllers": ["qp", "linear", "manual"]}))
    by_run: dict[tuple, set[int]] = {}
    for s in specs:
        by_run.setdefault((s.condition.name, s.operator, s.replicate), set()).add(s.seed)
    assert all(len(seeds) == 1 for seeds in by_run.values())
    assert len({next(iter(v)) for v in by_run.values()}) == len(by_run)  # every cell x seed its own episode
    only_manual = plan_sweep(parse_sweep({**BASE, "controllers": ["manual"]}))
    assert {(s.condition.name, s.operator, s.seed) for s in only_manual} == {
        (s.condition.name, s.operator, s.seed) for s in specs}
    qp = {(s.condition.name, s.operator): s.operator_params for s in specs if s.controller == "qp"}
    assert all(s.operator_params == qp[(s.condition.name, s.operator)] for s in specs)
    # the command-line seed base gives new episodes
    other = plan_sweep(parse_sweep(BASE, seed_base=7))
    assert not {s.seed for s in other} & {s.seed for s in specs}


def test_tiny_sweep_runs_resumes_and_reports(tmp_path) -> None:
    data = {**BASE, "report": {"tables": ["paired", "pooled", "cells", "faults", "clearance"],
                               "plots": ["box", "faults", "clearance"]}}
    sweep = load_sweep(_write(tmp_path, data))
    out = tmp_path / "out"
    first = run_sweep(sweep, out, episode_fn=fake_episode, operators_fn=fake_operators)
    assert first["counts"] == {"planned": 16, "skipped": 0, "done": 16, "errors": 0}
    rows = read_rows(out / "runs.csv")
    again = run_sweep(sweep, out, episode_fn=fake_episode, operators_fn=fake_operators)
    assert again["counts"] == {"planned": 16, "skipped": 16, "done": 0, "errors": 0}
    assert read_rows(out / "runs.csv") == rows
    for name in ("grid.md", "grid.json", "grid_cells.csv", "grid_box.png", "grid_faults.png", "grid_clearance.png"):
        assert (out / name).stat().st_size > 0, name
    md = (out / "grid.md").read_text()
    assert "## qp against each controller" in md and "## Robot-at-fault collisions per cell" in md
    assert "| robot-appr. < 5 cm | person-appr. < 5 cm |" in md  # who closed in (issue 20)
    summary = json.loads((out / "grid.json").read_text())
    assert summary["n_runs"] == 16 and len(summary["cells"]) == 2 * 4
    assert {r["baseline"] for r in summary["paired"]} == {"manual"}
    # 2 cells x 2 delays x 2 seeds pairs; the fake records no stall time, so that test has no pairs
    assert {r["metric"]: r["n"] for r in summary["paired"] if r["pairs"] == "all"} == {
        "success": 8, "robot_at_fault_collisions": 8, "operator_deviation": 8, "stalled_s": 0}
    # a fresh folder gives the same rows, bit for bit (wall time aside)
    run_sweep(sweep, tmp_path / "out2", episode_fn=fake_episode, operators_fn=fake_operators, figures=False)
    strip = [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]
    assert [{k: v for k, v in r.items() if k != "wall_s"} for r in read_rows(tmp_path / "out2" / "runs.csv")] == strip
    # report only: nothing runs, the tables are rebuilt from runs.csv
    (out / "grid.md").unlink()
    rebuilt = run_sweep(sweep, out, episode_fn=fake_episode, operators_fn=fake_operators, report_only=True,
                        figures=False)
    assert rebuilt["counts"] == {"planned": 16}
    assert json.dumps(rebuilt["paired"], sort_keys=True) == json.dumps(summary["paired"], sort_keys=True)
    assert "## Per cell" in (out / "grid.md").read_text()
    with pytest.raises(ValueError, match="seed base 0"):
        run_sweep(parse_sweep(data, stem="grid", seed_base=3), out, episode_fn=fake_episode,
                  operators_fn=fake_operators)


def test_an_interrupted_sweep_resumes_where_it_stopped(tmp_path) -> None:
    sweep = parse_sweep(BASE)
    with pytest.raises(KeyboardInterrupt):
        run_sweep(sweep, tmp_path, episode_fn=Interrupt(5), operators_fn=fake_operators)
    assert len(read_rows(tmp_path / "runs.csv")) == 5
    counts = run_sweep(sweep, tmp_path, episode_fn=fake_episode, operators_fn=fake_operators, figures=False)["counts"]
    assert counts == {"planned": 16, "skipped": 5, "done": 11, "errors": 0}


def test_scenario_files_resolve_against_the_sweep_folder_then_the_cwd(tmp_path, monkeypatch) -> None:
    from bsc_qp.sim.scenarios import SCENARIO_DIR, Scenario

    (tmp_path / "sweeps").mkdir()
    (tmp_path / "rooms").mkdir()
    shutil.copy(SCENARIO_DIR / "doorway.json", tmp_path / "rooms" / "door2.json")
    shutil.copy(SCENARIO_DIR / "lab.json", tmp_path / "sweeps" / "lab2.json")
    monkeypatch.chdir(tmp_path)
    path = _write(tmp_path / "sweeps", {**BASE, "scenarios": ["doorway", "lab2.json", "rooms/door2.json"]})
    sweep = load_sweep(path)
    assert sweep.scenarios == (("doorway", "doorway"), ("lab2", str(tmp_path / "sweeps" / "lab2.json")),
                               ("door2", str(tmp_path / "rooms" / "door2.json")))
    seen: list = []

    def spy(scenario, controller, **kw):
        seen.append(scenario)
        return fake_episode(scenario, controller, **kw)

    run_sweep(sweep, tmp_path / "out", episode_fn=spy, operators_fn=fake_operators, figures=False)
    assert {s for s in seen if isinstance(s, str)} == {"doorway"}
    assert sorted({s.name for s in seen if isinstance(s, Scenario)}) == sorted({"lab", "doorway"})
    assert {r["scenario"] for r in read_rows(tmp_path / "out" / "runs.csv")} == {"doorway", "lab2", "door2"}
    with pytest.raises(SweepFileError, match="labelled 'doorway'"):
        shutil.copy(SCENARIO_DIR / "doorway.json", tmp_path / "sweeps" / "doorway.json")
        load_sweep(_write(tmp_path / "sweeps", {**BASE, "scenarios": ["doorway", "doorway.json"]}))
    bad = _write(tmp_path / "sweeps", {"name": "x"}, "broken.json")
    with pytest.raises(SweepFileError, match="not a valid scenario"):
        parse_sweep({**BASE, "scenarios": [str(bad)]})


def test_scenario_episode_pickles_for_worker_processes(tmp_path) -> None:
    import pickle

    from bsc_qp.sim.scenarios import load_scenario

    wrapped = ScenarioEpisode({"door": load_scenario("doorway")}, fake_episode)
    copy = pickle.loads(pickle.dumps(wrapped))
    assert copy.scenarios["door"] == wrapped.scenarios["door"]
    assert copy("door", "qp", disturbance=make_dist(), seed=3).metrics == fake_episode(
        "doorway", "qp", disturbance=make_dist(), seed=3).metrics


def make_dist():
    from bsc_qp.study.design import make_disturbance

    return make_disturbance(Condition("c"))


def _old_bench_control_plan(scenarios, controllers, n_seeds, seed, delays, drifts, drift_models) -> list[RunSpec]:
    """``plan()`` of benchmarks/bench_control.py as it was before it became a sweep file (commit 93be5ed)."""
    from bsc_qp.sim.operators import sample_operators
    from bsc_qp.sim.population import sample_session_effects, session_operator

    ops = list(sample_operators(n_seeds, seed))
    effects = sample_session_effects(n_seeds, seed)
    specs = []
    for sc in scenarios:
        for model in drift_models:
            for delay in delays:
                for drift in drifts:
                    tag = "" if model == "gyro-bias" else f"_{model}"
                    cond = Condition(f"{sc}_d{delay:g}_r{drift:g}{tag}", delay_s=delay, drift_rad_per_s=drift,
                                     drift_model=model)
                    for i in range(n_seeds):
                        run_seed = derive_seed("bench_control", seed, i, cond.name)
                        person = session_operator(ops[i], effects[i], 0, 1, run_seed)
                        for ctrl in controllers:
                            specs.append(RunSpec("bench_control", i, sc, cond, ctrl, run_seed, 0, person))
    return specs


def test_control_sweep_file_plans_the_old_benchmarks_runs() -> None:
    """Same study name, seeds, operators and conditions as the script the committed results came from."""
    data = json.loads((ROOT / "benchmarks" / "sweeps" / "control.json").read_text())
    data.update(seeds=2, seed_base=5, delays=[0, 1], drifts=[0, 0.3], drift_models=["gyro-bias", "frame-rotation"],
                scenarios=["doorway", "lab"])
    new = plan_sweep(parse_sweep(data))
    old = _old_bench_control_plan(["doorway", "lab"], data["controllers"], 2, 5, [0, 1], [0, 0.3],
                                  ["gyro-bias", "frame-rotation"])
    assert new == old
    assert [s.operator_params for s in new] == [s.operator_params for s in old]  # not in RunSpec's ==
    full = parse_sweep(json.loads((ROOT / "benchmarks" / "sweeps" / "control.json").read_text()))
    committed = json.loads((ROOT / "benchmarks" / "results" / "control.json").read_text())
    assert full.n_runs == committed["n_runs"] == 1008


def test_control_sweep_reproduces_committed_cells(tmp_path) -> None:
    """Real episodes: one cell of benchmarks/results/control.json, rebuilt from the sweep file (6 episodes)."""
    data = json.loads((ROOT / "benchmarks" / "sweeps" / "control.json").read_text())
    data.update(scenarios=["doorway"], controllers=["manual", "operator-cbf"], delays=[0.5], drifts=[0.1],
                report={**data["report"], "reference": "manual"})
    summary = run_sweep(parse_sweep(data, stem="control"), tmp_path, figures=False)
    committed = json.loads((ROOT / "benchmarks" / "results" / "control.json").read_text())
    old = {c["controller"]: c for c in committed["cells"] if c["scenario"] == "doorway" and c["delay_s"] == 0.5
           and c["drift_rad_per_s"] == 0.1}
    assert len(summary["cells"]) == 2
    for cell in summary["cells"]:
        ref = old[cell["controller"]]
        for key in ("n", "success_rate", "time_s_median", "distance_m_median", "min_clearance_m_median",
                    "operator_deviation_median", "robot_at_fault_collisions_mean", "stalled_s_max"):
            assert cell[key] == pytest.approx(ref[key], rel=1e-9, abs=1e-12), (cell["controller"], key)


def test_shipped_safety_sweep_is_the_held_out_grid() -> None:
    sweep = load_sweep(ROOT / "benchmarks" / "sweeps" / "safety_heldout.json")
    assert sweep.controllers == ("qp", "linear", "linear-angular", "linear-stop", "operator-cbf", "manual")
    assert sweep.delays_s == (0, 0.5, 1, 2) and sweep.drifts_rad_per_s == (0, 0.1, 0.3, 0.5)
    assert sweep.drift_models == ("gyro-bias", "frame-rotation")
    assert {"doorway", "construction", "lab"} <= set(sweep.labels)
    assert sweep.n_runs == len(sweep.labels) * 6 * 4 * 4 * 2 * len(sweep.operators)
    assert {s.seed for s in plan_sweep(load_sweep(ROOT / "benchmarks" / "sweeps" / "safety_heldout.json",
                                                  seed_base=1))}.isdisjoint(s.seed for s in plan_sweep(sweep))


def test_safety_probe_runs_are_the_full_sweeps_own() -> None:
    full = plan_sweep(load_sweep(ROOT / "benchmarks" / "sweeps" / "safety_heldout.json"), fake_operators)
    probe = plan_sweep(load_sweep(ROOT / "benchmarks" / "sweeps" / "safety_heldout_probe.json"), fake_operators)
    assert len(probe) < len(full) and {s.key for s in probe} <= {s.key for s in full}


def test_a_sweep_runs_a_users_controller_named_by_module_path(tmp_path, monkeypatch) -> None:
    """Issue 16: a sweep file's ``controllers`` may name ``package.module:factory`` (real episode, doorway)."""
    (tmp_path / "mymod_sweep.py").write_text(
        "from bsc_qp import LinearBlendController\n"
        "def make(robot):\n    return LinearBlendController(robot)\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    data = {"scenarios": ["doorway"], "controllers": ["mymod_sweep:make", "linear"], "delays": [0], "drifts": [0],
            "seeds": 1}
    summary = run_sweep(parse_sweep(data, stem="mine"), tmp_path / "out", figures=False)
    assert summary["counts"]["errors"] == 0 and summary["counts"]["done"] == 2
    rows = {r["controller"]: r for r in read_rows(tmp_path / "out" / "runs.csv")}
    assert set(rows) == {"mymod_sweep:make", "linear"}
    # the same controller under its own name: the same episode, bit for bit
    for key in ("success", "time_s", "distance_m", "min_clearance_m"):
        assert rows["mymod_sweep:make"][key] == rows["linear"][key], key
    with pytest.raises(SweepFileError, match="mymod_sweep:nothing"):
        parse_sweep({**data, "controllers": ["mymod_sweep:nothing"]})


def test_an_out_folder_of_another_sweep_or_a_study_is_refused(tmp_path) -> None:
    """Issue 18: a second sweep file run into an existing sweep's --out silently appended its rows and overwrote
    sweep.json; now nothing runs and the error names the other sweep."""
    out = tmp_path / "out"
    run_sweep(parse_sweep(BASE, stem="grid"), out, episode_fn=fake_episode, operators_fn=fake_operators,
              figures=False)
    rows = read_rows(out / "runs.csv")
    meta = (out / "sweep.json").read_text()
    with pytest.raises(ValueError, match="holds the runs of another sweep, 'grid'"):
        run_sweep(parse_sweep(dict(BASE, name="other"), stem="other"), out, episode_fn=fake_episode,
                  operators_fn=fake_operators, figures=False)
    assert read_rows(out / "runs.csv") == rows and (out / "sweep.json").read_text() == meta
    (out / "sweep.json").unlink()  # runs without a sweep.json: a study folder, say
    with pytest.raises(ValueError, match="holds runs but no sweep.json"):
        run_sweep(parse_sweep(BASE, stem="grid"), out, episode_fn=fake_episode, operators_fn=fake_operators)


def test_a_missing_scenario_file_names_each_place_once(tmp_path, monkeypatch) -> None:
    """Issue 18: with the sweep file in the current folder the error printed one path twice."""
    monkeypatch.chdir(tmp_path)
    path = _write(tmp_path, dict(BASE, scenarios=["../rooms/hall.json"]))
    with pytest.raises(SweepFileError) as err:
        load_sweep(path.name)
    text = str(err.value)
    assert text.count(str((tmp_path / ".." / "rooms" / "hall.json").resolve())) == 1 and " and " not in text


def test_two_panel_faults_heat_map_keeps_its_colour_bar(tmp_path, monkeypatch) -> None:
    """Issue 18: with two panels the colour bar's ticks and label ran off the figure's right edge."""
    import matplotlib.figure

    from bsc_qp.study.sweep_plots import faults_png

    sweep = parse_sweep(BASE, stem="grid")  # controllers qp and manual: two panels
    run_sweep(sweep, tmp_path, episode_fn=fake_episode, operators_fn=fake_operators, figures=False)
    saved = []
    real = matplotlib.figure.Figure.savefig

    def keep(fig, *args, **kwargs):  # the colour bar's extent as drawn, before the figure is closed
        out = real(fig, *args, **kwargs)
        fig.canvas.draw()
        bar = next(ax for ax in fig.axes if ax.get_ylabel() == "collisions / episode")
        saved.append((bar.get_ylabel(), bar.get_tightbbox(fig.canvas.get_renderer()), fig.canvas.get_width_height()))
        return out

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", keep)
    assert faults_png(sweep, read_rows(tmp_path / "runs.csv"), tmp_path / "faults.png")
    ((label, box, (width, height)),) = saved
    assert label == "collisions / episode"
    assert box.x1 <= width and box.y1 <= height and box.x0 >= 0 and box.y0 >= 0, (box, width, height)


def _time_sweep_module():
    import importlib.util

    spec = importlib.util.spec_from_file_location("time_sweep", ROOT / "benchmarks" / "time_sweep.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_sweep_timing_compares_rows_column_by_column(tmp_path) -> None:
    """benchmarks/time_sweep.py: the same rows in another order are identical; one changed digit, a missing run
    or a new column is seen (a new column is not compared, the others are)."""
    mod = _time_sweep_module()
    key = ",".join(mod.KEY)
    rows = [f"doorway,c{i},qp,{i},0,{i},gyro-bias" for i in range(3)]
    old = tmp_path / "old.csv"
    old.write_text(f"{key},time_s,wall_s\n" + "".join(f"{r},12.5{i},0.{i}\n" for i, r in enumerate(rows)))
    same = tmp_path / "same.csv"
    same.write_text(f"{key},wall_s,time_s,extra\n" + "".join(
        f"{r},9.{i},12.5{i},x\n" for i, r in reversed(list(enumerate(rows)))))
    result = mod.compare_rows(same, old)
    assert result["identical"] and result["columns_compared"] == len(mod.KEY) + 1
    changed = tmp_path / "changed.csv"
    changed.write_text(same.read_text().replace("12.51,", "12.5100000001,"))
    assert mod.compare_rows(changed, old)["differing_columns"] == {"time_s": 1}
    fewer = tmp_path / "fewer.csv"
    fewer.write_text("\n".join(same.read_text().splitlines()[:-1]) + "\n")
    assert not mod.compare_rows(fewer, old)["same_runs"] and not mod.compare_rows(fewer, old)["identical"]


def test_committed_sweep_timing_is_the_whole_held_out_sweep() -> None:
    """benchmarks/results/sweep_timing.json times every episode of safety_heldout.json, none raised, and its rows
    equal the committed run of that sweep (the speed-ups of issue 19 changed no result)."""
    data = json.loads((ROOT / "benchmarks" / "results" / "sweep_timing.json").read_text())
    planned = load_sweep(ROOT / "benchmarks" / "sweeps" / "safety_heldout.json").n_runs
    assert data["episodes"] == planned and data["errors"] == 0
    assert data["comparison"]["identical"] and data["comparison"]["runs_compared"] == planned
    assert data["command"].startswith("python benchmarks/time_sweep.py")
