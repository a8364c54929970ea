"""Sweeps as data: a declarative grid of simulated episodes, run into a study's resumable store.

A sweep file (JSON; YAML too when PyYAML is installed, it comes with the ``ros`` extra)
names a grid::

    {
      "name": "bench_control",
      "scenarios": ["doorway", "construction", "../../examples/scenarios/zigzag.json"],
      "controllers": ["qp", "qp:adaptive", "linear-stop", "manual"],
      "delays": [0, 0.5, 1, 2],
      "drifts": [0, 0.1, 0.3, 0.5],
      "drift_models": ["gyro-bias"],
      "seeds": 3,
      "report": {"tables": ["paired", "pooled", "cells"], "plots": ["box"]}
    }

Keys (every key is checked; an unknown key, a wrong type or a bad value is one
:class:`SweepFileError` naming the key and the value):

* ``scenarios`` (required unless ``operators`` is given): built-in names (``bsc-qp run --help`` lists them)
  or scenario JSON files. An entry that ends in ``.json`` or holds a ``/`` is a file: a relative path is
  looked up first in the sweep file's folder, then in the current directory. A file scenario is loaded
  and checked before any episode runs; its label in tables is the file name without ``.json``. Every
  operator drives every scenario.
* ``controllers`` (required): recipe specs (:mod:`bsc_qp.recipes`): ``qp``, ``qp+estimator``, ``adaptive``,
  ``"package.module:factory"`` (your own controller, imported when the file is checked), ...
* ``alphas``: alpha laws (``enes-book``, ``adaptive``) given to every blending controller listed
  without one (``qp`` with ``["enes-book", "adaptive"]`` runs as ``qp`` and ``qp:adaptive``);
  default ``["enes-book"]``.
* ``delays`` [s], ``visual_delays`` [s], ``drifts`` [rad/s]: fixed operator-input latency,
  visual-feedback delay and odometry drift rate; default ``[0]`` each. The grid is their product.
* ``drift_models``: ``gyro-bias`` and / or ``frame-rotation``; default ``["gyro-bias"]``.
* ``conditions``: named conditions instead of the grid (then none of ``delays``, ``visual_delays``,
  ``drifts``, ``drift_models``): a list of objects with the fields of :class:`~bsc_qp.study.design.Condition`
  (``name`` required; ``manual``, ``delay_s``, ``delay_range_s`` ``[min, max]``, ``visual_delay_s``,
  ``visual_delay_range_s``, ``drift_rad_per_s``, ``drift_model``). A ``manual: true`` condition runs once, with
  the ``manual`` controller; every other condition runs once per controller.
* ``seeds`` (required unless ``operators`` is given): a count N (simulated operators 0..N-1) or a list of
  operator indices.
* ``operators``: operator groups instead of ``seeds`` and ``scenarios``, each ``{"count": N, "scenario": S}``:
  the groups take consecutive operator indices, and every operator of a group drives its scenario only (the
  dynamic study: 7 in ``construction``, 7 in ``lab``). :func:`with_overrides` rescales the counts.
* ``session``: ``none`` (default; every run is a session of its own, ``order`` 0) or ``shuffled`` (an
  operator's runs of a replicate are one session in a seeded random order, ``order`` 1..n, and the
  operator's traits follow the session position: learning, fatigue; :mod:`bsc_qp.sim.population`).
* ``seed_base``: base seed (default 0; ``--seed-base`` on the command line wins).
* ``replicates``: repeats of the plan with new episode seeds and session orders (default 1).
* ``save_paths``: keep every run's path under ``DIR/runs/`` (default false).
* ``name``, ``description``: the study name in ``runs.csv`` (default: the file name) and a text.
* ``report``: see :mod:`bsc_qp.study.sweep_report` (:data:`REPORT_KEYS`).

The paper's studies are such files (``bsc_qp/study/studies/validation.json``, ``dynamic.json``);
``bsc-qp study NAME`` runs one, with its options as overrides (:func:`run_study`).

Seeds and pairing. Operator i is ``sample_operators(n, seed_base)[i]`` (``n`` = the count, or the largest
listed index + 1) with its session effects (``sample_session_effects(n, seed_base)[i]``); a run's episode seed
is ``derive_seed(name, seed_base, i, condition, replicate)``. A grid cell's condition is named
``<scenario>_d<delay>_r<drift>[_v<visual delay>][_<drift model>]`` (no tag for zero visual delay or the
gyro-bias model); a named condition keeps its name when every operator drives one scenario (``operators``)
and is ``<scenario>_<name>`` otherwise. The controller is not an input, so every controller runs the same
episodes (paired), and ``benchmarks/bench_control.py``'s runs are this module's runs.

Plan order: replicate, then for ``session: shuffled`` operator, run (file order), controller; else scenario,
condition (grid: drift model, delay, visual delay, drift), operator, controller.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import os
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .._checks import Checker
from ..exceptions import ConfigurationError
from .design import (
    STUDIES,
    Condition,
    RunSpec,
    derive_seed,
    make_disturbance,
    parse_condition,
    parse_controllers,
    session_order,
    shipped_study,
)

__all__ = [
    "REPORT_KEYS",
    "SESSIONS",
    "STUDIES",
    "SWEEP_KEYS",
    "ReportSpec",
    "Sweep",
    "SweepFileError",
    "condition_name",
    "load_study",
    "load_sweep",
    "parse_sweep",
    "plan_study",
    "plan_sweep",
    "run_study",
    "run_sweep",
    "study_command",
    "with_overrides",
]

#: Keys a sweep file may hold.
SWEEP_KEYS: tuple[str, ...] = ("name", "description", "scenarios", "controllers", "alphas", "delays",
                               "visual_delays", "drifts", "drift_models", "conditions", "seeds", "operators",
                               "session", "seed_base", "replicates", "save_paths", "report")
#: The grid's keys (a file with ``conditions`` has none of them).
GRID_KEYS: tuple[str, ...] = ("delays", "visual_delays", "drifts", "drift_models")
#: Keys of one ``operators`` group.
GROUP_KEYS: tuple[str, ...] = ("count", "scenario")
#: Values of ``session``: each run its own session, or an operator's runs in a seeded random order.
SESSIONS: tuple[str, ...] = ("none", "shuffled")

#: Keys of the ``report`` section.
REPORT_KEYS: tuple[str, ...] = ("title", "stem", "reference", "paired", "tables", "plots", "box_metrics")
#: Tables and plots the report can write (see :mod:`bsc_qp.study.sweep_report`).
TABLES: tuple[str, ...] = ("paired", "pooled", "cells", "faults", "clearance")
PLOTS: tuple[str, ...] = ("box", "faults", "clearance")
#: Largest seed count or index, and largest replicate count (a sweep is a grid, not a search).
MAX_SEEDS = 100_000
MAX_REPLICATES = 1000


class SweepFileError(ConfigurationError):
    """A sweep file holds an unknown key, a value of the wrong type or a bad value.

    The message reads ``<file>: <key>=<value> is invalid: <requirement>``.
    """

    def __init__(self, source: str, key: str, value: Any, requirement: str) -> None:
        self.source = source
        text = repr(value)
        super().__init__(f"{source}: {key}", value if len(text) <= 80 else text[:77] + "...", requirement)


@dataclass(frozen=True)
class ReportSpec:
    """What the report of a sweep writes.

    Attributes:
        title: First heading of the Markdown report.
        stem: File-name stem of the outputs (``<stem>.md``, ``<stem>.json``, ``<stem>_cells.csv``, PNGs).
        reference: Controller the paired table compares every other one against (default: the first).
        paired: Metrics of the paired table (a subset of ``sweep_report.PAIRED``'s names).
        tables: Markdown sections, a subset of :data:`TABLES`.
        plots: Figures, a subset of :data:`PLOTS`.
        box_metrics: Metrics of the box plot (``runs.csv`` metric columns).
    """

    title: str
    stem: str
    reference: str
    paired: tuple[str, ...]
    tables: tuple[str, ...]
    plots: tuple[str, ...]
    box_metrics: tuple[str, ...]


@dataclass(frozen=True)
class Sweep:
    """A checked sweep file (see the module docstring for the keys).

    Attributes:
        name: Study name of the runs (first input of every episode seed).
        source: Where the sweep came from (file path), for messages.
        scenarios: ``(label, reference)`` pairs; the reference is a built-in name or an absolute file path.
        controllers: Controller specs after the ``alphas`` expansion, in file order.
        delays_s: Operator-input latencies [s] (with ``conditions``: the distinct ones of the conditions).
        visual_delays_s: Visual-feedback delays [s] (idem).
        drifts_rad_per_s: Odometry drift rates [rad/s] (idem).
        drift_models: Drift models (idem).
        operators: Operator indices (the seeds).
        n_population: Operators sampled (``sample_operators(n_population, seed_base)``).
        seed_base: Base seed.
        replicates: Replications of the plan.
        save_paths: Save each run's path file.
        report: The report section.
        description: Free text.
        conditions: The named conditions (empty: the grid of ``delays_s`` x ... is the plan).
        operator_scenarios: Scenario label of each operator in :attr:`operators` (``operators`` groups); empty:
            every operator drives every scenario.
        session: ``"none"`` or ``"shuffled"`` (:data:`SESSIONS`).
    """

    name: str
    source: str
    scenarios: tuple[tuple[str, str], ...]
    controllers: tuple[str, ...]
    delays_s: tuple[float, ...]
    visual_delays_s: tuple[float, ...]
    drifts_rad_per_s: tuple[float, ...]
    drift_models: tuple[str, ...]
    operators: tuple[int, ...]
    n_population: int
    seed_base: int
    replicates: int
    save_paths: bool
    report: ReportSpec
    description: str = ""
    conditions: tuple[Condition, ...] = ()
    operator_scenarios: tuple[str, ...] = ()
    session: str = "none"

    @property
    def labels(self) -> tuple[str, ...]:
        """Scenario labels, in file order."""
        return tuple(label for label, _ in self.scenarios)

    @property
    def cells(self) -> tuple[tuple[str, Condition], ...]:
        """Every ``(scenario label, condition)`` of the plan, in plan order, with the runs' condition names."""
        if self.conditions:
            prefix = not self.operator_scenarios  # an operator drives every scenario: names must tell them apart
            return tuple((label, dataclasses.replace(c, name=f"{label}_{c.name}") if prefix else c)
                         for label in self.labels for c in self.conditions)
        return tuple(
            (label, Condition(condition_name(label, delay, drift, vis, model), delay_s=delay, visual_delay_s=vis,
                              drift_rad_per_s=drift, drift_model=model))
            for label in self.labels for model in self.drift_models for delay in self.delays_s
            for vis in self.visual_delays_s for drift in self.drifts_rad_per_s
        )

    def cells_of(self, operator: int) -> tuple[tuple[str, Condition], ...]:
        """The cells an operator drives (all of them, or those of its group's scenario), in plan order."""
        if not self.operator_scenarios:
            return self.cells
        label = self.operator_scenarios[self.operators.index(operator)]
        return tuple(cell for cell in self.cells if cell[0] == label)

    def controllers_of(self, condition: Condition) -> tuple[str, ...]:
        """The controllers a condition runs with: ``("manual",)`` for a manual condition, else :attr:`controllers`."""
        return ("manual",) if condition.manual else self.controllers

    @property
    def run_controllers(self) -> tuple[str, ...]:
        """Every controller a run of the plan uses: :attr:`controllers`, after ``manual`` when a manual condition
        runs it (tables of all the rows iterate these)."""
        manual = ("manual",) if any(c.manual for c in self.conditions) else ()
        return tuple(dict.fromkeys((*manual, *self.controllers)))

    @property
    def n_cells(self) -> int:
        """Conditions per scenario (grid cells, or the named conditions)."""
        return len(self.conditions) or (len(self.delays_s) * len(self.visual_delays_s) * len(self.drifts_rad_per_s)
                                        * len(self.drift_models))

    @property
    def n_runs(self) -> int:
        """Episodes of the whole sweep."""
        per_replicate = sum(len(self.controllers_of(c)) for op in self.operators for _, c in self.cells_of(op))
        return per_replicate * self.replicates

    def to_json(self) -> dict[str, Any]:
        """The checked sweep as plain JSON (written beside the runs as ``sweep.json``)."""
        return {
            "name": self.name, "source": self.source, "description": self.description,
            "scenarios": [list(s) for s in self.scenarios], "controllers": list(self.controllers),
            "delays": list(self.delays_s), "visual_delays": list(self.visual_delays_s),
            "drifts": list(self.drifts_rad_per_s), "drift_models": list(self.drift_models),
            "conditions": [dataclasses.asdict(c) for c in self.conditions],
            "operators": list(self.operators), "operator_scenarios": list(self.operator_scenarios),
            "n_population": self.n_population, "session": self.session, "seed_base": self.seed_base,
            "replicates": self.replicates, "save_paths": self.save_paths, "n_runs": self.n_runs,
            "report": {k: (list(v) if isinstance(v, tuple) else v) for k, v in vars(self.report).items()},
        }


def _checker(source: str) -> Checker:
    """The parameter checker of one sweep file: every problem is a :class:`SweepFileError` naming the file."""
    return Checker(functools.partial(SweepFileError, source))


def _numbers(check: Checker, key: str, value: Any, **bounds: Any) -> tuple[float, ...]:
    """A list of numbers (:meth:`Checker.numbers`) no two of which print alike (condition names use %g)."""
    out = check.numbers(key, value, **bounds)
    if len({f"{x:g}" for x in out}) != len(out):
        raise check.error(key, value, "two values print alike (condition names use %g); drop one")
    return out


def condition_name(label: str, delay_s: float, drift_rad_per_s: float, visual_delay_s: float = 0.0,
                   drift_model: str = "gyro-bias") -> str:
    """A cell's condition name (an input of its episode seed; the naming of ``bench_control``)."""
    vis = f"_v{visual_delay_s:g}" if visual_delay_s else ""
    model = "" if drift_model == "gyro-bias" else f"_{drift_model}"
    return f"{label}_d{delay_s:g}_r{drift_rad_per_s:g}{vis}{model}"


def _scenario(check: Checker, entry: Any, key: str, base_dir: Path) -> tuple[str, str]:
    """``(label, reference)`` of one scenarios entry; a file is loaded and checked now."""
    from bsc_qp.sim.scenarios import ScenarioError, list_scenarios, load_scenario  # lazy: study -> sim

    if not isinstance(entry, str) or not entry.strip():
        raise check.error(key, entry, "expected a built-in scenario name or a scenario JSON path")
    if not (entry.endswith(".json") or "/" in entry):
        if entry not in list_scenarios():
            raise check.error(key, entry, f"no such built-in scenario; built-in: {list_scenarios()} (a file path "
                            "ends in .json)")
        return entry, entry
    given = Path(entry).expanduser()
    tried = [given] if given.is_absolute() else list(dict.fromkeys(
        p.resolve() for p in (base_dir / given, Path.cwd() / given)))  # the sweep file's folder may be the cwd
    found = next((p for p in tried if p.is_file()), None)
    if found is None:
        raise check.error(key, entry, "no such file; looked in " + " and ".join(str(p) for p in tried))
    try:
        load_scenario(found)
    except ScenarioError as exc:
        raise check.error(key, entry, f"not a valid scenario: {exc}") from None
    return found.stem, str(found.resolve())


def _controllers(check: Checker, data: dict[str, Any]) -> tuple[str, ...]:
    from ..exceptions import ConfigurationError
    from ..recipes import ALPHA_LAWS, BLENDING, RECIPES, parse

    specs = check.names("controllers", data["controllers"])
    for i, spec in enumerate(specs):
        try:
            parse(spec)
        except ConfigurationError as exc:
            raise check.error(f"controllers[{i}]", spec, str(exc)) from None
    alphas = check.names("alphas", data.get("alphas", [ALPHA_LAWS[0]]), ALPHA_LAWS)
    out: list[str] = []
    for spec in specs:  # "alphas" crosses every blending spec that names no law of its own
        head, plus, aids = spec.partition("+")
        if ":" in head or head in RECIPES or head not in BLENDING:
            out.append(spec)
        else:
            out += [spec if a == ALPHA_LAWS[0] else f"{head}:{a}{plus}{aids}" for a in alphas]
    return tuple(dict.fromkeys(out))


def _seeds(check: Checker, value: Any) -> tuple[int, ...]:
    if isinstance(value, int) and not isinstance(value, bool):
        return tuple(range(check.integer("seeds", value, minimum=1, maximum=MAX_SEEDS)))
    if not isinstance(value, list):
        raise check.error("seeds", value, "expected a count (an integer >= 1) or a list of operator indices")
    return tuple(check.integer(f"seeds[{i}]", v, minimum=0, maximum=MAX_SEEDS - 1)
                 for i, v in enumerate(check.items("seeds", value, scalar_ok=False)))


def _report_spec(check: Checker, data: Any, stem: str, controllers: Sequence[str]) -> ReportSpec:
    from .store import METRIC_KEYS
    from .sweep_report import PAIRED

    rep = check.mapping("report", data, REPORT_KEYS)
    reference = rep.get("reference", controllers[0])
    if reference not in controllers:
        raise check.error("report.reference", reference, f"not one of the sweep's controllers {list(controllers)}")
    paired_names = [m for m, _, _ in PAIRED]
    paired = rep.get("paired", paired_names)
    paired = () if paired == [] else check.names("report.paired", paired, paired_names)
    tables = rep.get("tables", ["paired", "pooled", "cells"])
    tables = () if tables == [] else check.names("report.tables", tables, TABLES)
    plots = rep.get("plots", ["box"])
    plots = () if plots == [] else check.names("report.plots", plots, PLOTS)
    numeric = [k for k in METRIC_KEYS if k != "success"]
    box = check.names("report.box_metrics", rep.get("box_metrics", ["time_s", "min_clearance_m"]), numeric)
    return ReportSpec(
        title=check.text("report.title", rep.get("title", f"Sweep {stem}")),
        stem=check.text("report.stem", rep.get("stem", stem), identifier=True),
        reference=reference, paired=paired, tables=tables, plots=plots, box_metrics=box,
    )


def _groups(check: Checker, value: Any, base_dir: Path) -> tuple[tuple[tuple[str, str], ...], tuple[str, ...]]:
    """``operators`` groups: the scenarios (in group order, each once) and every operator's scenario label."""
    scenarios: dict[str, str] = {}
    of_operator: list[str] = []
    for i, group in enumerate(check.items("operators", value, scalar_ok=False, unique=False)):
        key = f"operators[{i}]"
        g = check.mapping(key, group, GROUP_KEYS)
        for k in GROUP_KEYS:
            if k not in g:
                raise check.error(f"{key}.{k}", None, "missing required key")
        count = check.integer(f"{key}.count", g["count"], minimum=0, maximum=MAX_SEEDS)
        label, ref = _scenario(check, g["scenario"], f"{key}.scenario", base_dir)
        if scenarios.setdefault(label, ref) != ref:
            raise check.error(f"{key}.scenario", g["scenario"], f"a second scenario labelled {label!r} (labels are "
                              "built-in names and file names without .json)")
        of_operator += [label] * count
    if not of_operator:
        raise check.error("operators", value, "the groups hold no operator (every count is 0)")
    if len(of_operator) > MAX_SEEDS:
        raise check.error("operators", value, f"more than {MAX_SEEDS} operators")
    return tuple(scenarios.items()), tuple(of_operator)


def _conditions(check: Checker, value: Any) -> tuple[Condition, ...]:
    from bsc_qp.sim.disturbances import DRIFT_MODELS, MAX_LATENCY_S, MAX_RATE_RAD_PER_S  # lazy: study -> sim

    out: list[Condition] = []
    for i, entry in enumerate(check.items("conditions", value, scalar_ok=False, unique=False)):
        cond = parse_condition(check, f"conditions[{i}]", entry, max_latency_s=MAX_LATENCY_S,
                               max_rate_rad_per_s=MAX_RATE_RAD_PER_S, drift_models=DRIFT_MODELS)
        if any(c.name == cond.name for c in out):
            raise check.error(f"conditions[{i}].name", cond.name, "a second condition of that name")
        out.append(cond)
    return tuple(out)


def _distinct(values: Sequence[Any]) -> tuple[Any, ...]:
    return tuple(sorted(set(values))) if all(isinstance(v, float) for v in values) else tuple(dict.fromkeys(values))


def parse_sweep(data: Any, source: str = "<sweep>", base_dir: str | Path | None = None,
                seed_base: int | None = None, stem: str = "sweep") -> Sweep:
    """Check a sweep's data (the parsed file) completely and return the :class:`Sweep`.

    Args:
        data: The file's content (a dict).
        source: Its name in messages.
        base_dir: Folder that relative scenario paths are looked up in first (then the current directory).
        seed_base: Overrides the file's ``seed_base`` (the ``--seed-base`` option).
        stem: Default ``name`` and report stem (the sweep file's name without suffix).

    Raises:
        SweepFileError: The first problem found, naming the key and the value.
    """
    from bsc_qp.sim.disturbances import DRIFT_MODELS, MAX_LATENCY_S, MAX_RATE_RAD_PER_S  # lazy: study -> sim

    check = _checker(source)
    data = check.mapping("", data, SWEEP_KEYS)
    grouped = "operators" in data
    for key in ("controllers",) if grouped else ("scenarios", "controllers", "seeds"):
        if key not in data:
            raise check.error(key, None, "missing required key")
    for key in ("scenarios", "seeds") if grouped else ():
        if key in data:
            raise check.error(key, data[key], "a file with operators groups gives each group its scenario and "
                              "count; drop this key")
    for key in GRID_KEYS if "conditions" in data else ():
        if key in data:
            raise check.error(key, data[key], "a file with named conditions gives each its disturbance; drop this key")
    base = Path(base_dir) if base_dir is not None else Path.cwd()
    operator_scenarios: tuple[str, ...] = ()
    if grouped:
        scenarios, operator_scenarios = _groups(check, data["operators"], base)
        operators = tuple(range(len(operator_scenarios)))
    else:
        scenarios = tuple(_scenario(check, s, f"scenarios[{i}]", base)
                          for i, s in enumerate(check.items("scenarios", data["scenarios"])))
        labels = [label for label, _ in scenarios]
        for i, label in enumerate(labels):
            if labels.index(label) != i:
                raise check.error(f"scenarios[{i}]", data["scenarios"][i], f"a second scenario labelled {label!r} "
                                  "(labels are built-in names and file names without .json)")
        operators = _seeds(check, data["seeds"])
    controllers = _controllers(check, data)
    conditions = _conditions(check, data["conditions"]) if "conditions" in data else ()
    if conditions:
        delays = _distinct([c.delay_s for c in conditions])
        visual = _distinct([c.visual_delay_s for c in conditions])
        drifts = _distinct([c.drift_rad_per_s for c in conditions])
        models = _distinct([c.drift_model for c in conditions])
    else:
        delays = _numbers(check, "delays", data.get("delays", [0.0]), minimum=0.0, maximum=MAX_LATENCY_S, unit="s")
        visual = _numbers(check, "visual_delays", data.get("visual_delays", [0.0]), minimum=0.0,
                          maximum=MAX_LATENCY_S, unit="s")
        drifts = _numbers(check, "drifts", data.get("drifts", [0.0]), magnitude=MAX_RATE_RAD_PER_S, unit="rad/s")
        models = check.names("drift_models", data.get("drift_models", ["gyro-bias"]), DRIFT_MODELS)
    given = data.get("seed_base", 0) if seed_base is None else seed_base
    base_seed = check.integer("seed_base" if seed_base is None else "--seed-base", given, minimum=0, maximum=2**63 - 1)
    save_paths = check.flag("save_paths", data.get("save_paths", False))
    name = check.text("name", data.get("name", stem), identifier=True)
    return Sweep(
        name=name,
        source=source,
        scenarios=scenarios,
        controllers=controllers,
        delays_s=delays,
        visual_delays_s=visual,
        drifts_rad_per_s=drifts,
        drift_models=models,
        operators=operators,
        n_population=max(operators) + 1,
        seed_base=base_seed,
        replicates=check.integer("replicates", data.get("replicates", 1), minimum=1, maximum=MAX_REPLICATES),
        save_paths=save_paths,
        report=_report_spec(check, data.get("report", {}), stem, controllers),
        description=check.text("description", data.get("description", ""), empty=True),
        conditions=conditions,
        operator_scenarios=operator_scenarios,
        session=check.text("session", data.get("session", "none"), choices=SESSIONS),
    )


def _read(path: Path, check: Checker) -> Any:
    """The parsed content of a sweep file (JSON; YAML with PyYAML)."""
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise check.error("<file>", str(path), f"cannot read: {exc}") from None
    if path.suffix.lower() in (".yaml", ".yml"):
        try:
            import yaml
        except ImportError:
            raise check.error("<file>", str(path), "a YAML sweep needs PyYAML (pip install pyyaml, or the 'ros' "
                              "extra); or write it as JSON") from None
        try:
            return yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise check.error("<file>", str(path), f"not valid YAML: {exc}") from None
    try:
        return json.loads(text)
    except (json.JSONDecodeError, RecursionError, ValueError) as exc:
        raise check.error("<file>", str(path), f"not valid JSON: {exc}") from None


def _rescaled(counts: Sequence[int], total: int) -> list[int]:
    """``counts`` scaled to sum to ``total`` (largest remainder; a tie goes to the earlier group)."""
    whole = sum(counts)
    exact = [c * total / whole for c in counts]
    out = [math.floor(x) for x in exact]
    by_remainder = sorted(range(len(counts)), key=lambda i: (-(exact[i] - out[i]), i))
    for i in by_remainder[: total - sum(out)]:
        out[i] += 1
    return out


def with_overrides(data: Any, *, controllers: Sequence[str] | None = None, n_operators: int | None = None,
                   seed: int | None = None, replicates: int | None = None,
                   drift_model: str | None = None) -> dict[str, Any]:
    """A sweep file's data with the ``bsc-qp study`` options put in place of its keys (None: keep the file's).

    Args:
        data: The parsed file (a dict; not changed).
        controllers: ``controllers``.
        n_operators: The number of operators: ``seeds`` becomes the count, or the ``operators`` groups' counts are
            rescaled to sum to it (largest remainder, a tie to the earlier group: 14 = 7 + 7 gives 3 + 3 for 6
            and 3 + 2 for 5, as the paper's dynamic study split its volunteers).
        seed: ``seed_base``.
        replicates: ``replicates``.
        drift_model: Every condition's ``drift_model`` (a grid: ``drift_models`` = ``[drift_model]``).

    Returns:
        The changed copy; check it with :func:`parse_sweep`.

    Raises:
        ValueError: ``data`` is not a mapping, ``n_operators`` is not an integer >= 1, or an unknown ``drift_model``
            (listed).
    """
    if not isinstance(data, dict):
        raise ValueError(f"a sweep file's data must be an object (a mapping), got {type(data).__name__}")
    out = json.loads(json.dumps(data))  # a deep copy of plain JSON
    if controllers is not None:
        out["controllers"] = list(controllers)
    if n_operators is not None:
        from .._checks import integer

        total = integer("--operators", n_operators, minimum=1, maximum=MAX_SEEDS)
        groups = out.get("operators")
        counts = [g.get("count") for g in groups] if isinstance(groups, list) and all(
            isinstance(g, dict) for g in groups) else None
        if counts and all(isinstance(c, int) and not isinstance(c, bool) and c >= 0 for c in counts) and sum(counts):
            for g, c in zip(groups, _rescaled(counts, total), strict=True):
                g["count"] = c
        else:
            out["seeds"] = total
    if seed is not None:
        out["seed_base"] = seed
    if replicates is not None:
        out["replicates"] = replicates
    if drift_model is not None:
        from bsc_qp.sim.disturbances import DRIFT_MODELS  # lazy: study -> sim dependency

        if drift_model not in DRIFT_MODELS:
            raise ValueError(f"unknown drift model {drift_model!r}; choose from {list(DRIFT_MODELS)}")
        if isinstance(out.get("conditions"), list):
            for c in out["conditions"]:
                if isinstance(c, dict):
                    c["drift_model"] = drift_model
        else:
            out["drift_models"] = [drift_model]
    return out


def load_sweep(path: str | Path, seed_base: int | None = None, **overrides: Any) -> Sweep:
    """Read and check a sweep file (``.json``; ``.yaml`` / ``.yml`` with PyYAML installed).

    Args:
        path: The file.
        seed_base: Overrides the file's ``seed_base`` (``--seed-base``).
        **overrides: :func:`with_overrides`'s keywords, put in place of the file's keys before the check.

    Raises:
        SweepFileError: Unreadable file, bad JSON / YAML, or any bad key or value (named).
    """
    p = Path(path)
    data = _read(p, _checker(str(path)))
    if overrides and any(v is not None for v in overrides.values()):
        data = with_overrides(data, **overrides)
    return parse_sweep(data, str(path), p.resolve().parent, seed_base, stem=p.stem)


def load_study(study: str, **overrides: Any) -> Sweep:
    """The shipped sweep file of a study (``bsc_qp/study/studies/<study>.json``), with :func:`with_overrides`.

    Raises:
        ValueError: No such study (the shipped ones are listed), or a bad override (named, as a
            :class:`SweepFileError`).
    """
    return load_sweep(shipped_study(study), **overrides)


def plan_study(study: str, controllers: Sequence[str] | None = None, n_operators: int | None = None,
               seed: int | None = None, operators_fn: Callable[[int, int], Sequence[Any]] | None = None,
               replicates: int | None = None, drift_model: str | None = None) -> list[RunSpec]:
    """The runs of a shipped study (:func:`load_study` then :func:`plan_sweep`); None keeps the file's value.

    Args:
        study: ``"validation"`` (paper Sec. IV) or ``"dynamic"`` (paper Sec. V), see :data:`STUDIES`.
        controllers: BSC controllers every non-manual condition runs with.
        n_operators: Simulated operators (the files: 12; 14 = 7 in ``construction`` + 7 in ``lab``).
        seed: Study seed (``seed_base``).
        operators_fn: ``sample_operators`` replacement (tests).
        replicates: Replications (same operators, new run seeds and session orders).
        drift_model: Odometry drift model of every condition. The run seeds do not depend on it, so two drift
            models are compared on paired runs.

    Returns:
        Run specs, e.g. ``replicates * n_operators * (1 + 7 * len(controllers))`` for the validation study.

    Raises:
        ValueError: Unknown study, controller (:func:`~bsc_qp.study.design.parse_controllers`) or drift model,
            ``replicates < 1``.
    """
    ctrls = None if controllers is None else parse_controllers(controllers)
    sweep = load_study(study, controllers=ctrls, n_operators=n_operators, seed=seed, replicates=replicates,
                       drift_model=drift_model)
    return plan_sweep(sweep, operators_fn)


def _session_effects(population: Sequence[Any], seed: int) -> list[Any]:
    """Learning, fatigue and run-to-run variability per operator (:mod:`bsc_qp.sim.population`);
    None for stand-in operators that are not ``OperatorParams`` (test fakes)."""
    from bsc_qp.sim.operators import OperatorParams  # lazy: study -> sim dependency
    from bsc_qp.sim.population import sample_session_effects

    effects = sample_session_effects(len(population), seed)
    return [e if isinstance(p, OperatorParams) else None for p, e in zip(population, effects, strict=True)]


def _run_operator(params: Any, effects: Any, position: int, n_runs: int, run_seed: int) -> Any:
    """The operator's traits on the run at 1-based session ``position`` of ``n_runs`` (same for every controller)."""
    if effects is None:
        return params
    from bsc_qp.sim.population import session_operator

    return session_operator(params, effects, position - 1, n_runs, run_seed)


def _slots(sweep: Sweep, replicate: int) -> Iterator[tuple[int, str, Condition, int, int]]:
    """``(operator, scenario label, condition, order, session length)`` of every run of one replicate, in plan
    order (order 0 and length 1: no session)."""
    if sweep.session == "shuffled":
        for op in sweep.operators:
            mine = sweep.cells_of(op)
            order = session_order(sweep.name, sweep.seed_base, op, len(mine), replicate)
            for (label, cond), position in zip(mine, order, strict=True):
                yield op, label, cond, position, len(mine)
        return
    for label, cond in sweep.cells:
        for op in sweep.operators:
            if not sweep.operator_scenarios or sweep.operator_scenarios[sweep.operators.index(op)] == label:
                yield op, label, cond, 0, 1


def plan_sweep(sweep: Sweep, operators_fn: Callable[[int, int], Sequence[Any]] | None = None) -> list[RunSpec]:
    """Every run of the sweep, in plan order (the module docstring): the one planner of studies and sweeps.

    Args:
        sweep: The sweep.
        operators_fn: ``sample_operators`` replacement (tests); default the simulator's.

    Returns:
        :attr:`Sweep.n_runs` run specs; runs differing only in the controller share their seed.
    """
    sample = operators_fn
    if sample is None:
        from bsc_qp.sim.operators import sample_operators  # lazy: study -> sim dependency

        sample = sample_operators
    population = list(sample(sweep.n_population, sweep.seed_base))
    effects = _session_effects(population, sweep.seed_base)
    specs: list[RunSpec] = []
    for rep in range(sweep.replicates):
        for op, label, cond, order, n in _slots(sweep, rep):
            seed = derive_seed(sweep.name, sweep.seed_base, op, cond.name, rep)
            person = _run_operator(population[op], effects[op], max(order, 1), n, seed)
            specs += [RunSpec(sweep.name, op, label, cond, ctrl, seed, order, person, rep)
                      for ctrl in sweep.controllers_of(cond)]
    return specs


class ScenarioEpisode:
    """Episode function that hands file scenarios to the simulator as loaded objects (picklable).

    ``runs.csv`` names a file scenario by its label; the worker gets the :class:`Scenario`
    itself, so no worker needs the file (a remote one neither).
    """

    def __init__(self, scenarios: Mapping[str, Any], episode_fn: Callable[..., Any] | None = None) -> None:
        self.scenarios = dict(scenarios)
        self.episode_fn = episode_fn

    def __call__(self, scenario: str, controller: str, **kwargs: Any) -> Any:
        fn = self.episode_fn
        if fn is None:
            from bsc_qp.sim.runner import run_episode  # lazy: study -> sim dependency

            fn = run_episode
        return fn(self.scenarios.get(scenario, scenario), controller, **kwargs)


def _episode_fn(sweep: Sweep, episode_fn: Callable[..., Any] | None) -> Callable[..., Any] | None:
    files = {label: ref for label, ref in sweep.scenarios if label != ref}
    if not files:
        return episode_fn  # built-ins only: exactly the studies' path
    from bsc_qp.sim.scenarios import load_scenario  # lazy: study -> sim dependency

    return ScenarioEpisode({label: load_scenario(ref) for label, ref in files.items()}, episode_fn)


def _metadata_seed(runs_dir: Path, sweep: Sweep, study: bool) -> Any:
    """The seed base the folder's metadata file records for this sweep's runs (None: none recorded)."""
    path = runs_dir / ("operators.json" if study else "sweep.json")
    try:
        meta = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if study:
        entry = meta.get(sweep.name) if isinstance(meta, dict) else None
        return entry.get("seed") if isinstance(entry, dict) else None
    return meta.get("seed_base") if isinstance(meta, dict) else None


def _check_store(sweep: Sweep, runs_dir: Path, specs: Sequence[RunSpec], study: bool) -> None:
    """Refuse a folder whose runs would mix with these: another sweep's (a sweep folder is one sweep's, named by its
    ``sweep.json``; a study folder has none), or this study's made with another seed or drift model (the rows would
    break the pairing, and the resume key would take one run for another)."""
    from .store import read_rows

    meta, csv = runs_dir / "sweep.json", runs_dir / "runs.csv"
    if meta.is_file():
        try:
            old = json.loads(meta.read_text())
        except (OSError, ValueError):
            old = {}
        owner = old.get("name") if isinstance(old, dict) else None
        if study:
            raise ConfigurationError("--out", str(runs_dir), f"{runs_dir} holds the runs of the sweep {owner!r} (its "
                                     "sweep.json); use another --out folder")
        if owner != sweep.name:
            raise ConfigurationError("--out", str(runs_dir), f"{runs_dir} holds the runs of another sweep, "
                                     f"{owner!r} (its sweep.json); use another --out folder")
    elif csv.is_file() and not study:
        raise ConfigurationError("--out", str(runs_dir), f"{csv} holds runs but no sweep.json (a study folder?); use "
                                 "another --out folder")
    rows = [r for r in read_rows(csv) if r["study"] == sweep.name and r["source"] == "sim"]
    planned = {(s.replicate, s.operator, s.condition.name): s.seed for s in specs}
    clash = [r for r in rows if planned.get((r["replicate"], r["operator"], r["condition"]), r["seed"]) != r["seed"]]
    if clash:
        old_seed = _metadata_seed(runs_dir, sweep, study)
        was = f" (seed base {old_seed}, not {sweep.seed_base})" if old_seed is not None else ""
        raise ConfigurationError("--seed" if study else "--seed-base", sweep.seed_base,
                                 f"{csv} already holds {len(clash)} {sweep.name} runs made with another study seed"
                                 f"{was}; use another --out folder")
    models = {s.condition.drift_model for s in specs}
    other = sorted({str(r["drift_model"]) for r in rows} - models)
    if other:
        raise ConfigurationError("--drift-model", ", ".join(sorted(models)),
                                 f"{csv} already holds {sweep.name} runs made with drift model {', '.join(other)}; "
                                 "use another --out folder")


def _operator_record(params: Any) -> Any:
    if params is None:
        return None
    if dataclasses.is_dataclass(params) and not isinstance(params, type):
        return dataclasses.asdict(params)
    return repr(params)


def _write_metadata(out: Path, sweep: Sweep, specs: Sequence[RunSpec], command: str, study: bool) -> None:
    """The folder's metadata file: a study's entry in ``operators.json`` (seed, each operator's parameters on its
    first run, the command that plans the runs), or a sweep's ``sweep.json`` (the checked sweep); both record the
    :func:`~bsc_qp.study.store.environment` the runs are made in."""
    from .store import environment, write_json_atomic

    if not study:
        write_json_atomic(out / "sweep.json", {**sweep.to_json(), "environment": environment()})
        return
    path = out / "operators.json"
    everything = json.loads(path.read_text()) if path.exists() else {}
    first: dict[int, Any] = {}
    for s in specs:
        first.setdefault(s.operator, _operator_record(s.operator_params))
    everything[sweep.name] = {"seed": sweep.seed_base, "operators": [first[k] for k in sorted(first)],
                              "environment": environment()}
    if command:
        everything[sweep.name]["command"] = command
    write_json_atomic(path, everything)


def run_sweep(
    sweep: Sweep,
    runs_dir: str | Path,
    *,
    report_dir: str | Path | None = None,
    jobs: int = 1,
    progress: bool = False,
    episode_fn: Callable[..., Any] | None = None,
    operators_fn: Callable[[int, int], Sequence[Any]] | None = None,
    retry_errors: bool = False,
    report_only: bool = False,
    command: str = "",
    figures: bool = True,
    executor: str | Any = "local",
    report: str | None = "sweep",
) -> dict[str, Any]:
    """The one pipeline of sweeps and studies: plan, check the folder, write its metadata, run the episodes not yet
    in ``runs_dir/runs.csv`` (resume), report.

    Args:
        sweep: The sweep.
        runs_dir: Resumable store (``runs.csv``, the metadata file, ``runs/`` when ``save_paths``).
        report_dir: Folder of the sweep report's files (default ``runs_dir``).
        jobs: Worker processes (:func:`bsc_qp.study.runner.execute_runs`).
        progress: Progress bar on stderr.
        episode_fn: ``run_episode`` replacement (tests).
        operators_fn: ``sample_operators`` replacement (tests).
        retry_errors: Redo runs recorded with an error.
        report_only: Run nothing; report the runs already in the store.
        command: The command line: quoted in the sweep report, recorded in a study's ``operators.json``.
        figures: Write the report's PNGs.
        executor: Where the episodes run: ``"local"`` (``jobs`` processes), ``"dask://HOST:PORT"`` or an
            :class:`~bsc_qp.study.executors.Executor` (:func:`bsc_qp.study.runner.execute_runs`).
        report: ``"sweep"``: a sweep folder (``sweep.json``; :mod:`bsc_qp.study.sweep_report`); ``"study"``: a
            study folder (``operators.json``; ``bsc-qp report``'s :func:`bsc_qp.study.rebuild.write_report`);
            None: a study folder without the report.

    Returns:
        The sweep report's summary, or for a study folder ``{"counts": ...}`` (``counts``: ``execute_runs``'s
        counts, or only ``planned`` for ``report_only``).

    Raises:
        ConfigurationError: ``runs_dir`` holds another sweep's runs (or, for a sweep, runs without a
            ``sweep.json``; for a study, a sweep), or this sweep's made with another seed base or drift model.
    """
    from .runner import execute_runs
    from .store import read_rows

    if report not in ("sweep", "study", None):
        raise ValueError(f"report={report!r}: choose 'sweep', 'study' or None")
    study = report != "sweep"
    out = Path(runs_dir)
    specs = plan_sweep(sweep, operators_fn)
    for spec in {s.condition.name: s for s in specs}.values():
        make_disturbance(spec.condition)  # a bad cell fails now, not in every worker
    _check_store(sweep, out, specs, study)
    wall_s: float | None = None
    n_done: int | None = None
    if report_only:
        if not (out / "runs.csv").is_file():
            raise ConfigurationError("--report-only", str(out), "no runs.csv there to report")
        counts: dict[str, int] = {"planned": len(specs)}
    else:
        out.mkdir(parents=True, exist_ok=True)
        _write_metadata(out, sweep, specs, command, study)
        n_reps = len({s.replicate for s in specs})
        desc = f"{sweep.name} runs" + (f" ({n_reps} replicates)" if n_reps > 1 else "")
        t0 = time.perf_counter()
        counts = execute_runs(specs, out, episode_fn=_episode_fn(sweep, episode_fn), jobs=jobs, progress=progress,
                              retry_errors=retry_errors, save_paths=sweep.save_paths or study, desc=desc,
                              executor=executor)
        wall_s = time.perf_counter() - t0
        n_done = counts["done"]
    if study:
        if report is not None:
            from .rebuild import write_report

            write_report(out, figures=figures)
        return {"counts": counts}
    from .sweep_report import write_sweep_report

    keys = {s.key for s in specs}
    rows = [r for r in read_rows(out / "runs.csv")
            if (r["study"], r["operator"], r["condition"], r["controller"], r["seed"]) in keys]
    return write_sweep_report(sweep, rows, Path(report_dir) if report_dir is not None else out, wall_s=wall_s,
                              n_done=n_done, jobs=jobs, command=command, figures=figures, counts=counts,
                              executor=_where(executor))


def study_command(study: str, out: str | os.PathLike[str], controllers: Sequence[str], n_operators: int | None,
                  seed: int, replicates: int, drift_model: str | None) -> str:
    """The ``bsc-qp study`` command that plans exactly these runs into ``out`` (every option spelled out).

    Same seeds give the same bits, so the command rebuilds the folder's ``runs.csv`` rows (wall times aside)
    and the per-run path files under ``runs/``, which are not kept in git. ``--jobs`` and ``--executor`` do
    not change a run, so they are left out.
    """
    import shlex

    parts = ["bsc-qp", "study", study, "--controllers", ",".join(controllers)]
    if n_operators is not None:
        parts += ["--operators", str(n_operators)]
    parts += ["--seed", str(seed), "--replicates", str(replicates)]
    if drift_model is not None:
        parts += ["--drift-model", drift_model]
    parts += ["--out", Path(out).as_posix()]
    return shlex.join(parts)


def run_study(
    study: str,
    out_dir: str | os.PathLike[str],
    *,
    controllers: Sequence[str] | None = None,
    n_operators: int | None = None,
    seed: int | None = None,
    jobs: int = 1,
    progress: bool = False,
    episode_fn: Callable[..., Any] | None = None,
    executor: str | Any = "local",
    operators_fn: Callable[[int, int], Sequence[Any]] | None = None,
    retry_errors: bool = False,
    report: bool = True,
    replicates: int | None = None,
    drift_model: str | None = None,
) -> dict[str, int]:
    """Plan, execute (resuming) and report a shipped study: its file (:func:`load_study`) with these overrides, run
    by :func:`run_sweep` into a study folder.

    Args:
        study: ``"validation"`` (paper Sec. IV) or ``"dynamic"`` (paper Sec. V).
        out_dir: Output folder; a rerun into the same folder skips finished runs.
        controllers: BSC controllers (recipe specs; default the file's ``qp``, ``linear``, ``linear-angular``).
        n_operators: Simulated operators; default the file's 12 / 14.
        seed: Study seed (operators, run seeds, condition orders derive from it); default the file's 0.
        jobs: Worker processes.
        progress: tqdm progress bar on stderr.
        episode_fn: ``run_episode`` replacement (tests); default the simulator's.
        executor: Where the runs execute: ``"local"`` (``jobs`` processes) or ``"dask://HOST:PORT"``
            (:func:`~bsc_qp.study.runner.execute_runs`).
        operators_fn: ``sample_operators`` replacement (tests); default the simulator's.
        retry_errors: Redo runs that were recorded with an error.
        report: Write ``summary.json``, ``report.md`` and the figures afterwards.
        replicates: Independent replications (same operators, new run seeds, see :mod:`bsc_qp.study.design`);
            default the file's 1. A folder run with fewer replicates is extended (its runs are skipped).
        drift_model: Odometry drift model of every condition (default the file's, gyro-bias).

    Returns:
        Counts from :func:`~bsc_qp.study.runner.execute_runs`.

    Raises:
        ValueError: Unknown study, controller or drift model, ``replicates < 1``, or ``out_dir``
            holds runs of this study made with another seed or drift model, or a sweep.
    """
    from .executors import make_executor

    ctrls = None if controllers is None else parse_controllers(controllers)
    sweep = load_study(study, controllers=ctrls, n_operators=n_operators, seed=seed, replicates=replicates,
                       drift_model=drift_model)
    command = ""
    if episode_fn is None and operators_fn is None:  # the simulator's own episodes: a command rebuilds them
        command = study_command(study, out_dir, sweep.controllers, n_operators, sweep.seed_base, sweep.replicates,
                                drift_model)
    engine, owned = make_executor(executor, jobs)  # a bad name fails before any file is written
    try:
        return run_sweep(sweep, Path(out_dir), progress=progress, episode_fn=episode_fn, operators_fn=operators_fn,
                         retry_errors=retry_errors, command=command, executor=engine,
                         report="study" if report else None)["counts"]
    finally:
        if owned:
            engine.close()


def _where(executor: Any) -> str:
    """``"local"`` or the cluster's ``dask://HOST:PORT`` (for the report)."""
    if isinstance(executor, str):
        return executor
    address = getattr(executor, "address", None)
    if isinstance(address, str):
        return address.replace("tcp://", "dask://")
    return "local" if type(executor).__name__ == "LocalExecutor" else type(executor).__name__
