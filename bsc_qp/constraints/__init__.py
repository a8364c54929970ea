"""The constraints of the per-tick QP, one per file, all with the interface of :class:`Constraint`.

* :class:`NonholonomicConstraint`: the robot model's equality rows (no sideways motion).
* :class:`VelocityLimits`: speed and wheel-speed rows.
* :class:`AccelerationLimits`: |u - u_prev| <= a_max dt.
* :class:`ObstacleBarrier`: control-barrier rows from obstacle points (static or moving).
* :class:`LinearConstraint`: a user's own rows ``G @ u <= h`` on the body command.

``BlendedQPController(robot, constraints=[...])`` adds constraints to the defaults.
"""

from .acceleration import AccelerationLimits
from .barrier import ObstacleBarrier
from .base import N_X, ActuatorRows, Constraint, FillReport, RowFiller
from .limits import VelocityLimits
from .linear import LinearConstraint
from .nonholonomic import NonholonomicConstraint

__all__ = [
    "N_X",
    "AccelerationLimits",
    "ActuatorRows",
    "Constraint",
    "FillReport",
    "LinearConstraint",
    "NonholonomicConstraint",
    "ObstacleBarrier",
    "RowFiller",
    "VelocityLimits",
]
