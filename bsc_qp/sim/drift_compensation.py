"""Drift compensation in the simulated robot: the agent and the controller get a drift-corrected pose.

Off by default (``run_episode(..., drift_compensation=True)`` turns it on). When on, every tick
the robot's :class:`~bsc_qp.drift_estimator.HeadingDriftEstimator` is fed what the robot itself
has - the odometry pose, the scan points in the robot frame and the time - and its corrected
pose replaces the raw odometry wherever the robot uses a pose: the DWA agent's plan toward the
goal and along the route (both in map coordinates) and ``controller.step`` (so the alpha law's
distance to the goal reads the corrected pose too). The recorded ``odom`` series stays the raw
odometry; :attr:`DriftCompensation.history` keeps the estimate per tick (bias, its std, heading
error, status) for evidence. Nothing here sees the true pose.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np

from ..drift_estimator import DriftEstimatorConfig, HeadingDriftEstimator
from ..types import Pose2D

__all__ = ["DriftCompensation"]

#: Per-tick fields of :attr:`DriftCompensation.history`.
HISTORY_FIELDS = ("t", "bias_rad_per_s", "bias_std_rad_per_s", "heading_error_rad", "heading_error_std_rad",
                  "matched")


class DriftCompensation:
    """The robot's own drift estimate, turned into the pose it navigates on.

    Args:
        config: Estimator settings (default :class:`~bsc_qp.drift_estimator.DriftEstimatorConfig`).
        odometry_model: If given, replaces ``config.odometry_model``: how the robot's odometry carries a
            heading error into its position (``"gyro-bias"`` or ``"frame-rotation"``, the simulator's
            drift models). The episode sets it from its drift model - the robot is configured for its
            odometry - which is an assumption about the robot, not something estimated.
    """

    def __init__(self, config: DriftEstimatorConfig | None = None, odometry_model: str | None = None) -> None:
        cfg = config if config is not None else DriftEstimatorConfig()
        if odometry_model is not None:
            cfg = replace(cfg, odometry_model=odometry_model)
        self.estimator = HeadingDriftEstimator(cfg)
        self.history: dict[str, list[float]] = {k: [] for k in HISTORY_FIELDS}

    def reset(self) -> None:
        """Forget the estimate and the history (a new episode)."""
        self.estimator.reset()
        for v in self.history.values():
            v.clear()

    def pose(self, odom_pose: Pose2D, obstacles_in_robot: np.ndarray, t_s: float) -> Pose2D:
        """Update the estimate with this tick's odometry and scan; the drift-corrected pose to navigate on."""
        up = self.estimator.update(odom_pose, obstacles_in_robot, t_s)
        h = self.history
        h["t"].append(float(t_s))
        h["bias_rad_per_s"].append(up.bias_rad_per_s)
        h["bias_std_rad_per_s"].append(up.bias_std_rad_per_s)
        h["heading_error_rad"].append(up.heading_error_rad)
        h["heading_error_std_rad"].append(up.heading_error_std_rad)
        h["matched"].append(1.0 if up.status == "matched" else 0.0)
        return self.estimator.correct(odom_pose)  # the odometry before any estimate; never a non-finite pose

    def summary(self) -> dict[str, Any]:
        """Final bias estimate and std [rad/s], matches used / rejected, ticks."""
        est = self.estimator
        return {
            "bias_rad_per_s": est.bias_rad_per_s,
            "bias_std_rad_per_s": est.bias_std_rad_per_s,
            "heading_error_rad": est.heading_error_rad(),
            "heading_error_std_rad": est.heading_error_std_rad(),
            "matches_used": est.n_matches,
            "matches_rejected": est.n_rejected,
            "ticks": len(self.history["t"]),
            "confident": est.confident,
        }

    def bias_at(self, t_s: float) -> float:
        """The bias estimate [rad/s] of the last tick at or before ``t_s`` [s] (NaN before the first)."""
        ts = self.history["t"]
        i = int(np.searchsorted(np.asarray(ts), t_s, side="right")) - 1
        return self.history["bias_rad_per_s"][i] if i >= 0 else math.nan
