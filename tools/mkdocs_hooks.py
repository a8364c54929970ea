"""MkDocs hooks of the docs site (``mkdocs.yml``): the pages that are generated, not written.

* **API reference**: one page per package group (core, simulator, studies, robot and bags, browser kit),
  one section per public module, rendered by mkdocstrings from the docstrings. Modules are found by walking
  ``bsc_qp/`` (private ``_*`` modules and the command line are left out), so a renamed module needs no edit here.
* **Results**: ``results/index.md`` (also committed, so that it reads on the repository's web page; a test
  checks it is current, ``python tools/mkdocs_hooks.py`` rewrites it) is built from the committed study
  folders (``docs/results/*/``: their ``runs.csv`` and the command recorded in ``operators.json``) and sweep
  and benchmark results
  (``benchmarks/results/``: each file's recorded ``command``); the sweeps' and benchmarks' Markdown reports and
  figures are added under ``results/benchmarks/``. Every table names the command that made it.
* **Result tables in the hand-written pages**: a line ``<!-- results: NAME -->`` in a page expands, at build time,
  to :data:`TABLES` ``[NAME]``: a table read from one committed file under ``benchmarks/results`` and a "Made by
  `command`" line with the command that file records (a file without one raises :class:`MissingCommand`). The
  pages type no measured number of their own (``tests/test_docs.py`` checks it).

Nothing here runs an episode; the numbers come from committed files only.
"""

from __future__ import annotations

import csv
import json
import re
import statistics
from pathlib import Path
from typing import Any

from mkdocs.structure.files import File, Files

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "bsc_qp"
STUDIES = ROOT / "docs" / "results"
BENCH = ROOT / "benchmarks" / "results"

#: API page -> (title, module prefixes it holds); the first matching prefix wins, "" is the core.
API_PAGES: dict[str, tuple[str, tuple[str, ...]]] = {
    "sim": ("Simulator (bsc_qp.sim)", ("bsc_qp.sim",)),
    "study": ("Studies and sweeps (bsc_qp.study)", ("bsc_qp.study",)),
    "robot": ("Robot: ROS and bags (bsc_qp.ros, bsc_qp.bags)", ("bsc_qp.ros", "bsc_qp.bags")),
    "drive": ("Browser kit (bsc_qp.drive)", ("bsc_qp.drive",)),
    "core": ("Core (bsc_qp)", ("bsc_qp",)),
}


