"""Sensors: a 2-D laser scanner and drifting odometry.

The scanner casts ``beam_count`` rays over ``fov_rad`` around the robot's
heading and returns the hit points **in the robot frame** (a local costmap
in points). Two backends give the same hits:

* ``"numpy"`` (default): one vectorised ray cast against every wall/box
  segment (offset by the wall's half thickness toward the sensor) and every
  circle (static obstacles and people) - ~40-70 us for 120 beams in the
  built-in scenarios;
* ``"pymunk"``: one ``Space.segment_query_first`` per beam with a
  ``ShapeFilter`` that excludes the robot - ~3-4 us per beam, i.e. ~400 us for
  120 beams, so several times slower (measured in
  ``benchmarks/bench_episode.py``; see its ``scanner`` block).

Range noise is gaussian with ``range_noise_m`` standard deviation from the
generator passed in; beams that hit nothing within ``max_range_m`` give no point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pymunk

from ..types import Pose2D
from .disturbances import OdometryDrift
from .world import World

__all__ = ["ScannerConfig", "LaserScanner", "Odometry"]


@dataclass(frozen=True)
class ScannerConfig:
    """Laser scanner settings.

    Attributes:
        beam_count: Number of beams.
        fov_rad: Field of view [rad], centred on the heading (``2 pi`` = all round).
            The paper's robots used Kinect depth cameras (~1 rad wide) feeding a
            ROS costmap that remembers what it has seen; an all-round scan is
            the simulator's stand-in for that costmap.
        max_range_m: Maximum range [m].
        range_noise_m: Standard deviation of gaussian range noise [m].
        backend: ``"numpy"`` or ``"pymunk"``.
    """

    beam_count: int = 120
    fov_rad: float = 2.0 * math.pi
    max_range_m: float = 6.0
    range_noise_m: float = 0.01
    backend: str = "numpy"


class LaserScanner:
    """2-D laser scanner on the robot's centre.

    Args:
        world: The world to scan.
        config: Scanner settings.
    """

    def __init__(self, world: World, config: ScannerConfig | None = None) -> None:
        self.world = world
        self.config = config or ScannerConfig()
        c = self.config
        if c.backend not in ("numpy", "pymunk"):
            raise ValueError(f"backend={c.backend!r}: choose 'numpy' or 'pymunk'")
        full = c.fov_rad >= 2.0 * math.pi - 1e-9
        if full:
            self.angles_rad = -math.pi + (np.arange(c.beam_count) + 0.5) * (2.0 * math.pi / c.beam_count)
        else:
            self.angles_rad = np.linspace(-0.5 * c.fov_rad, 0.5 * c.fov_rad, c.beam_count)
        self._dir_robot = np.column_stack((np.cos(self.angles_rad), np.sin(self.angles_rad)))
        self._filter = pymunk.ShapeFilter(mask=pymunk.ShapeFilter.ALL_MASKS() ^ 0b001)
        # Segment data (constant)
        a, b = world.segments_a, world.segments_b
        self._seg_a = a
        self._seg_e = b - a
        length = np.hypot(self._seg_e[:, 0], self._seg_e[:, 1])
        self._seg_n = np.column_stack((-self._seg_e[:, 1], self._seg_e[:, 0])) / np.where(length > 0, length, 1.0)[
            :, None
        ]
        self._seg_r = world.segments_r
        self._n_seg = len(a)
        self._circ_c = world.circles_c
        self._circ_r2 = world.circles_r**2
        self._inf_beams = np.full(len(self.angles_rad), np.inf)

    def ranges(self, pose: Pose2D, rng: np.random.Generator | None = None) -> np.ndarray:
        """Range per beam [m] (``inf`` for no hit), noise added when ``rng`` is given."""
        if self.config.backend == "pymunk":
            r = self._ranges_pymunk(pose)
        else:
            r = self._ranges_numpy(pose)
        if rng is not None and self.config.range_noise_m > 0.0:
            r = r + rng.normal(0.0, self.config.range_noise_m, size=r.shape)
        r[r > self.config.max_range_m] = np.inf
        return r

    def scan(self, pose: Pose2D, rng: np.random.Generator | None = None) -> np.ndarray:
        """Hit points (N, 2) [m] in the robot frame (x forward, y left)."""
        r = self.ranges(pose, rng)
        hit = np.isfinite(r)
        return self._dir_robot[hit] * r[hit, None]

    # ------------------------------------------------------------------ backends
    def _ranges_numpy(self, pose: Pose2D) -> np.ndarray:
        c, s = math.cos(pose.theta), math.sin(pose.theta)
        dr = self._dir_robot
        dx = c * dr[:, 0] - s * dr[:, 1]  # (B,) beam directions, map frame
        dy = s * dr[:, 0] + c * dr[:, 1]
        dxc, dyc = dx[:, None], dy[:, None]
        ox, oy = pose.x, pose.y
        best = self._inf_beams.copy()
        with np.errstate(divide="ignore", invalid="ignore"):
            if self._n_seg:
                # each segment offset toward the sensor by its half thickness
                n = self._seg_n
                side_r = np.sign((ox - self._seg_a[:, 0]) * n[:, 0] + (oy - self._seg_a[:, 1]) * n[:, 1]) * self._seg_r
                wx = self._seg_a[:, 0] + side_r * n[:, 0] - ox  # (S,)
                wy = self._seg_a[:, 1] + side_r * n[:, 1] - oy
                ex, ey = self._seg_e[:, 0], self._seg_e[:, 1]
                inv = 1.0 / (dxc * ey - dyc * ex)  # 1 / cross(d, e), (B, S)
                t = (wx * ey - wy * ex) * inv
                u = (dyc * wx - dxc * wy) * inv
                t[(t < 0.0) | (u < 0.0) | (u > 1.0)] = np.inf
                np.minimum(best, t.min(axis=1), out=best)
            cc = self._circ_c
            cr2 = self._circ_r2
            if self.world.people:
                cc = np.vstack((cc, self.world.people_positions()))
                cr2 = np.concatenate((cr2, self.world.people_radius_m**2))
            if len(cc):
                mx, my = ox - cc[:, 0], oy - cc[:, 1]  # (C,)
                bq = dxc * mx + dyc * my  # (B, C)
                disc = bq * bq - (mx * mx + my * my - cr2)
                t = -bq - np.sqrt(disc)
                t[~(t >= 0.0)] = np.inf  # also drops NaN (no hit)
                np.minimum(best, t.min(axis=1), out=best)
        return best

    def _ranges_pymunk(self, pose: Pose2D) -> np.ndarray:
        c, s = math.cos(pose.theta), math.sin(pose.theta)
        rmax = self.config.max_range_m
        out = np.full(len(self.angles_rad), np.inf)
        query = self.world.space.segment_query_first
        for i, (bx, by) in enumerate(self._dir_robot):
            dx, dy = c * bx - s * by, s * bx + c * by
            info = query((pose.x, pose.y), (pose.x + rmax * dx, pose.y + rmax * dy), 0.0, self._filter)
            if info is not None:
                out[i] = info.alpha * rmax
        return out


class Odometry:
    """Wheel odometry: the true pose seen through the paper's rotating-frame drift.

    Args:
        drift: The drift model (``OdometryDrift(0.0, start)`` for perfect odometry).
    """

    def __init__(self, drift: OdometryDrift) -> None:
        self.drift = drift

    def read(self, true_pose: Pose2D, t: float) -> Pose2D:
        """Odometry pose (odom frame) at sim time ``t`` [s] for the true map pose."""
        return self.drift.apply(true_pose, t)
