"""A study is a sweep file: the shipped studies, the schema's study keys, the one planner against the committed
studies, and a reduced committed study rerun from its shipped file, row for row."""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import shlex
import statistics
from pathlib import Path

import pytest
from test_study_fakes import fake_episode, fake_operators

from bsc_qp.cli import build_parser, main
from bsc_qp.study.design import STUDIES, STUDIES_DIR, VALIDATION_CONDITIONS, shipped_study
from bsc_qp.study.store import environment, read_rows
from bsc_qp.study.sweep import (
    SweepFileError,
    load_study,
    load_sweep,
    parse_sweep,
    plan_study,
    plan_sweep,
    run_sweep,
    with_overrides,
)

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results"
#: Where a rerun value is not bit-identical to the committed one (another CPU's numpy kernels), it must agree to
#: this relative / absolute tolerance. The committed studies record no environment, so exact equality cannot be
#: demanded everywhere. Measured on the session's AMD EPYC against the committed rows (operator 0, replicate 0 of
#: validation_r3_arbitration, 36 runs): 4 of 1,044 values differ, the largest by 4.2e-15 relative (adaptive rows);
#: every qp / manual / linear value and every dynamic value checked was bit-identical.
RTOL = 1e-9
ATOL = 1e-12
NOT_COMPARED = ("wall_s", "path_file")


def _committed_folders() -> list[Path]:
    return sorted(p for p in RESULTS.iterdir() if (p / "operators.json").is_file())


def _command_args(folder: Path):
    """The ``bsc-qp study`` arguments of the command a committed report opens with."""
    line = (folder / "report.md").read_text().splitlines()[2]
    args = build_parser().parse_args(shlex.split(line.rsplit("`", 2)[-2])[1:])
    assert Path(args.out) == folder.relative_to(ROOT), folder
    return args


def _study_of(args):
    """The shipped file with the command's options as overrides (what ``bsc-qp study`` runs)."""
    return load_study(args.study, controllers=args.controllers.split(",") if args.controllers else None,
                      n_operators=args.operators, seed=args.seed, replicates=args.replicates,
                      drift_model=args.drift_model)


def _committed_rows(folder: Path) -> tuple[list[str], dict[tuple, dict]]:
    """The committed runs.csv header and its rows by resume key (old labels relabelled as the report does)."""
    with (folder / "runs.csv").open(newline="") as fh:
        header = next(csv.reader(fh))
    meta = next(iter(json.loads((folder / "operators.json").read_text()).values()))
    relabel = meta.get("labels", {})
    rows = {}
    for r in read_rows(folder / "runs.csv"):
        r["controller"] = relabel.get(r["controller"], r["controller"])
        rows[(r["replicate"], r["operator"], r["condition"], r["controller"], r["seed"])] = r
    return header, rows


def test_the_shipped_studies_are_the_papers() -> None:
    assert sorted(p.stem for p in STUDIES_DIR.glob("*.json")) == sorted(STUDIES)
    assert '"study/studies/*.json"' in (ROOT / "pyproject.toml").read_text()  # shipped in the wheel
    validation, dynamic = load_study("validation"), load_study("dynamic")
    assert validation.conditions == VALIDATION_CONDITIONS and len(VALIDATION_CONDITIONS) == 8  # paper Table I
    assert validation.operator_scenarios == ("doorway",) * 12 and validation.session == "shuffled"
    assert dynamic.operator_scenarios == ("construction",) * 7 + ("lab",) * 7  # paper Sec. V: 7 + 7
    assert [c.manual for c in dynamic.conditions] == [True, False]
    assert {(c.delay_range_s, c.visual_delay_range_s, c.drift_rad_per_s) for c in dynamic.conditions} == {
        ((0.5, 1.5), (0.5, 1.5), 0.1)}
    assert validation.controllers == dynamic.controllers == ("qp", "linear", "linear-angular")
    assert len(plan_sweep(validation, fake_operators)) == validation.n_runs == 12 * (1 + 7 * 3)
    with pytest.raises(ValueError, match=r"unknown study 'pilot'; choose from \['validation', 'dynamic'\]"):
        shipped_study("pilot")


