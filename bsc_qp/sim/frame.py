"""What one simulated control tick saw and did, for observers (bag writers, live views, probes).

:func:`bsc_qp.sim.runner.run_episode` builds a :class:`TickFrame` only when
observers are given, so an episode without observers pays nothing for it.
Frames are read-only views of the tick: observers must not change them, and
they never feed back into the simulation (the record is the same with or
without observers).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..types import Pose2D, Twist

__all__ = ["TickFrame"]


@dataclass(frozen=True, slots=True)
class TickFrame:
    """One control tick of an episode.

    Attributes:
        k: Tick index (0-based).
        t: Simulated time at the start of the tick [s].
        dt: Control period [s].
        true_pose: Ground-truth pose (map frame) at the start of the tick.
        true_twist: The robot's tracked body twist at the start of the tick [m/s, rad/s].
        odom_pose: The (drifted) odometry pose the controller and agent were given (odom frame).
        scan_angles_rad: Beam angles in the robot frame (B,) [rad].
        scan_ranges_m: Range per beam (B,) [m], ``inf`` for no return.
        scan_max_range_m: The scanner's maximum range [m].
        scan_points: Hit points (N, 2) [m] in the robot frame (what the controller got as obstacles).
        operator_sent: What the simulated operator issued this tick (before latency).
        operator_received: The latest delivered operator command (after latency), or None.
        operator_age_s: Time since that command arrived [s].
        agent: The agent's command, or None (``manual``).
        result: The controller's :class:`~bsc_qp.controller.ControlResult`.
        people_xy: People's centres (P, 2) [m], map frame.
        people_velocity: People's velocities (P, 2) [m/s], map frame.
        people_radius_m: People's radii (P,) [m].
    """

    k: int
    t: float
    dt: float
    true_pose: Pose2D
    true_twist: Twist
    odom_pose: Pose2D
    scan_angles_rad: np.ndarray
    scan_ranges_m: np.ndarray
    scan_max_range_m: float
    scan_points: np.ndarray
    operator_sent: Twist
    operator_received: Twist | None
    operator_age_s: float
    agent: Twist | None
    result: Any
    people_xy: np.ndarray
    people_velocity: np.ndarray
    people_radius_m: np.ndarray

    @property
    def command(self) -> Twist:
        """The command sent to the robot this tick."""
        return self.result.command
