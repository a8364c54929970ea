"""The paper's simulated user studies: planning, resumable execution, statistics, reports.

Quick use::

    from bsc_qp.study import run_study
    run_study("validation", "results/validation", controllers=("qp", "linear"), jobs=2)

The studies are sweep files (``bsc_qp/study/studies/*.json``; :mod:`bsc_qp.study.sweep`: the schema, the one
planner and the one pipeline); see :mod:`bsc_qp.study.design` for conditions and seeds,
:mod:`bsc_qp.study.runner` for execution and storage guarantees, :mod:`bsc_qp.study.stats` for the tests, and
:mod:`bsc_qp.study.report` for the outputs. Heavy dependencies (scipy, matplotlib, tqdm,
the simulator) are imported lazily.
"""

from typing import TYPE_CHECKING

from .._lazy import lazy_exports

if TYPE_CHECKING:  # the public names; each is imported on first use (bsc_qp._lazy)
    from .design import (
        BSC_CONTROLLERS,
        VALIDATION_CONDITIONS,
        Condition,
        RunSpec,
        derive_seed,
        parse_controllers,
    )
    from .rebuild import write_report
    from .report import build_summary
    from .runner import StudyTerminated, execute_runs, run_one
    from .stats import (
        PAPER_HYPOTHESES,
        PairedResult,
        controller_comparisons,
        paired_test,
        paper_hypotheses,
        rank_biserial,
    )
    from .store import COLUMNS, METRIC_KEYS, read_rows
    from .sweep import STUDIES, load_study, load_sweep, plan_study, plan_sweep, run_study, run_sweep


__all__ = [
    "BSC_CONTROLLERS",
    "COLUMNS",
    "Condition",
    "METRIC_KEYS",
    "PAPER_HYPOTHESES",
    "PairedResult",
    "RunSpec",
    "STUDIES",
    "StudyTerminated",
    "VALIDATION_CONDITIONS",
    "build_summary",
    "controller_comparisons",
    "derive_seed",
    "execute_runs",
    "paired_test",
    "paper_hypotheses",
    "parse_controllers",
    "load_study",
    "load_sweep",
    "plan_study",
    "plan_sweep",
    "rank_biserial",
    "read_rows",
    "run_one",
    "run_study",
    "run_sweep",
    "write_report",
]

__getattr__, __dir__ = lazy_exports(__name__, __file__, globals())