def test_committed_studies_are_planned_by_their_shipped_files() -> None:
    """Each committed study folder: its command, run through the shipped file, plans exactly its rows (seeds,
    session order, scenario, condition columns, controllers) and its recorded operators, bit for bit (this is the
    old planner's output: plan_validation / plan_dynamic gave identical run specs for 9 argument sets before the
    planner was replaced; see docs/studies.md)."""
    folders = _committed_folders()
    assert len(folders) >= 5
    columns = ("replicate", "operator", "scenario", "condition", "controller", "seed", "order", "delay_s",
               "delay_min_s", "delay_max_s", "visual_delay_s", "visual_delay_min_s", "visual_delay_max_s",
               "drift_rad_per_s", "drift_model")
    for folder in folders:
        args = _command_args(folder)
        sweep = _study_of(args)
        specs = plan_sweep(sweep)
        _, rows = _committed_rows(folder)

        def cond(value: float | None) -> float:
            return math.nan if value is None else value

        planned = sorted(
            (s.replicate, s.operator, s.scenario, s.condition.name, s.controller, s.seed, s.order, s.condition.delay_s,
             *(cond(x) for x in (s.condition.delay_range_s or (None, None))), s.condition.visual_delay_s,
             *(cond(x) for x in (s.condition.visual_delay_range_s or (None, None))), s.condition.drift_rad_per_s,
             s.condition.drift_model) for s in specs)
        got = sorted(tuple(r[k] for k in columns) for r in rows.values())
        assert repr(planned) == repr(got), folder  # repr: NaN == NaN
        meta = json.loads((folder / "operators.json").read_text())[args.study]
        first: dict[int, object] = {}
        for s in specs:
            first.setdefault(s.operator, dataclasses.asdict(s.operator_params))
        assert meta["seed"] == sweep.seed_base and meta["operators"] == [first[k] for k in sorted(first)], folder


def _recorded_environment(folder: Path) -> dict | None:
    """The environment a folder's metadata records for its runs (None: none recorded, as in the committed ones)."""
    meta = json.loads((folder / "operators.json").read_text())
    return next(iter(meta.values())).get("environment")


def _compare(new_rows: list[dict], folder: Path) -> tuple[int, int]:
    """Every column of the committed file but wall time / path file: bit for bit where the folder records this
    machine's environment (:func:`bsc_qp.study.store.environment`), else equal or (floats) within RTOL / ATOL.

    Returns:
        (values compared, values not bit-identical).
    """
    header, old = _committed_rows(folder)
    exact = _recorded_environment(folder) == environment()
    assert new_rows
    n = inexact = 0
    for r in new_rows:
        key = (r["replicate"], r["operator"], r["condition"], r["controller"], r["seed"])
        assert key in old, key
        for col in header:
            if col in NOT_COMPARED:
                continue
            a, b = r[col], old[key][col]
            n += 1
            if a == b or (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b)):
                continue
            assert not exact, f"{folder.name} {key} {col}: rerun {a!r}, recorded {b!r} in the same environment"
            assert isinstance(a, float) and isinstance(b, float) and math.isclose(a, b, rel_tol=RTOL, abs_tol=ATOL), (
                f"{folder.name} {key} {col}: rerun {a!r}, committed {b!r}")
            inexact += 1
    return n, inexact


def test_the_validation_study_reruns_its_committed_rows_through_the_cli(tmp_path) -> None:
    """``bsc-qp study validation`` with one operator and one replicate: the shipped file, the one pipeline, real
    episodes; its 8 rows are operator 0's replicate-0 rows of docs/results/validation_r10 (8 of 2,640)."""
    out = tmp_path / "v"
    assert main(["study", "validation", "--controllers", "qp", "--operators", "1", "--replicates", "1",
                 "--out", str(out), "--no-progress"]) == 0
    rows = read_rows(out / "runs.csv")
    assert len(rows) == 8 and {r["controller"] for r in rows} == {"manual", "qp"}
    n, _ = _compare(rows, RESULTS / "validation_r10")
    header, _ = _committed_rows(RESULTS / "validation_r10")
    assert n == 8 * (len(header) - len(NOT_COMPARED)) >= 8 * 28  # every committed column but wall time, path file
    meta = json.loads((out / "operators.json").read_text())["validation"]
    assert meta["command"] == ("bsc-qp study validation --controllers qp --operators 1 --seed 0 --replicates 1 "
                               f"--out {out.as_posix()}")
    assert (out / "report.md").read_text().splitlines()[2].endswith(f"`{meta['command']}`")


