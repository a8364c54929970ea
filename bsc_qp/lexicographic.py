r"""Lexicographic stage 2: the secondary tasks, optimised only inside the primary's optimal set.

With a rank-deficient primary task (a zero weight, e.g. a 2-D position-rate
task on an omnidirectional base), stage 1's optimal set is not a single point.
Stage 2 parametrises :math:`\xi = \xi^* + N z`, with :math:`\xi^*` the stage-1
answer and N a basis of the null space of the primary's weighted rows and the
equality rows, fixes the slack at its stage-1 value, and solves

.. math:: \min_z \sum_k \tfrac12 (\xi^* + N z)^T H_k (\xi^* + N z) + c_k^T (\xi^* + N z)
   \quad\text{s.t.}\quad G_\xi N z \le h - G_\xi \xi^* - G_s s^*

over the secondaries' (H_k, c_k). z = 0 (the stage-1 answer) is feasible, so
a failed stage 2 keeps the stage-1 answer.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .assembly import REGULARISATION, QPAssembly
from .backends import QPBackend
from .context import TickContext
from .tasks import Task

__all__ = ["LexicographicStage"]


class LexicographicStage:
    """Stage 2 of a strict-priority controller, with its own (persistent) backend.

    Args:
        free: Mask (3,) of the task components the primary leaves free (zero weight).
        secondary: The secondary tasks.
        backend: A backend for stage 2 alone (its QP has its own shape).
    """

    def __init__(self, free: np.ndarray, secondary: Sequence[Task], backend: QPBackend) -> None:
        self._rows = np.eye(3)[~np.asarray(free, dtype=bool)]
        self.secondary = tuple(secondary)
        self.backend = backend

    def solve(self, ctx: TickContext, qp: QPAssembly, x1: np.ndarray) -> tuple[np.ndarray, str, float]:
        """The stage-2 answer (x, status, solve time [s]); x1 itself when there is nothing to optimise."""
        F = np.vstack((self._rows, qp.A[:, :3])) if qp.n_eq else self._rows
        _, sv, vt = np.linalg.svd(F)
        rank = int(np.sum(sv > 1e-9))
        N = vt[rank:].T  # (3, k) null space
        k = N.shape[1]
        if k == 0:
            return x1, "stage2_skipped", 0.0
        xi_star = x1[:3]
        P = np.zeros((k, k))
        q = np.zeros(k)
        for task in self.secondary:
            H, c = task.compute_qp_objective(ctx)
            P += N.T @ H @ N
            q += N.T @ (H @ xi_star + c)
        P += REGULARISATION * np.eye(k)
        G3 = qp.G[:, :3]
        G = G3 @ N
        h = qp.h - G3 @ xi_star - qp.G[:, 3] * x1[3]
        h = np.maximum(h, 0.0)  # z = 0 (the stage-1 answer) is feasible by construction
        try:
            z, status, t = self.backend.solve(P, q, G, h, np.zeros((0, k)), np.zeros(0))
        except Exception as exc:  # keep the stage-1 answer
            z, status, t = None, f"raised {exc!r}", 0.0
        if z is None:
            return x1, f"stage2_{status}", t
        x = x1.copy()
        x[:3] = xi_star + N @ z
        return x, status, t
