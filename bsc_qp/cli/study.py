"""``bsc-qp study``, ``sweep`` and ``report``: the study pipeline's sub-commands.

Examples::

    bsc-qp study validation --controllers qp,linear --jobs 2 --out results/validation   # studies/validation.json
    bsc-qp study dynamic --operators 6 --seed 3 --out results/dynamic
    bsc-qp study validation --executor dask://127.0.0.1:8786 --out results/validation   # on a cluster
    bsc-qp sweep benchmarks/sweeps/control.json --out out/control --jobs 2
    bsc-qp report results/validation        # rebuild report.md, summary.json, PNGs from files
"""

from __future__ import annotations

import argparse
import math
import shlex
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from .options import SIM_MODULES, add_executor_options, integer_type, require_modules

__all__ = ["register"]


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``study``, ``sweep`` and ``report`` to the ``bsc-qp`` sub-commands.

    Raises:
        ModuleNotFoundError: The ``sim`` extra is missing (the studies run the simulator; checked without
            importing it).
    """
    require_modules(SIM_MODULES)
    from ..study.design import STUDIES

    p = sub.add_parser(
        "study",
        help="run one of the paper's simulated user studies (resumable)",
        description="Run a shipped study file (bsc_qp/study/studies/NAME.json, a sweep file): validation (doorway, "
        "12 operators x 8 runs) or dynamic (construction + lab, 14 operators, manual vs BSC). The options below "
        "override the file's keys. A rerun into the same --out folder skips finished runs.",
    )
    p.add_argument("study", choices=STUDIES, help="the shipped study file to run")
    p.add_argument("--controllers", default=None,
                   help="comma-separated recipe specs for the BSC conditions (bsc_qp.recipes: qp, qp+estimator, "
                        "adaptive, linear-stop+estimator, package.module:factory, ...; not manual; default the "
                        "file's qp,linear,linear-angular)")
    p.add_argument("--operators", type=integer_type(minimum=1), default=None,
                   help="number of simulated operators (default the file's 12 / 14; the dynamic study's two "
                        "scenario groups are rescaled)")
    p.add_argument("--seed", type=integer_type(minimum=0), default=None, help="study seed (default the file's, 0)")
    p.add_argument("--out", default=None, help="output folder (default results/study_<study>)")
    add_executor_options(p)
    p.add_argument("--replicates", type=integer_type(minimum=1), default=None,
                   help="independent replications: same operators, new run seeds (default the file's, 1 = the "
                        "paper's single study)")
    p.add_argument("--drift-model", default=None,
                   help="odometry drift model of every condition: gyro-bias or frame-rotation (default: the study's, "
                        "gyro-bias); run seeds do not depend on it, so two folders with different models are paired")
    p.add_argument("--retry-errors", action="store_true", help="redo runs recorded with an error")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--bags", default=None, metavar="DIR",
                   help="also keep each run as a ROS 2 MCAP bag in DIR (<scenario>_<controller>_seed<seed>.mcap)")
    p.set_defaults(func=_cmd_study)

    s = sub.add_parser("sweep", help="run a declarative grid of episodes from a sweep file (resumable)",
                       description="Run the grid of a sweep file (JSON, or YAML with PyYAML) into DIR/runs.csv "
                       "(a rerun resumes) and write DIR/<stem>.md/.json/_cells.csv/*.png (bsc_qp.study.sweep).")
    s.add_argument("file", help="sweep file (its keys: bsc_qp.study.sweep, or the docs' studies page)")
    s.add_argument("--out", default=None, metavar="DIR", help="runs and report folder (default out/sweeps/<name>)")
    add_executor_options(s, "episodes")
    s.add_argument("--seed-base", type=integer_type(minimum=0), default=None, metavar="N",
                   help="base seed (default: the file's, or 0)")
    s.add_argument("--report-only", action="store_true", help="run nothing; rebuild the report from DIR/runs.csv")
    s.add_argument("--retry-errors", action="store_true", help="redo runs recorded with an error")
    s.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    s.add_argument("--no-progress", action="store_true", help="no progress bar")
    s.set_defaults(func=_cmd_sweep)

    r = sub.add_parser("report", help="rebuild report.md, summary.json and figures of a study folder",
                       description="Rebuild a study folder's report from runs.csv and the saved paths alone.")
    r.add_argument("dir", help="study folder (holds runs.csv)")
    r.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    r.set_defaults(func=_cmd_report)


def _executor(args: argparse.Namespace) -> Any:
    """The executor of ``--executor`` / ``--jobs``; its name and its engine's install are checked before any run."""
    from ..exceptions import ConfigurationError
    from ..study.executors import ExecutorError, make_executor

    try:
        executor, _ = make_executor(args.executor, args.jobs)
    except (ValueError, ExecutorError) as exc:
        raise ConfigurationError("--executor", args.executor, str(exc)) from None
    return executor