@pytest.mark.parametrize(
    ("folder", "conditions", "operators"),
    [
        ("validation_r3_arbitration", {"delay_0.5", "delay_1.0"}, {0}),  # 5 controllers, adaptive among them
        ("dynamic_heldout_seed1", {"bsc"}, {0, 7}),  # one construction and one lab operator, seed 1
    ],
)
def test_a_reduced_committed_study_reruns_row_for_row(tmp_path, folder, conditions, operators) -> None:
    """A subset of a committed study's runs, planned from its shipped file with its command's options and executed:
    every column equal to the committed row's (wall time aside), bit for bit or within RTOL / ATOL."""
    from bsc_qp.study.runner import execute_runs

    path = RESULTS / folder
    specs = [s for s in plan_sweep(_study_of(_command_args(path)))
             if s.replicate == 0 and s.operator in operators and s.condition.name in conditions]
    assert len({s.controller for s in specs}) >= 3 and len(specs) <= 10
    execute_runs(specs, tmp_path, save_paths=False)
    rows = read_rows(tmp_path / "runs.csv")
    assert len(rows) == len(specs)
    n, inexact = _compare(rows, path)
    assert n >= len(specs) * 29 and inexact <= n // 100


def test_study_keys_named_conditions_groups_and_sessions() -> None:
    data = {
        "name": "mini",
        "controllers": ["qp", "linear"],
        "operators": [{"count": 2, "scenario": "doorway"}, {"count": 1, "scenario": "lab"}],
        "conditions": [{"name": "manual", "manual": True}, {"name": "late", "delay_range_s": [0.5, 1.5]},
                       {"name": "drift", "drift_rad_per_s": -0.2, "drift_model": "frame-rotation"}],
        "session": "shuffled",
        "replicates": 2,
    }
    sweep = parse_sweep(data)
    specs = plan_sweep(sweep, fake_operators)
    assert len(specs) == sweep.n_runs == 2 * 3 * (1 + 2 + 2)
    assert {(s.operator, s.scenario) for s in specs} == {(0, "doorway"), (1, "doorway"), (2, "lab")}
    assert {s.condition.name for s in specs} == {"manual", "late", "drift"}  # one scenario each: names kept
    assert {s.controller for s in specs if s.condition.manual} == {"manual"}
    assert sweep.run_controllers == ("manual", "qp", "linear") == tuple(dict.fromkeys(s.controller for s in specs))
    for rep in (0, 1):
        for op in range(3):
            orders = {s.condition.name: s.order for s in specs if s.replicate == rep and s.operator == op}
            assert sorted(orders.values()) == [1, 2, 3]
    late = next(s for s in specs if s.condition.name == "late").condition
    assert late.delay_range_s == (0.5, 1.5) and late.delay_s == 0.0
    # plan order: replicate, operator, condition (file order), controller
    assert [(s.operator, s.condition.name, s.controller) for s in specs[:5]] == [
        (0, "manual", "manual"), (0, "late", "qp"), (0, "late", "linear"), (0, "drift", "qp"), (0, "drift", "linear")]
    # every operator drives every scenario: the condition names tell the scenarios apart; no session: order 0
    crossed = parse_sweep({k: v for k, v in data.items() if k not in ("operators", "session")}
                          | {"scenarios": ["doorway", "lab"], "seeds": 2})
    specs = plan_sweep(crossed, fake_operators)
    assert {s.condition.name for s in specs} == {f"{sc}_{c}" for sc in ("doorway", "lab")
                                                 for c in ("manual", "late", "drift")}
    assert {s.order for s in specs} == {0} and len(specs) == crossed.n_runs == 2 * 2 * 2 * 5
    assert crossed.delays_s == (0.0,) and crossed.drifts_rad_per_s == (-0.2, 0.0)  # the report's axes


def test_a_grid_and_a_session_of_the_grid_run_the_same_episodes_but_the_traits() -> None:
    grid = {"scenarios": ["doorway"], "controllers": ["qp"], "delays": [0, 1], "seeds": 2}
    plain, session = parse_sweep(grid), parse_sweep({**grid, "session": "shuffled"})
    a, b = plan_sweep(plain), plan_sweep(session)
    assert sorted((s.operator, s.condition.name, s.seed) for s in a) == sorted(
        (s.operator, s.condition.name, s.seed) for s in b)
    assert {s.order for s in a} == {0} and {s.order for s in b} == {1, 2}
    assert all(s.operator_params != t.operator_params for s in a for t in b
               if (s.operator, s.condition.name) == (t.operator, t.condition.name) and t.order == 1)


