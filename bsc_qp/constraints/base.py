r"""The one interface every constraint of the per-tick QP has.

The decision variable is :math:`x = (\dot x, \dot y, \dot\theta, s)`: the
world-frame task twist and the obstacle barrier's slack. A constraint owns a
fixed number of rows of the QP (``G x <= h``, or ``A x = b`` when
``equality`` is true) and, every tick, writes them:

* :meth:`Constraint.labels` names the rows (their number never changes, so the
  QP keeps one shape and a persistent backend model is reused);
* :meth:`Constraint.fill` is the generic fill: it writes every entry of its
  rows from the tick's :class:`~bsc_qp.context.TickContext` and returns a
  :class:`FillReport` of what it did (or None: every row in use, nothing to note);
* :meth:`Constraint.bind` is called once, when the controller lays out its QP,
  with the constraint's own views into the QP buffers; it returns the function
  the controller calls every tick. By default that is the generic fill; a
  constraint may return a *specialised* fill for a robot model (for a
  differential drive, most entries are constant and are written once here).
  The specialised fill must write the same rows as the generic one (tested).

Only finite rows are ever written: a constraint with nothing to say this tick
writes ``0 x <= 1`` rows (an ``inf`` bound breaks some solvers).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from .. import _compiled
from ..context import TickContext
from ..kinematics import DifferentialDrive, RobotModel

__all__ = ["Constraint", "ActuatorRows", "FillReport", "RowFiller", "N_X"]

#: number of QP variables: (x_dot, y_dot, theta_dot, slack)
N_X = 4


@dataclass(frozen=True, slots=True)
class FillReport:
    """What one constraint did this tick, returned by its fill.

    Attributes:
        rows_used: Rows that carry a constraint this tick (the rest are ``0 x <= 1`` padding).
        dropped_points: Input points that got no row (obstacle barrier: out of range, not the
            nearest of their sector, or at the robot's centre).
        note: Something the caller should know (it is added to ``ControlResult.reason``).
        points: The input points behind the used rows, in row order, (rows_used, 2) [m] robot frame
            (obstacle barrier; None for other constraints).
    """

    rows_used: int
    dropped_points: int = 0
    note: str | None = None
    points: np.ndarray | None = field(default=None, compare=False, repr=False)


#: The per-tick fill a constraint returns from :meth:`Constraint.bind`.
RowFiller = Callable[[TickContext], "FillReport | None"]


class Constraint:
    """Base of every constraint: a fixed number of rows over x = (x_dot, y_dot, theta_dot, s).

    Attributes:
        equality: True for rows ``A x = b`` (written into A and b), False for ``G x <= h``.
        name: Key of this constraint's report in ``ControlResult.extras["reports"]``.
    """

    equality: ClassVar[bool] = False
    name: str = "constraint"

    def labels(self, robot: RobotModel) -> tuple[str, ...]:
        """Name of each row (their number is the constraint's row count, the same every tick)."""
        raise NotImplementedError

    def n_rows(self, robot: RobotModel) -> int:
        """Rows this constraint writes for ``robot``."""
        return len(self.labels(robot))

    def fill(self, ctx: TickContext, G: np.ndarray, h: np.ndarray) -> FillReport | None:
        """Generic fill: write every entry of the rows ``G`` (n_rows x 4) and ``h`` (n_rows,).

        Returns:
            What the constraint did, or None when every row is in use and there is nothing to note.
        """
        raise NotImplementedError

    def bind(self, robot: RobotModel, G: np.ndarray, h: np.ndarray) -> RowFiller:
        """The fill to call every tick on these views of the QP's buffers (default: the generic one)."""

        def fill(ctx: TickContext) -> FillReport | None:
            return self.fill(ctx, G, h)

        return fill

    def compute_qp_inequalities(self, ctx: TickContext) -> tuple[np.ndarray, np.ndarray, tuple[str, ...]]:
        """(G, h, labels) of this tick as new arrays (the generic fill; A, b for an equality)."""
        m = self.n_rows(ctx.robot)
        G, h = np.zeros((m, N_X)), np.zeros(m)
        self.fill(ctx, G, h)
        return G, h, self.labels(ctx.robot)

    compute_qp_equalities = compute_qp_inequalities


class ActuatorRows(Constraint):
    r"""Rows on the actuator rates, :math:`G_u u \le h_u`, mapped to the QP through :math:`u = K(\theta)\xi`.

    Subclasses give the constant :math:`G_u` (:meth:`actuator_rows`) and write
    the bounds (:meth:`write_bounds`). For a
    :class:`~bsc_qp.kinematics.DifferentialDrive`,
    :math:`G_u K(\theta) = [\cos\theta\, g_v,\ \sin\theta\, g_v,\ g_w,\ 0]`
    (:math:`g_v, g_w` the columns of :math:`G_u`), so the specialised fill
    writes the two columns that turn with the heading and :meth:`bind_bounds`'s writer.
    """

    def actuator_rows(self, robot: RobotModel) -> np.ndarray:
        """The constant G_u, shape (n_rows, n_u)."""
        raise NotImplementedError

    def write_bounds(self, ctx: TickContext, h: np.ndarray) -> None:
        """Write this tick's h_u into ``h`` (generic)."""
        raise NotImplementedError

    def bind_bounds(self, robot: RobotModel, h: np.ndarray) -> Callable[[TickContext], None] | None:
        """A specialised writer of ``h`` for ``robot`` (None: nothing to write per tick; constants go in now)."""
        return lambda ctx: self.write_bounds(ctx, h)

    def fill(self, ctx: TickContext, G: np.ndarray, h: np.ndarray) -> FillReport | None:
        np.matmul(self.actuator_rows(ctx.robot), ctx.K, out=G[:, :3])
        G[:, 3] = 0.0
        self.write_bounds(ctx, h)
        return None

    def bind(self, robot: RobotModel, G: np.ndarray, h: np.ndarray) -> RowFiller:
        if not isinstance(robot, DifferentialDrive):
            return super().bind(robot, G, h)
        Gu = self.actuator_rows(robot)
        G[:, 2] = Gu[:, 1]
        G[:, 3] = 0.0
        g_v = Gu[:, 0].copy()
        col0, col1 = G[:, 0], G[:, 1]
        bounds = self.bind_bounds(robot, h)
        mul = np.multiply
        kern = _compiled.compiled()
        columns = kern.actuator_columns if kern is not None and G.flags.c_contiguous else None

        def fill_differential_drive(ctx: TickContext) -> FillReport | None:
            if columns is not None:  # the same products, both columns in one compiled call
                columns(G, g_v, ctx.cos, ctx.sin)
            else:
                mul(g_v, ctx.cos, out=col0)
                mul(g_v, ctx.sin, out=col1)
            if bounds is not None:
                bounds(ctx)
            return None

        return fill_differential_drive
