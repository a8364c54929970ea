"""Which implementation of the core controller's hot paths runs: the compiled kernel or the numpy reference.

The optional C extension ``bsc_qp._core_kernels`` (``bsc_qp/_core_kernels.c``, built by ``pip install`` when a C
compiler is there) holds compiled forms of a few per-tick steps of the core - the input check's obstacle distances
(:func:`~bsc_qp.inputs.check_inputs`), the obstacle barrier's range filter, rows and sector choice (the fill
:meth:`~bsc_qp.constraints.ObstacleBarrier.bind` binds, :meth:`~bsc_qp.constraints.ObstacleBarrier.select`) and
the differential drive's actuator rows - doing the same IEEE operations in the same order as the numpy code next
to its caller, which stays as the reference (``tests/test_core_kernels.py`` compares them). ``sin``, ``cos``,
``arctan2`` and matrix products stay in numpy (numpy's SIMD versions and BLAS may round otherwise). One kernel
decides instead of computing the same numbers: the post-check's row decisions (which rows of the answer are active,
whether one is broken) from gaps computed in C, with a rounding bound that says when a gap is too near a threshold
to decide - then numpy's gaps decide (``row_checks`` in the C file). Without the extension the references run;
results are the same either way.

``BSC_QP_KERNELS`` in the environment (read at import; ``auto`` by default, ``numpy`` for the references,
``compiled`` to require the extension) selects for the core as for the simulator (:mod:`bsc_qp.sim.kernels`,
whose ``use`` sets both); :func:`use` changes it for objects built afterwards.
"""

from __future__ import annotations

import importlib
import os
from types import ModuleType

__all__ = ["MODES", "KernelSwitch", "compiled", "use"]

#: Values of ``BSC_QP_KERNELS`` / :func:`use`.
MODES = ("auto", "numpy", "compiled")


class KernelSwitch:
    """Which implementation one optional C extension's callers run: ``auto`` (compiled when built), ``numpy``
    (the references) or ``compiled`` (the extension required). Shared by the core's kernels (this module) and
    the simulator's (:mod:`bsc_qp.sim.kernels`).

    Args:
        module: The extension's dotted name, imported here; an ImportError leaves it unbuilt (the references
            run) and keeps the reason.
        needs: Functions the callers use: a build that lacks one (an older ``.so`` left by an earlier install)
            counts as unbuilt, with the reason, instead of failing when a caller looks it up.
    """

    def __init__(self, module: str, needs: tuple[str, ...] = ()) -> None:
        self.module = module
        self.mode = "auto"
        self.why = ""
        self.ext: ModuleType | None
        try:
            self.ext = importlib.import_module(module)
        except ImportError as exc:  # no compiler at install time: the numpy references run
            self.ext = None
            self.why = str(exc)
        missing = [name for name in needs if self.ext is not None and not hasattr(self.ext, name)]
        if missing:
            self.ext = None
            self.why = f"{module} is an older build without {', '.join(missing)}; rebuild it (pip install -e .)"

    def use(self, mode: str) -> None:
        """Select the implementation for objects built from now on.

        Raises:
            ValueError: An unknown mode (the valid ones are named).
            ImportError: ``compiled`` without the built extension (the reason it failed to import).
        """
        if mode not in MODES:
            raise ValueError(f"BSC_QP_KERNELS: unknown mode {mode!r}; choose one of {list(MODES)}")
        if mode == "compiled" and self.ext is None:
            raise ImportError(f"the compiled kernels ({self.module}) are not built: {self.why}; reinstall bsc_qp "
                              "with a C compiler (pip install -e .) or use BSC_QP_KERNELS=numpy")
        self.mode = mode

    def compiled(self) -> ModuleType | None:
        """The extension when it is selected and built, else None (run the numpy reference)."""
        return None if self.mode == "numpy" else self.ext


#: The core's switch (the input check's distances, the obstacle barrier's rows and sector choice, the actuator rows,
#: the post-check's row decisions).
CORE = KernelSwitch("bsc_qp._core_kernels", needs=("barrier_select", "points_dist", "barrier_gather", "barrier_rows",
                                                   "actuator_columns", "row_checks"))
_ext, _why = CORE.ext, CORE.why


def use(mode: str) -> None:
    """:meth:`KernelSwitch.use` of the core's kernels."""
    CORE.use(mode)


def compiled() -> ModuleType | None:
    """The compiled core kernel module when it is selected and built, else None (run the numpy reference)."""
    return CORE.compiled()


use(os.environ.get("BSC_QP_KERNELS", "auto").strip() or "auto")