def _cmd_study(args: argparse.Namespace) -> int:
    from ..study.design import parse_controllers
    from ..study.executors import ExecutorError
    from ..study.runner import StudyTerminated
    from ..study.sweep import run_study

    controllers = None if args.controllers is None else parse_controllers(args.controllers)
    executor = _executor(args)
    out = args.out or f"results/study_{args.study}"
    t0 = time.perf_counter()
    try:
        counts = run_study(args.study, out, controllers=controllers, n_operators=args.operators, seed=args.seed,
                           jobs=args.jobs, progress=not args.no_progress, retry_errors=args.retry_errors,
                           replicates=args.replicates, drift_model=args.drift_model, episode_fn=_bagging(args),
                           executor=executor)
    except ExecutorError as exc:
        print(f"error: {exc}; finished runs are kept in {out}/runs.csv, rerun the command to resume", file=sys.stderr)
        return 1
    except StudyTerminated as exc:
        print(f"terminated: finished runs are kept in {out}/runs.csv; rerun the command to resume", file=sys.stderr)
        return int(exc.code or 143)
    finally:
        executor.close()
    print(f"{args.study}: {counts['done']} runs done ({counts['errors']} raised), {counts['skipped']} already in "
          f"{out}/runs.csv; report: {out}/report.md; wall time {time.perf_counter() - t0:.0f} s")
    return 0


def _bagging(args: argparse.Namespace) -> Callable[..., object] | None:
    """``--bags DIR``: an episode function that also writes each run as a ROS bag (None: the simulator's)."""
    if args.bags is None:
        return None
    from ..study.bagging import BaggingEpisode

    return BaggingEpisode(args.bags)


def _cmd_sweep(args: argparse.Namespace) -> int:
    from ..study.executors import ExecutorError
    from ..study.runner import StudyTerminated
    from ..study.sweep import load_sweep, run_sweep

    sweep = load_sweep(args.file, seed_base=args.seed_base)
    executor = _executor(args)
    out = Path(args.out) if args.out else Path("out") / "sweeps" / sweep.name
    where = ["--jobs", str(args.jobs)] if args.executor == "local" else ["--executor", args.executor]
    command = shlex.join(["bsc-qp", "sweep", str(args.file), "--out", str(out),
                          *(["--report-only"] if args.report_only else where),
                          *(["--seed-base", str(args.seed_base)] if args.seed_base is not None else [])])
    if not args.report_only:
        print(f"{sweep.name}: {sweep.n_runs} episodes ({len(sweep.scenarios)} scenarios x {len(sweep.controllers)} "
              f"controllers x {sweep.n_cells} cells x {len(sweep.operators)} seeds x {sweep.replicates} "
              f"replicate(s)) -> {out}", file=sys.stderr)
    try:
        summary = run_sweep(sweep, out, jobs=args.jobs, progress=not args.no_progress, retry_errors=args.retry_errors,
                            report_only=args.report_only, command=command, figures=not args.no_figures,
                            executor=executor)
    except StudyTerminated as exc:
        print(f"terminated: finished runs are kept in {out}/runs.csv; rerun the command to resume", file=sys.stderr)
        return int(exc.code or 143)
    except ExecutorError as exc:
        print(f"error: {exc}; finished runs are kept in {out}/runs.csv, rerun the command to resume", file=sys.stderr)
        return 1
    finally:
        executor.close()
    c = summary["counts"]
    done = (f"{c['done']} episodes done ({c['errors']} raised), {c['skipped']} already in {out}/runs.csv; "
            if "done" in c else "")
    rate = summary["episodes_per_s"]
    print(f"{sweep.name}: {done}{summary['n_runs']} of {c['planned']} in the report "
          f"{out / sweep.report.stem}.md" + (f"; {rate:.2f} episodes/s" if rate and math.isfinite(rate) else ""))
    return 0


def _cmd_report(args: argparse.Namespace) -> int:
    from ..study.rebuild import write_report

    summary = write_report(args.dir, figures=not args.no_figures,
                           progress=lambda msg: print(msg, file=sys.stderr, flush=True))
    print(f"{summary['n_runs']} runs -> {args.dir}/report.md, {args.dir}/summary.json")
    return 0
