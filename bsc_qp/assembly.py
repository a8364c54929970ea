r"""One QP per tick, laid out once: the buffers, the bound fills, and the inspectable problem.

:class:`QPAssembly` is the only place the QP is assembled, for ``step`` and
``build_qp`` alike. At construction it lays out fixed-shape buffers for
:math:`\min \tfrac12 x^T P x + q^T x` s.t. :math:`A x = b`, :math:`G x \le h`,
stacked as ``M = [A; G]``, ``upper = [b; h]``, ``lower = [b; -1e30]`` (DAQP's
layout, read by the default backend without a copy), and asks every
constraint to :meth:`~bsc_qp.constraints.Constraint.bind` its rows. Each tick
:meth:`QPAssembly.fill` writes the objective and calls every constraint's fill.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .constraints import N_X, Constraint, FillReport, ObstacleBarrier
from .context import TickContext
from .exceptions import ConfigurationError
from .kinematics import RobotModel
from .tasks import BlendedPrimaryTask, Task

__all__ = ["QPAssembly", "QPProblem", "REGULARISATION"]

#: Tikhonov term on the QP's Hessian so it is positive definite [cost]/[m/s]^2
REGULARISATION = 1e-9
_NO_BOUND = -1.0e30  # DAQP's "no bound" value (its fval_bound default)


@dataclass
class QPProblem:
    """One tick's QP: min 1/2 x'Px + q'x s.t. G x <= h, A x = b, x = (x_dot, y_dot, theta_dot, slack).

    Attributes:
        P, q, G, h, A, b: The QP data (dense numpy arrays).
        ineq_labels: Name of each row of G.
        eq_labels: Name of each row of A.
        context: The tick's :class:`~bsc_qp.context.TickContext`.
        reports: What each constraint's fill reported (by constraint name; None entries left out).
    """

    P: np.ndarray
    q: np.ndarray
    G: np.ndarray
    h: np.ndarray
    A: np.ndarray
    b: np.ndarray
    ineq_labels: tuple[str, ...]
    eq_labels: tuple[str, ...]
    context: TickContext | None = field(default=None, repr=False)
    reports: dict[str, FillReport] = field(default_factory=dict, repr=False)

    def to_qpsolvers(self) -> Any:
        """The same problem as a ``qpsolvers.Problem`` (e.g. to ``.save()`` or solve elsewhere)."""
        import qpsolvers

        return qpsolvers.Problem(self.P, self.q, self.G, self.h, self.A, self.b)

    def save(self, path: str | Path) -> None:
        """Write the QP data to a ``.npz`` file (labels included)."""
        np.savez(
            path, P=self.P, q=self.q, G=self.G, h=self.h, A=self.A, b=self.b,
            ineq_labels=np.array(self.ineq_labels), eq_labels=np.array(self.eq_labels),
        )

    @classmethod
    def load(cls, path: str | Path) -> QPProblem:
        """Read a problem written by :meth:`save`."""
        with np.load(path) as d:
            return cls(
                d["P"], d["q"], d["G"], d["h"], d["A"], d["b"], tuple(d["ineq_labels"]), tuple(d["eq_labels"])
            )

    def max_violation(self, x: np.ndarray) -> float:
        """Largest violation of any row at ``x`` (0 when feasible)."""
        v = float(np.max(self.G @ x - self.h, initial=0.0))
        if self.A.shape[0]:
            v = max(v, float(np.max(np.abs(self.A @ x - self.b))))
        return max(v, 0.0)

    def objective(self, x: np.ndarray) -> float:
        """1/2 x'Px + q'x."""
        return 0.5 * float(x @ self.P @ x) + float(self.q @ x)


class QPAssembly:
    """The fixed-shape stage-1 QP of one controller and the fills that write it every tick.

    Args:
        robot: The robot model.
        primary: The primary task (writes q[:3] first).
        weighted: Tasks added to the stage-1 cost (the secondaries with ``priority="weighted"``).
        constraints: Every constraint, in row order (equalities are stacked first).
        barrier: The constraint that owns the slack s (its costs), or None (s is then fixed at 0 by its cost).

    Attributes:
        P, q: Objective buffers (4 x 4, 4).
        M, upper, lower: Stacked rows ``[A; G]`` and their bounds.
        A, b, G, h: Views into M and upper.
        ineq_labels, eq_labels: Row names.
        slack_row: Index in G of the slack's sign row (-1 without a barrier).
        constant_P: True when P is built once (every stage-1 task has a constant Hessian).
    """

    def __init__(
        self,
        robot: RobotModel,
        primary: BlendedPrimaryTask,
        weighted: Sequence[Task],
        constraints: Sequence[Constraint],
        barrier: ObstacleBarrier | None,
    ) -> None:
        for con in constraints:
            if not isinstance(con, Constraint):
                raise ConfigurationError("constraints", con, "expected Constraint instances (bsc_qp.constraints)")
        eqs = [c for c in constraints if c.equality]
        ineqs = [c for c in constraints if not c.equality]
        eq_labels = [lab for c in eqs for lab in c.labels(robot)]
        ineq_labels = [lab for c in ineqs for lab in c.labels(robot)]
        me, mi = len(eq_labels), len(ineq_labels)
        self.robot = robot
        self.constraints = tuple(eqs + ineqs)
        self.P = np.zeros((N_X, N_X))
        self.q = np.zeros(N_X)
        self.M = np.zeros((me + mi, N_X))
        self.upper = np.zeros(me + mi)
        self.lower = np.full(me + mi, _NO_BOUND)
        self.A, self.G = self.M[:me], self.M[me:]
        self.b, self.h = self.upper[:me], self.upper[me:]
        self._lower_eq = self.lower[:me]
        self.n_eq = me
        self.eq_labels: tuple[str, ...] = tuple(eq_labels)
        self.ineq_labels: tuple[str, ...] = tuple(ineq_labels)
        self.slack_row = -1
        fillers = []
        row = 0
        for con in self.constraints:
            k = con.n_rows(robot)
            if con is barrier:
                self.slack_row = row - me + k - 1
            fillers.append((con.name, con.bind(robot, self.M[row : row + k], self.upper[row : row + k])))
            row += k
        self._fillers = tuple(fillers)
        # objective: the primary writes q[:3]; weighted secondaries add; the slack's costs are constant
        self._primary = primary
        self._gradient = primary.bind_gradient(robot, self.q)
        self._weighted = tuple(weighted)
        self.q[3] = barrier.slack_linear if barrier is not None else 0.0
        self._slack_quadratic = barrier.slack_quadratic if barrier is not None else 1.0
        self.constant_P = primary.constant_hessian and all(t.constant_hessian for t in self._weighted)
        if self.constant_P:
            self._fill_P(None)

    def _fill_P(self, ctx: TickContext | None) -> None:
        P = self.P
        P.fill(0.0)
        P[:3, :3] += self._primary.hessian(ctx)
        for task in self._weighted:
            P[:3, :3] += task.hessian(ctx)
        P[0, 0] += REGULARISATION
        P[1, 1] += REGULARISATION
        P[2, 2] += REGULARISATION
        P[3, 3] = self._slack_quadratic

    def fill(self, ctx: TickContext) -> dict[str, FillReport]:
        """Write this tick's objective and rows in place; returns the constraints' reports (by name)."""
        self._gradient(ctx)
        if self._weighted:
            q3 = self.q[:3]
            for task in self._weighted:
                q3 += task.compute_qp_objective(ctx)[1]
            if not self.constant_P:
                self._fill_P(ctx)
        reports = {}
        for name, fill in self._fillers:
            rep = fill(ctx)
            if rep is not None:
                reports[name] = rep
        if self.n_eq == 1:  # a differential drive's one nonholonomic row: a scalar is cheaper than copyto
            self._lower_eq[0] = self.b[0]
        elif self.n_eq:
            np.copyto(self._lower_eq, self.b)
        return reports

    def problem(self, ctx: TickContext | None = None, reports: dict[str, FillReport] | None = None) -> QPProblem:
        """A copy of the current buffers as a :class:`QPProblem`."""
        return QPProblem(
            self.P.copy(), self.q.copy(), self.G.copy(), self.h.copy(), self.A.copy(), self.b.copy(),
            self.ineq_labels, self.eq_labels, ctx, dict(reports or {}),
        )
