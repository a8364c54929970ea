"""``bsc-qp study`` and ``bsc-qp report`` sub-commands.

Examples::

    bsc-qp study validation --controllers qp,linear --jobs 2 --out results/validation
    bsc-qp study dynamic --operators 6 --seed 3 --out results/dynamic
    bsc-qp study validation --replicates 10 --jobs 2 --out results/validation_r10
    bsc-qp study validation --executor dask://127.0.0.1:8786 --out results/validation   # on a cluster
    bsc-qp report results/validation        # rebuild report.md, summary.json, PNGs from files
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable, Sequence

__all__ = ["register", "main"]


def _cmd_study(args: argparse.Namespace) -> int:
    from .design import parse_controllers
    from .runner import StudyTerminated, run_study

    try:
        controllers = parse_controllers(args.controllers)
        if args.alpha is not None:
            from bsc_qp.sim.controllers import ALPHA_LAWS, BLENDING  # lazy: study -> sim dependency

            if args.alpha not in ALPHA_LAWS:
                raise ValueError(f"unknown alpha law {args.alpha!r}; choose from {list(ALPHA_LAWS)}")
            if args.alpha != ALPHA_LAWS[0]:
                controllers = tuple(f"{c}:{args.alpha}" if c in BLENDING else c for c in controllers)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.operators is not None and args.operators < 1:
        print(f"error: --operators must be >= 1, got {args.operators}", file=sys.stderr)
        return 2
    if args.jobs < 1:
        print(f"error: --jobs must be >= 1, got {args.jobs}", file=sys.stderr)
        return 2
    if args.replicates < 1:
        print(f"error: --replicates must be >= 1, got {args.replicates}", file=sys.stderr)
        return 2
    from .executors import ExecutorError, make_executor

    try:
        executor, _ = make_executor(args.executor, args.jobs)  # checks the name and that the engine is installed
    except (ValueError, ExecutorError) as exc:
        print(f"error: --executor: {exc}", file=sys.stderr)
        return 2
    out = args.out or f"results/study_{args.study}"
    t0 = time.perf_counter()
    try:
        counts = run_study(
            args.study,
            out,
            controllers=controllers,
            n_operators=args.operators,
            seed=args.seed,
            jobs=args.jobs,
            progress=not args.no_progress,
            retry_errors=args.retry_errors,
            replicates=args.replicates,
            drift_model=args.drift_model,
            episode_fn=_bagging_episode(args),
            executor=executor,
        )
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except ExecutorError as exc:
        print(f"error: {exc}; finished runs are kept in {out}/runs.csv, rerun the command to resume", file=sys.stderr)
        return 1
    except StudyTerminated as exc:
        print(f"terminated: finished runs are kept in {out}/runs.csv; rerun the command to resume", file=sys.stderr)
        return int(exc.code)
    finally:
        executor.close()
    print(
        f"{args.study}: {counts['done']} runs done ({counts['errors']} raised), {counts['skipped']} already in "
        f"{out}/runs.csv; report: {out}/report.md; wall time {time.perf_counter() - t0:.0f} s"
    )
    return 0


def _bagging_episode(args: argparse.Namespace) -> Callable[..., object] | None:
    """``--bags DIR``: an episode function that also writes each run as a ROS bag (None: the simulator's)."""
    if getattr(args, "bags", None) is None:
        return None
    from ..bags.study import BaggingEpisode

    return BaggingEpisode(args.bags)


def _cmd_report(args: argparse.Namespace) -> int:
    from .report import write_report

    try:
        summary = write_report(args.dir, figures=not args.no_figures,
                               progress=lambda msg: print(msg, file=sys.stderr, flush=True))
    except (OSError, ValueError) as exc:  # missing folder / runs.csv, a CSV with another header
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"{summary['n_runs']} runs -> {args.dir}/report.md, {args.dir}/summary.json")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``study`` and ``report`` sub-commands to a parser's sub-parsers.

    Raises:
        ModuleNotFoundError: The ``sim`` extra is missing (the studies run the simulator; checked without
            importing it, as every study module is imported only when its command runs).
    """
    from ..sim.cli import require_sim_extra

    require_sim_extra()
    p = subparsers.add_parser(
        "study",
        help="run one of the paper's simulated user studies (resumable)",
        description="Run the validation (doorway, 12 operators x 8 runs) or dynamic (construction + lab, 14 "
        "operators, manual vs BSC) study. A rerun into the same --out folder skips finished runs.",
    )
    p.add_argument("study", choices=("validation", "dynamic"))
    p.add_argument(
        "--controllers",
        default="qp,linear,linear-angular",
        help="comma-separated controllers for the BSC conditions, any name in bsc_qp.sim.CONTROLLERS "
        "(default: qp,linear,linear-angular)",
    )
    p.add_argument("--alpha", default=None, metavar="NAME",
                   help="alpha law (enes-book, adaptive) for every blending controller listed without one "
                        "(default: the paper's enes-book); name both, e.g. qp,qp:adaptive, to compare them")
    p.add_argument("--operators", type=int, default=None, help="number of simulated operators (default 12 / 14)")
    p.add_argument("--seed", type=int, default=0, help="study seed (default 0)")
    p.add_argument("--out", default=None, help="output folder (default results/study_<study>)")
    p.add_argument("--jobs", type=int, default=1, help="worker processes of --executor local (default 1)")
    p.add_argument("--executor", default="local", metavar="local|dask://HOST:PORT",
                   help="where the runs execute: 'local' (this machine, --jobs processes; default) or an "
                        "existing Dask scheduler, e.g. dask://127.0.0.1:8786 (needs pip install 'bsc-qp[cluster]'; "
                        "see docs/cluster.md)")
    p.add_argument(
        "--replicates",
        type=int,
        default=1,
        help="independent replications: same operators, new run seeds (default 1 = the paper's single study)",
    )
    p.add_argument(
        "--drift-model",
        default=None,
        help="odometry drift model of every condition: gyro-bias or frame-rotation (default: the study's, "
        "gyro-bias); run seeds do not depend on it, so two folders with different models are paired",
    )
    p.add_argument("--retry-errors", action="store_true", help="redo runs recorded with an error")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--bags", default=None, metavar="DIR",
                   help="also keep each run as a ROS 2 MCAP bag in DIR (<scenario>_<controller>_seed<seed>.mcap)")
    p.set_defaults(func=_cmd_study)

    r = subparsers.add_parser(
        "report",
        help="rebuild report.md, summary.json and figures of a study folder",
        description="Rebuild a study folder's report from runs.csv and the saved paths alone.",
    )
    r.add_argument("dir", help="study folder (holds runs.csv)")
    r.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    r.set_defaults(func=_cmd_report)


def main(argv: Sequence[str] | None = None) -> int:
    """Stand-alone entry point (``python -m bsc_qp.study.cli``) with only these sub-commands."""
    parser = argparse.ArgumentParser(prog="bsc-qp-study")
    sub = parser.add_subparsers(dest="command", required=True)
    register(sub)
    args = parser.parse_args(argv)
    return int(args.func(args))


if __name__ == "__main__":
    raise SystemExit(main())