@pytest.mark.parametrize(
    ("change", "named"),
    [
        ({"delays": [0, 1]}, "delays=[0, 1]"),
        ({"seeds": 3}, "seeds=3"),
        ({"scenarios": ["lab"]}, "scenarios=['lab']"),
        ({"conditions": [{"name": "a"}, {"name": "a"}]}, "conditions[1].name='a'"),
        ({"conditions": [{"delay_s": 1}]}, "conditions[0].name=None"),
        ({"conditions": [{"name": "a", "delay": 1}]}, "conditions[0].delay=1"),
        ({"conditions": [{"name": "a", "delay_range_s": [1.5, 0.5]}]}, "conditions[0].delay_range_s=[1.5, 0.5]"),
        ({"conditions": [{"name": "a", "delay_range_s": [0.5]}]}, "conditions[0].delay_range_s=[0.5]"),
        ({"conditions": [{"name": "a", "visual_delay_range_s": [0, -1]}]}, "conditions[0].visual_delay_range_s[1]"),
        ({"conditions": [{"name": "a", "drift_model": "magnetic"}]}, "conditions[0].drift_model='magnetic'"),
        ({"conditions": [{"name": "a", "manual": 1}]}, "conditions[0].manual=1"),
        ({"conditions": [{"name": "a b"}]}, "conditions[0].name='a b'"),
        ({"conditions": [{"name": "a", "delay_s": 1, "delay_range_s": [0.5, 1.5]}]},
         "conditions[0].delay_range_s=[0.5, 1.5] is invalid: give delay_s or delay_range_s, not both"),
        ({"conditions": []}, "conditions=[]"),
        ({"operators": [{"count": 2}]}, "operators[0].scenario=None"),
        ({"operators": [{"count": 0, "scenario": "lab"}]}, "operators=[{'count': 0"),
        ({"operators": [{"count": -1, "scenario": "lab"}]}, "operators[0].count=-1"),
        ({"operators": [{"count": 1, "scenario": "moon"}]}, "operators[0].scenario='moon'"),
        ({"operators": [{"count": 1, "scenario": "lab", "age": 20}]}, "operators[0].age=20"),
        ({"operators": {"count": 1}}, "operators="),
        ({"session": "latin"}, "session='latin'"),
    ],
)
def test_a_bad_study_key_is_one_error_naming_key_and_value(tmp_path, capsys, change, named) -> None:
    data = {"controllers": ["qp"], "operators": [{"count": 2, "scenario": "doorway"}],
            "conditions": [{"name": "bsc"}], **change}
    if "delays" in change:
        data.pop("operators")
        data |= {"scenarios": ["doorway"], "seeds": 1}
    path = tmp_path / "study.json"
    path.write_text(json.dumps(data))
    assert main(["sweep", str(path), "--out", str(tmp_path / "out"), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1 and "Traceback" not in err, err
    assert named in err, err
    assert not (tmp_path / "out").exists()


def test_options_override_the_files_keys() -> None:
    """--operators rescales the groups (the paper's dynamic split: ceil(n / 2) in construction), the others replace
    their keys; the file itself is not changed."""
    data = json.loads(shipped_study("dynamic").read_text())
    for n, split in [(14, (7, 7)), (6, (3, 3)), (5, (3, 2)), (1, (1, 0)), (15, (8, 7))]:
        groups = with_overrides(data, n_operators=n)["operators"]
        assert tuple(g["count"] for g in groups) == split, n
    assert data["operators"][0]["count"] == 7
    three = with_overrides({"operators": [{"count": 2, "scenario": "a"}, {"count": 1, "scenario": "b"},
                                          {"count": 1, "scenario": "c"}]}, n_operators=6)["operators"]
    assert [g["count"] for g in three] == [3, 2, 1]  # largest remainder, ties to the earlier group
    sweep = load_study("dynamic", controllers=["adaptive"], n_operators=3, seed=9, replicates=2,
                       drift_model="frame-rotation")
    assert sweep.controllers == ("adaptive",) and sweep.operator_scenarios == ("construction", "construction", "lab")
    assert sweep.seed_base == 9 and sweep.replicates == 2 and sweep.drift_models == ("frame-rotation",)
    grid = with_overrides({"scenarios": ["doorway"], "seeds": [3, 4], "delays": [0]}, n_operators=2,
                          drift_model="frame-rotation")
    assert grid["seeds"] == 2 and grid["drift_models"] == ["frame-rotation"]
    with pytest.raises(ValueError, match="--operators=0"):
        with_overrides(data, n_operators=0)
    with pytest.raises(SweepFileError, match="replicates=0"):
        load_study("validation", replicates=0)
    with pytest.raises(ValueError, match="unknown controller 'nav2'"):
        plan_study("validation", ["nav2"])


def test_a_study_file_runs_as_a_sweep_too(tmp_path, capsys) -> None:
    """``bsc-qp sweep FILE`` on a study-shaped file: real episodes, the sweep report; the same runs as the file's
    study would plan (the planner is one)."""
    path = tmp_path / "pilot.json"
    path.write_text(json.dumps({
        "name": "pilot", "controllers": ["qp"], "operators": [{"count": 1, "scenario": "doorway"}],
        "conditions": [{"name": "manual", "manual": True}, {"name": "bsc"}], "session": "shuffled"}))
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out), "--no-progress", "--no-figures"]) == 0
    rows = read_rows(out / "runs.csv")
    assert sorted((r["condition"], r["controller"], r["order"]) for r in rows) == sorted(
        (s.condition.name, s.controller, s.order) for s in plan_sweep(load_sweep(path)))
    assert {r["order"] for r in rows} == {1, 2} and (out / "pilot.md").is_file()
    assert json.loads((out / "sweep.json").read_text())["session"] == "shuffled"
    # the shipped study file through the sweep pipeline (fakes): every planned run, the sweep's report
    sweep = load_sweep(shipped_study("validation"), n_operators=1, controllers=["qp"])
    summary = run_sweep(sweep, tmp_path / "v", episode_fn=fake_episode, operators_fn=fake_operators, figures=False)
    assert summary["counts"]["done"] == 8 and (tmp_path / "v" / "validation.md").is_file()
    # a study folder refuses to take a sweep's runs, and the other way round
    with pytest.raises(ValueError, match="holds the runs of the sweep 'validation'"):
        run_sweep(sweep, tmp_path / "v", episode_fn=fake_episode, operators_fn=fake_operators, report="study")


