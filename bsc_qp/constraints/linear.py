"""A user's own linear constraint on the body command: G u <= h."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from ..context import TickContext
from ..exceptions import ConfigurationError
from ..kinematics import RobotModel
from .base import ActuatorRows

__all__ = ["LinearConstraint"]


class LinearConstraint(ActuatorRows):
    """Rows ``G @ u <= h`` on the body command u = (v, w), or (v, vy, w) for an omnidirectional base.

    Units are those of u: [m/s] for v and vy, [rad/s] for w. The rows are hard:
    if they cannot hold together with the robot's speed and acceleration
    limits, the tick falls back to braking (flagged, ``status="solver_failed"``).
    A row that binds at the answer appears in ``ControlResult.active`` under
    ``label`` (one row) or ``label_0``, ``label_1``, ... (several rows).

    Example: a speed cap of 0.3 m/s in a zone is ``LinearConstraint([[1.0, 0.0]], [0.3], "zone_cap")``
    on a differential drive.

    Args:
        G: Row matrix (k, n_u) of real numbers.
        h: Bounds (k,), finite.
        label: Name of the constraint (and of its rows).

    Raises:
        ConfigurationError: Non-finite or mis-shaped G or h, or an empty label. A G whose
            width does not match the robot raises when the controller is built.
    """

    def __init__(self, G: Any, h: Any, label: str = "user") -> None:
        try:
            Gm = np.array(G, dtype=float, ndmin=2)
            hv = np.array(h, dtype=float, ndmin=1)
        except (TypeError, ValueError, OverflowError):
            raise ConfigurationError("G/h", (G, h), "must be real numbers") from None
        if Gm.ndim != 2 or Gm.shape[0] < 1:
            raise ConfigurationError("G", G, f"expected a (k, n_u) matrix, got shape {Gm.shape}")
        if hv.shape != (Gm.shape[0],):
            raise ConfigurationError("h", h, f"expected shape ({Gm.shape[0]},) to match G, got {hv.shape}")
        if not (np.all(np.isfinite(Gm)) and np.all(np.isfinite(hv))):
            raise ConfigurationError("G/h", (G, h), "must be finite (emit no row instead of an infinite bound)")
        if not isinstance(label, str) or not label:
            raise ConfigurationError("label", label, "must be a non-empty string")
        Gm.flags.writeable = False
        hv.flags.writeable = False
        self.G, self.h, self.label, self.name = Gm, hv, label, label

    def _check_robot(self, robot: RobotModel) -> None:
        if self.G.shape[1] != robot.n_u:
            names = robot.actuator_names()
            raise ConfigurationError(
                "G", self.G, f"{self.G.shape=} but the robot's command u = {names} has n_u={robot.n_u} entries"
            )

    def labels(self, robot: RobotModel) -> tuple[str, ...]:
        self._check_robot(robot)
        k = self.G.shape[0]
        return (self.label,) if k == 1 else tuple(f"{self.label}_{i}" for i in range(k))

    def actuator_rows(self, robot: RobotModel) -> np.ndarray:
        self._check_robot(robot)
        return self.G

    def write_bounds(self, ctx: TickContext, h: np.ndarray) -> None:
        h[:] = self.h

    def bind_bounds(self, robot: RobotModel, h: np.ndarray) -> Callable[[TickContext], None] | None:
        h[:] = self.h  # constant: written once
        return None