def public_modules() -> list[str]:
    """Dotted names of the public modules of ``bsc_qp`` (no ``_private`` part, no ``cli``, no ``__main__``)."""
    names = []
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = list(path.relative_to(ROOT).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        if any(p.startswith("_") for p in parts) or "cli" in parts:
            continue
        names.append(".".join(parts))
    return names


def api_pages() -> dict[str, str]:
    """``api/<page>.md`` -> its Markdown."""
    groups: dict[str, list[str]] = {page: [] for page in API_PAGES}
    for mod in public_modules():
        for page, (_, prefixes) in API_PAGES.items():
            if any(mod == p or mod.startswith(p + ".") for p in prefixes):
                groups[page].append(mod)
                break
    pages = {}
    index = ["# API reference", "", "Rendered from the docstrings (units in brackets). The core imports no "
             "simulator, plotting or GUI.", ""]
    for page, mods in groups.items():
        title = API_PAGES[page][0]
        body = [f"# {title}", ""]
        for mod in mods:
            # a package page shows its own docstring only; its modules follow as their own sections
            members = "false" if (PACKAGE.parent / mod.replace(".", "/") / "__init__.py").is_file() else "true"
            body += [f"::: {mod}", "    options:", f"      members: {members}" if members == "false" else
                     "      show_submodules: false", ""]
        pages[f"api/{page}.md"] = "\n".join(body)
        index.append(f"- [{title}]({page}.md): " + ", ".join(f"`{m}`" for m in mods))
    pages["api/index.md"] = "\n".join(index) + "\n"
    return pages


def _f(value: Any, spec: str = ".1f") -> str:
    try:
        return format(float(value), spec)
    except (TypeError, ValueError):
        return "-"


def _study_command(folder: Path) -> str | None:
    path = folder / "operators.json"
    if not path.is_file():
        return None
    commands = [v.get("command") for v in json.loads(path.read_text()).values() if isinstance(v, dict)]
    return "; ".join(c for c in commands if c) or None


def _relabels(folder: Path) -> dict[str, str]:
    """Controller labels of the folder's rows that today's command spells otherwise (``operators.json``)."""
    path = folder / "operators.json"
    out: dict[str, str] = {}
    if path.is_file():
        for v in json.loads(path.read_text()).values():
            if isinstance(v, dict):
                out.update(v.get("labels", {}))
    return out


def _study_table(folder: Path) -> list[str]:
    """Per controller and scenario: runs, finished, robot-at-fault collisions, runs without a stall, median time."""
    with (folder / "runs.csv").open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    cells: dict[tuple[str, str], list[dict[str, str]]] = {}
    for r in rows:
        cells.setdefault((r["controller"], r["scenario"]), []).append(r)
    out = ["| controller | scenario | runs | finished | robot-at-fault collisions | no stall | median time [s] |",
           "|---|---|---|---|---|---|---|"]
    for (ctrl, scen), rs in sorted(cells.items()):
        ok = [r for r in rs if not r.get("error")]
        done = sum(r["success"] == "True" for r in ok)
        faults = sum(int(float(r["robot_at_fault_collisions"])) for r in ok)
        no_stall = sum(float(r["stalled_s"]) == 0.0 for r in ok if r.get("stalled_s") not in ("", None))
        times = [float(r["time_s"]) for r in ok]
        med = statistics.median(times) if times else float("nan")
        out.append(f"| `{ctrl}` | {scen} | {len(rs)} | {done}/{len(rs)} | {faults} | {no_stall}/{len(ok)} | "
                   f"{_f(med)} |")
    return out


def _recorded(data: Any) -> dict[str, Any]:
    """What a benchmark JSON records about its making: ``command``, ``labels``, ``note`` (top level or ``meta``)."""
    out: dict[str, Any] = {}
    if isinstance(data, dict):
        for where in (data.get("meta"), data):
            if isinstance(where, dict):
                out.update({k: where[k] for k in ("command", "labels", "note") if where.get(k)})
    return out


def _bench_entries() -> list[tuple[str, str, str | None]]:
    """(path under benchmarks/results, title, recorded command or None) of every committed result."""
    entries = []
    for path in sorted(BENCH.rglob("*")):
        rel = path.relative_to(BENCH).as_posix()
        if path.suffix == ".md":
            text = path.read_text()
            title = text.splitlines()[0].lstrip("# ").strip() if text else rel
            command = None
            for marker in ("Command: `", "Made by `"):
                if marker in text:
                    command = text.split(marker, 1)[1].split("`", 1)[0]
                    break
            entries.append((rel, title, command))
        elif path.suffix == ".json" and path.name != "sweep.json":
            entries.append((rel, rel, _recorded(json.loads(path.read_text())).get("command")))
    return entries


def results_index(site: bool = True) -> str:
    """``results/index.md``: every committed result with the command that made it.

    Args:
        site: Links for the built site (the benchmarks' pages are copied under ``results/benchmarks/``);
            False: for the committed copy read in the repository (links to ``benchmarks/results/``).
    """
    bench_link = "benchmarks/" if site else "../../benchmarks/results/"
    lines = ["# Results", "",
             "Every number on this site comes from a committed file and is shown here, once, with the command that "
             "regenerates it. Study folders keep `runs.csv`, `summary.json`, `report.md` and figures; the per-run "
             "path files are not in git: the command rebuilds them bit for bit (same seeds, same rows but the "
             "wall times), and `bsc-qp report DIR` then redraws every figure. This page is rebuilt from those files "
             "on every `mkdocs build` (`tools/mkdocs_hooks.py`; `python tools/mkdocs_hooks.py` rewrites the "
             "committed copy).", "",
             "## Simulated studies", ""]
    for folder in sorted(p for p in STUDIES.iterdir() if (p / "runs.csv").is_file()):
        command = _study_command(folder)
        lines += [f"### {folder.name}", "",
                  f"[Full report]({folder.name}/report.md) (the paper's tests, replication rates, figures). "
                  + (f"Made by `{command}`." if command else "Command not recorded."), ""]
        lines += _study_table(folder)
        relabel = _relabels(folder)
        if relabel:
            lines += ["", "Labels: " + "; ".join(f"`{old}` here is today's `{new}` (named before the recipes, "
                                                  "`bsc_qp.recipes`; the command names it so)"
                                                  for old, new in relabel.items()) + "."]
        lines += ["", "A stall is a 3 s window within 0.1 m (`bsc_qp.sim.metrics`); finished = reached the goal "
                  "within the scenario's time limit; the time of a run that did not finish is the limit.", ""]
    if (STUDIES / "arbitration.md").is_file():
        lines += ["## Arbitration evidence", "", "[The adaptive law against the paper's and every baseline]"
                  "(arbitration.md): tables built by `benchmarks/arbitration_evidence.py` from the study folders "
                  "above and the sweeps below (its first line names the command).", ""]
    lines += ["## Sweeps and benchmarks (`benchmarks/results/`)", "",
              "The command is the one the file records (each benchmark script writes its own command line into its "
              "output); labels the file spells otherwise than today's recipes, and notes, are the file's own.", "",
              "| result | made by |", "|---|---|"]
    for rel, title, command in _bench_entries():
        link = f"[{title}]({bench_link}{rel})" if rel.endswith(".md") else f"`benchmarks/results/{rel}`"
        made = f"`{command}`" if command else "command not recorded in the file"
        if rel.endswith(".json"):
            rec = _recorded(json.loads((BENCH / rel).read_text()))
            made += "".join(f"; `{old}` here is today's `{new}`" for old, new in rec.get("labels", {}).items())
            made += f"; {rec['note']}" if rec.get("note") else ""
        lines.append(f"| {link} | {made} |")
    return "\n".join(lines) + "\n"


# -- result tables in the hand-written pages: `<!-- results: NAME -->` expands to TABLES[NAME]() ----------------

#: A marker a hand-written page puts where a generated table goes (its own line).
MARKER = re.compile(r"^<!-- results: ([a-z0-9-]+) -->$", re.M)


class MissingCommand(ValueError):
    """A result file that a page's table comes from records no command: the table would not say what made it."""


def _load(rel: str) -> tuple[dict[str, Any], str]:
    """A benchmark JSON under benchmarks/results and the command it records (MissingCommand without one)."""
    data = json.loads((BENCH / rel).read_text())
    command = _recorded(data).get("command")
    if not command:
        raise MissingCommand(f"benchmarks/results/{rel} records no command")
    return data, command


def _made_by(rel: str, command: str, extra: str = "") -> list[str]:
    rec = _recorded(json.loads((BENCH / rel).read_text()))
    labels = "".join(f" `{old}` here is today's `{new}`." for old, new in rec.get("labels", {}).items())
    return ["", f"Made by `{command}` (`benchmarks/results/{rel}`; generated from that file when the site is built)."
            + labels + (f" {extra}" if extra else "")]


def _range(pair: Any, spec: str = ".0f") -> str:
    return f"{_f(pair[0], spec)}-{_f(pair[1], spec)}"


def _tick_cost() -> list[str]:
    """``bench_tick.json``: per (code version /) controller / input, the quietest batch's median and p99, the batch
    medians' range, the ratio to the linear blend where the file has it; then the file's ``ratios`` if any."""
    rel = "bench_tick.json"
    data, command = _load(rel)
    rows = data["results"]
    with_ratio = any("ratio_to_linear" in r for r in rows.values())
    head = "code / controller / input" if any(name.count("/") == 2 for name in rows) else "controller / input"
    out = [f"| {head} | median [us] | batch medians [us] | p99 [us] |" + (" median / linear |"
                                                                                   if with_ratio else ""),
           "|---|---|---|---|" + ("---|" if with_ratio else "")]
    for name, r in rows.items():
        cells = [f"`{name.replace('/', '` / `')}`", _f(r["median_us"]), _range(r["spread_us"]),
                 _f(r["p99_us"], ".0f")] + ([_f(r.get("ratio_to_linear"), ".2f")] if with_ratio else [])
        out.append("| " + " | ".join(cells) + " |")
    if data.get("ratios"):
        out += ["", "| ratio | of the quietest batches | median over rounds (range) |", "|---|---|---|"]
        out += [f"| {name} | {_f(r['of_quietest'], '.2f')} | {_f(r['median_of_rounds'], '.2f')} "
                f"({_range(r['rounds_range'], '.2f')}) |" for name, r in data["ratios"].items()]
    meta = data.get("meta", {})
    return out + _made_by(rel, command, f"{meta.get('batches', meta.get('rounds', '?'))} interleaved batches of "
                          f"{meta.get('ticks_per_batch', '?')} ticks; quoted is the quietest batch (lowest median), "
                          "with the range of the batch medians.")


def _osqp() -> list[str]:
    rel = "bench_osqp.json"
    data, command = _load(rel)
    r = data["results"]
    out = ["| ticks | OSQP fallbacks | DAQP fallbacks | ticks solved again with a fixed rho | largest command "
           "difference to DAQP |", "|---|---|---|---|---|",
           f"| {r.get('ticks', 0)} | {r.get('osqp_fallbacks', 0)} | {r.get('daqp_fallbacks', 0)} | "
           f"{r.get('osqp_retries', 0)} | {_f(r['max_command_difference'], '.2g')} |"]
    return out + _made_by(rel, command)


def _drift_estimator_cost() -> list[str]:
    rel = "bench_drift_estimator.json"
    data, command = _load(rel)
    what = {"update_match": "an update with a scan match", "update_predict": "an update between matches",
            "prepare": "the matcher's reference scan", "match": "one ICP match"}
    out = ["| step | calls | median [us] | quietest batch median [us] | spread of batch medians [us] | p99 [us] |",
           "|---|---|---|---|---|---|"]
    for k, r in data["results"].items():
        out.append(f"| {what.get(k, k)} | {r['n']} | {_f(r['median_us'])} | {_f(r['quietest_batch_median_us'])} | "
                   f"{_f(r['batch_median_spread_us'])} | {_f(r['p99_us'], '.0f')} |")
    return out + _made_by(rel, command)


def _drift_compensation(rel: str) -> Any:
    def table() -> list[str]:
        data, command = _load(rel)
        out = ["| condition | finished | median time [s] | runs with a stall | median stall [s] | robot-at-fault | "
               "median worst pose error [m] |", "|---|---|---|---|---|---|---|"]
        for name, r in data["table"].items():
            ctrl, _, comp = name.partition(" comp=")
            out.append(f"| `{ctrl}`, estimator {comp} | {r['success']}/{r['runs']} | {_f(r['median_time_s'])} | "
                       f"{r['runs_with_stall']} | {_f(r['median_stalled_s'])} | {r['robot_at_fault_collisions']} | "
                       f"{_f(r['median_max_pose_error_m'], '.2f')} |")
        m = data.get("meta", {})
        seeds = m.get("seeds", [])
        return out + _made_by(rel, command, f"Lab, {m.get('drift_model')} drift {m.get('drift_rad_per_s')} rad/s, "
                              f"seeds {min(seeds)}-{max(seeds)}." if seeds else "")
    return table


def _cluster() -> list[str]:
    out = ["| sweep | mode | batch wall, median [s] | quietest [s] | spread [s] | overhead, median | runs per chunk |",
           "|---|---|---|---|---|---|---|"]
    made = []
    for rel in ("cluster.json", "cluster_chunked.json"):
        data, command = _load(rel)
        for mode, label in (("local_jobs_2", "local `--jobs 2`"), ("dask_2_workers", "Dask, 2 workers")):
            r = data[mode]
            out.append(f"| {data['sweep']} | {label} | {_f(r['median_wall_s'])} | {_f(r['quietest_wall_s'])} | "
                       f"{_f(r['spread_s'])} | {_f(100 * r['median_overhead'])} % | "
                       f"{_f(r['runs_per_chunk'], '.2f') if 'runs_per_chunk' in r else '-'} |")
        made.append(f"`{command}` (`benchmarks/results/{rel}`, rows identical: {data.get('rows_identical')})")
    return out + ["", "Made by " + " and ".join(made) + "; generated from those files when the site is built."]


def _drive() -> list[str]:
    rel = "bench_drive.json"
    data, command = _load(rel)
    out = ["| set-up | tick late median / p95 / max [ms] | tick jitter p95 [ms] | page frames/s | frames dropped | "
           "input lag beyond injected, median / p95 [ms] |", "|---|---|---|---|---|---|"]
    for name, r in data["results"].items():
        q, sp = r["quietest"], r["spread"]
        out.append(f"| {name} | {_f(q['late_median_ms'])} / {_f(q['late_p95_ms'])} / {_f(q['late_max_ms'], '.0f')} "
                   f"(p95 over batches {_range(sp['late_p95_ms'], '.1f')}) | {_f(q['jitter_p95_ms'])} "
                   f"({_range(sp['jitter_p95_ms'], '.1f')}) | {_f(q['page_fps'])} | {q['frames_dropped']} | "
                   f"{_f(q['input_lag_median_ms'], '.0f')} / {_f(q['input_lag_p95_ms'], '.0f')} |")
    return out + _made_by(rel, command, "Quietest batch, then the spread over batches.")


def _batch() -> list[str]:
    """``bench_batch.json``: per mode the quietest round's CPU time per simulated second, the median and the spread;
    whether the records equal one-at-a-time's; then the sweep's wall and CPU time per mode."""
    rel = "bench_batch.json"
    data, command = _load(rel)
    what = {"single": "one episode at a time"}
    out = ["| mode | ms CPU per simulated s, quietest round | median of rounds | spread | records equal "
           "one at a time |", "|---|---|---|---|---|"]
    for mode, r in data["modes"].items():
        c = r["cpu_ms_per_sim_s"]
        label = what.get(mode, f"lockstep, B = {mode[6:]}" if mode.startswith("batch:") else f"`{mode}`, one at a time")
        out.append(f"| {label} | {_f(c['quietest'], '.2f')} | {_f(c['median'], '.2f')} | {_f(c['spread'], '.2f')} | "
                   f"{'yes' if r['records_equal_single'] else 'no (other code)'} |")
    if data.get("sweep_runs"):
        out += ["", "| `bsc-qp sweep ... --jobs 1` | wall, quietest [s] | CPU, quietest [s] | spread of CPU | rows "
                "equal `BSC_QP_BATCH=1`'s |", "|---|---|---|---|---|"]
        for mode, r in data["sweep_runs"].items():
            same = "yes" if r["rows_equal_batch_1"] else "no (other code)"
            out.append(f"| `{mode}` | {_f(r['wall_s']['quietest'])} | {_f(r['cpu_s']['quietest'])} | "
                       f"{_f(r['cpu_s']['spread'], '.2f')} | {same} |")
    m = data.get("machine", {})
    loads = [m.get("load_avg_start", [float("nan")])[0], m.get("load_avg_end", [float("nan")])[0]]
    return out + _made_by(rel, command, f"{data.get('episodes')} episodes of `{data.get('sweep')}`, "
                          f"{data.get('rounds')} interleaved rounds; 1-minute load average "
                          f"{_range(sorted(loads), '.1f')} (start, end) on the 2-core machine.")


def _sweep_timing() -> list[str]:
    """``sweep_timing.json``: one whole sweep's wall time with the machine's load, and whether its rows equal the
    committed run of the same sweep (made by the code before the speed-ups)."""
    rel = "sweep_timing.json"
    data, command = _load(rel)
    out = ["| sweep | jobs | episodes (raised) | wall [min] | episodes / s | 1-min load before / after |",
           "|---|---|---|---|---|---|",
           f"| `{data['sweep_command']}` | {data['sweep_command'].split('--jobs ')[1].split()[0]} | "
           f"{data['episodes']} ({data['errors']}) | {_f(data['wall_min'])} | {_f(data['episodes_per_s'], '.2f')} | "
           f"{_f(data['load_1min_before'], '.2f')} / {_f(data['load_1min_after'], '.2f')} |"]
    c = data.get("comparison")
    if c:
        same = ("identical" if c["identical"] else
                f"differ in {', '.join(c['differing_columns']) or 'the set of runs'}")
        out += ["", "| compared with | its wall [min] | its episodes executed | speed-up per episode | rows |",
                "|---|---|---|---|---|",
                f"| `{c['compare_dir']}` | {_f(c.get('its_wall_s', float('nan')) / 60.0)} | "
                f"{c.get('its_episodes_executed', '-')} | {_f(c.get('speedup_per_episode'), '.2f')} | {same} "
                f"({c['columns_compared']} columns of {c['runs_compared']} runs) |"]
    return out + _made_by(rel, command, f"One run on the {data['cpu_count']}-CPU machine, not interleaved rounds; the "
                          "compared run's wall time is its own report's, on a machine whose load it did not record.")


#: Marker name -> the generated table (lines) with its "Made by" line.
TABLES: dict[str, Any] = {
    "batch": _batch,
    "sweep-timing": _sweep_timing,
    "tick-cost": _tick_cost,
    "osqp": _osqp,
    "drift-estimator-cost": _drift_estimator_cost,
    "drift-compensation": _drift_compensation("drift_compensation.json"),
    "drift-compensation-frame-rotation": _drift_compensation("drift_compensation_frame-rotation.json"),
    "cluster": _cluster,
    "drive": _drive,
}


def expand_results(markdown: str) -> str:
    """A page's Markdown with every ``<!-- results: NAME -->`` replaced by its generated table (KeyError: an
    unknown NAME; MissingCommand: its file records no command)."""
    return MARKER.sub(lambda m: "\n".join(TABLES[m.group(1)]()), markdown)


def on_page_markdown(markdown: str, page: Any, config: Any, files: Any) -> str:
    """Expand the result markers of a hand-written page."""
    return expand_results(markdown)


def on_files(files: Files, config: Any) -> Files:
    """Add the generated API and results pages and the benchmarks' reports and figures."""
    for uri, text in api_pages().items():
        files.append(File.generated(config, uri, content=text))
    existing = files.get_file_from_path("results/index.md")
    if existing is not None:
        files.remove(existing)
    files.append(File.generated(config, "results/index.md", content=results_index()))
    for path in sorted(BENCH.rglob("*")):
        if path.suffix in (".md", ".png"):
            uri = f"results/benchmarks/{path.relative_to(BENCH).as_posix()}"
            files.append(File.generated(config, uri, abs_src_path=str(path)))
    return files


def on_config(config: Any) -> Any:
    """Expand the nav: the results and API sections list their generated pages."""
    nav = []
    for entry in config["nav"]:
        (title, target), = entry.items()
        if target == "results/index.md":
            studies = [{p.name: f"results/{p.name}/report.md"} for p in sorted(STUDIES.iterdir())
                       if (p / "report.md").is_file()]
            bench = [{t: f"results/benchmarks/{rel}"} for rel, t, _ in _bench_entries() if rel.endswith(".md")]
            extra = [{"Arbitration evidence": "results/arbitration.md"}] if (STUDIES / "arbitration.md").is_file() \
                else []
            nav.append({title: [{"All results": target}, *extra, {"Study reports": studies},
                                {"Sweeps and benchmarks": bench}]})
        elif target == "api/index.md":
            nav.append({title: [{"Overview": target}] + [{API_PAGES[p][0]: f"api/{p}.md"} for p in API_PAGES]})
        else:
            nav.append(entry)
    config["nav"] = nav
    return config


if __name__ == "__main__":  # python tools/mkdocs_hooks.py: rewrite the committed docs/results/index.md
    (STUDIES / "index.md").write_text(results_index(site=False))
    print(f"wrote {STUDIES / 'index.md'}")