def test_a_study_records_its_environment_and_a_rerun_in_it_is_bit_identical(tmp_path) -> None:
    """A new study folder records numpy's version and CPU features; rerunning its runs in that environment must give
    every value bit for bit (the tolerance is only for folders made elsewhere or before the record existed)."""
    first, again = tmp_path / "a", tmp_path / "b"
    args = ["study", "validation", "--controllers", "qp", "--operators", "1", "--replicates", "1", "--no-progress"]
    assert main([*args, "--out", str(first)]) == 0
    assert _recorded_environment(first) == environment()
    assert environment()["numpy"] and isinstance(environment()["cpu_features"], list)
    from bsc_qp.study.runner import execute_runs

    specs = [s for s in plan_sweep(load_study("validation", controllers=["qp"], n_operators=1, replicates=1))
             if s.condition.name in {"delay_0.5", "manual"}]
    execute_runs(specs, again, save_paths=False)
    n, inexact = _compare(read_rows(again / "runs.csv"), first)
    assert n > 0 and inexact == 0


def test_the_sweep_report_of_a_study_file_has_its_manual_runs_and_named_conditions(tmp_path) -> None:
    """A study-shaped sweep's report: the manual runs in every table (paired with qp as one pair per operator, the
    mean of its qp runs against its manual run), a per-cell line per named condition, the conditions in the
    header."""
    sweep = load_sweep(shipped_study("validation"), n_operators=3, controllers=["qp", "linear"])
    summary = run_sweep(sweep, tmp_path / "v", episode_fn=fake_episode, operators_fn=fake_operators, figures=False)
    rows = read_rows(tmp_path / "v" / "runs.csv")
    assert summary["n_runs"] == len(rows) == 3 * (1 + 7 * 2)
    pooled = {d["controller"]: d["n"] for d in summary["pooled"]}
    assert pooled == {"manual": 3, "qp": 21, "linear": 21}
    cells = {(d["controller"], d["condition"]): d["n"] for d in summary["cells"]}
    assert cells[("manual", "manual")] == 3 and cells[("qp", "delay_1.0")] == 3 and len(cells) == 1 + 7 * 2
    vs_manual = [d for d in summary["paired"] if d["baseline"] == "manual" and d["metric"] == "time_s"]
    assert len(vs_manual) == 1 and vs_manual[0]["n"] <= 3 and "operator means" in vs_manual[0]["pairs"]
    by_op: dict[int, list[float]] = {}
    for r in rows:
        if r["controller"] == "qp" and r["success"]:
            by_op.setdefault(r["operator"], []).append(r["time_s"])
    manual = {r["operator"]: r["time_s"] for r in rows if r["controller"] == "manual" and r["success"]}
    both = sorted(set(by_op) & set(manual))
    qp_means = [sum(v) / len(v) for op, v in sorted(by_op.items()) if op in both]
    assert vs_manual[0]["n"] == len(both)
    assert vs_manual[0]["n"] >= 2 and math.isclose(vs_manual[0]["qp_median"], statistics.median(qp_means),
                                                    rel_tol=1e-12)
    text = (tmp_path / "v" / "validation.md").read_text()
    assert ("conditions `manual` (manual, no delay, no drift), `bsc` (no delay, no drift), `delay_0.5` (delay 0.5 s)"
            in text)
    assert "| doorway | manual | manual |" in text and "| doorway | qp | drift_0.3 |" in text
