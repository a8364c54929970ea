r"""Closed-form arc rollout: where constant (v, w) commands take the robot, in its own frame.

Each sample is held for ``horizon_s``; robot-frame positions
:math:`x = v \sin(wt)/w,\; y = 2 v \sin^2(wt/2)/w` (no cancellation at small
``w``) for all samples and steps at once. The one rollout of the agent: the
DWA's sampled arcs and a recovery's single arc both come from :meth:`ArcRollout.arcs`.
"""

from __future__ import annotations

import math

import numpy as np

from ...kinematics import RobotModel
from .config import DWAConfig

__all__ = ["ArcRollout"]


class ArcRollout:
    """Arc positions at ``K`` times over the horizon (spacing ``rollout_step_m`` at top speed, K in [6, 40]).

    Attributes:
        t: Rollout times (K,) [s], the last one ``horizon_s``.
        reach_m: Distance covered at top speed over the horizon [m].
    """

    def __init__(self, robot: RobotModel, config: DWAConfig) -> None:
        self.reach_m = float(robot.max_linear) * config.horizon_s
        n_steps = int(np.clip(math.ceil(self.reach_m / config.rollout_step_m), 6, 40))
        self.t = np.linspace(config.horizon_s / n_steps, config.horizon_s, n_steps)  # (K,) [s]

    def arcs(self, V: np.ndarray, W: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Robot-frame positions X, Y (S, K) [m] of the S arcs (V, W) and their final headings (S,) [rad]."""
        Ws = np.where(np.abs(W) < 1e-9, 1e-9, W)
        wt = Ws[:, None] * self.t
        k = (V / Ws)[:, None]
        X = k * np.sin(wt)
        s_half = np.sin(0.5 * wt)
        Y = 2.0 * k * s_half * s_half
        return X, Y, wt[:, -1]
