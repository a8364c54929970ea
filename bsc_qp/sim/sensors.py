"""Sensors: a 2-D laser scanner and drifting odometry.

The scanner casts ``beam_count`` rays over ``fov_rad`` around the robot's
heading and returns the hit points **in the robot frame** (a local costmap
in points). Two backends give the same hits:

* ``"numpy"`` (default): one vectorised ray cast against every wall face
  (each wall's two faces, offset by its half thickness, plus its round ends
  as circles), box edge and circle (static obstacles and people);
* ``"pymunk"``: one ``Space.segment_query_first`` per beam with a
  ``ShapeFilter`` that excludes the robot.

Both give the same ranges (tested to 1e-9 m; ~1e-14 m in practice). Best-of-7 time of one scan on
the 2-core dev machine (``benchmarks/bench_episode.py``, ``scanner_backends_us``):
numpy ~57-71 us for 90 beams and ~85-107 us for 180 beams; pymunk ~290-325 us
for 90 beams and ~580-650 us for 180 (~3.5 us per beam). The numpy cast is
~5-6x faster, so it is the default.

Range noise is gaussian with ``range_noise_m`` standard deviation from the
generator passed in; beams that hit nothing within ``max_range_m`` give no point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pymunk

from .._checks import check_fields, integer
from ..exceptions import ConfigurationError
from ..types import Pose2D
from . import kernels
from .disturbances import GyroBiasDrift, OdometryDrift
from .world import World

__all__ = ["BatchCast", "ScannerConfig", "LaserScanner", "Odometry", "point_velocities"]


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
            raise ConfigurationError("backend", c.backend, "choose 'numpy' or 'pymunk'")
        integer("beam_count", c.beam_count, 1)
        check_fields(c, positive=("fov_rad", "max_range_m"), nonnegative=("range_noise_m",))
        full = c.fov_rad >= 2.0 * math.pi - 1e-9
        if full:
            self.angles_rad = -math.pi + (np.arange(c.beam_count) + 0.5) * (2.0 * math.pi / c.beam_count)
        else:
            self.angles_rad = np.linspace(-0.5 * c.fov_rad, 0.5 * c.fov_rad, c.beam_count)
        self._dir_robot = np.column_stack((np.cos(self.angles_rad), np.sin(self.angles_rad)))
        self._filter = pymunk.ShapeFilter(mask=pymunk.ShapeFilter.ALL_MASKS() ^ 0b001)
        # Segment faces (constant): a wall of half thickness r is seen as its two faces offset by +-r
        # along the normal (its round ends are circles in ``world.circles_*``); boxes are r = 0 edges.
        a, b, r = world.segments_a, world.segments_b, world.segments_r
        e = b - a
        length = np.hypot(e[:, 0], e[:, 1])
        n = np.column_stack((-e[:, 1], e[:, 0])) / np.where(length > 0, length, 1.0)[:, None]
        thick = r > 0.0
        faces_a = np.vstack((a[~thick], a[thick] + r[thick, None] * n[thick], a[thick] - r[thick, None] * n[thick]))
        faces_e = np.vstack((e[~thick], e[thick], e[thick]))
        self._ax, self._ay = faces_a[:, 0].copy(), faces_a[:, 1].copy()
        self._ex, self._ey = faces_e[:, 0].copy(), faces_e[:, 1].copy()
        self._k = self._ax * self._ey - self._ay * self._ex  # cross(a, e)
        self._n_seg = len(faces_a)
        self._circ_c = world.circles_c
        self._circ_r2 = world.circles_r**2
        self._inf_beams = np.full(len(self.angles_rad), np.inf)
        # column forms for the (face, beam) layout of the numpy cast
        self._beam_x, self._beam_y = self._dir_robot[:, 0].copy(), self._dir_robot[:, 1].copy()
        self._ax_c, self._ay_c = self._ax[:, None], self._ay[:, None]
        self._ex_c, self._ey_c, self._k_c = self._ex[:, None], self._ey[:, None], self._k[:, None]
        # the compiled cast (bsc_qp.sim.kernels; the same floats): faces as rows (ax, ay, ex, ey, k), circles
        # as rows (cx, cy, r**2), the people's rows refreshed per scan
        self._kernels = kernels.compiled() if c.backend == "numpy" else None
        self._faces = np.ascontiguousarray(np.column_stack((self._ax, self._ay, self._ex, self._ey, self._k)))
        self._circles = np.ascontiguousarray(np.column_stack((self._circ_c, self._circ_r2)).reshape(-1, 3))
        self._people = np.zeros((len(world.people), 3))
        self._people[:, 2] = world.people_radius_m**2 if len(world.people) else 0.0
        #: Scanners with equal keys can share one batched kernel call (:class:`BatchCast`): the same beams;
        #: None when the compiled cast does not run (numpy references, pymunk backend).
        self.batch_key: bytes | None = None
        if self._kernels is not None:
            self.batch_key = self._beam_x.tobytes() + self._beam_y.tobytes()

    def ranges(
        self, pose: Pose2D, rng: np.random.Generator | None = None, cast: np.ndarray | None = None
    ) -> np.ndarray:
        """Range per beam [m] (``inf`` for no hit), noise added when ``rng`` is given.

        Args:
            pose: Scanner pose (map frame).
            rng: Generator of the range noise (None: no noise).
            cast: This pose's noise-free cast [m] when it was already computed (a lockstep batch casts many
                scanners in one kernel call, :class:`BatchCast`; only with :attr:`batch_key` set); it is
                written to.
        """
        c = self.config
        if self._kernels is not None:  # the cast, the noise's sum and the range cut compiled (the same floats)
            r = self._ranges_compiled(pose) if cast is None else cast
            noise = None
            if rng is not None and c.range_noise_m > 0.0:
                noise = rng.normal(0.0, c.range_noise_m, size=r.shape)
            self._kernels.range_cut(r, noise, c.max_range_m)
            return r
        if c.backend == "pymunk":
            r = self._ranges_pymunk(pose)
        else:
            r = self._ranges_numpy(pose)
        if rng is not None and c.range_noise_m > 0.0:
            r = r + rng.normal(0.0, c.range_noise_m, size=r.shape)
        r[r > c.max_range_m] = np.inf
        return r

    def scan(self, pose: Pose2D, rng: np.random.Generator | None = None) -> np.ndarray:
        """Hit points (N, 2) [m] in the robot frame (x forward, y left)."""
        return self.points_from_ranges(self.ranges(pose, rng))

    def points_from_ranges(self, ranges_m: np.ndarray) -> np.ndarray:
        """Hit points (N, 2) [m] in the robot frame for ranges from :meth:`ranges` (``inf`` beams dropped)."""
        if self._kernels is not None:
            r = np.ascontiguousarray(ranges_m, dtype=float)
            out = np.empty((len(r), 2))
            return out[: self._kernels.scan_points(out, r, self._dir_robot)]
        hit = np.isfinite(ranges_m)
        return self._dir_robot[hit] * ranges_m[hit, None]

    def point_velocities(self, pose: Pose2D, points: np.ndarray) -> np.ndarray:
        """Velocity over ground of each scan point [m/s] in robot-frame axes (see :func:`point_velocities`)."""
        w = self.world
        if not w.people:
            return np.zeros_like(points)
        return point_velocities(pose, points, w.people_positions(), w.people_velocities(), w.people_radius_m,
                                max(0.02, 5.0 * self.config.range_noise_m))

    # ------------------------------------------------------------------ backends
    def _ranges_numpy(self, pose: Pose2D) -> np.ndarray:
        # Arrays are (face or circle, beam): the same element-wise operations as a (beam, face) layout, with
        # the minimum over faces taken across rows (min is exact in any order).
        c, s = math.cos(pose.theta), math.sin(pose.theta)
        bx, by = self._beam_x, self._beam_y
        dx = 0.0 + c * bx  # Pose2D(0, 0, theta).to_world(beams), operation for operation
        dx -= s * by
        dy = 0.0 + s * bx
        dy += c * by
        ox, oy = pose.x, pose.y
        with np.errstate(divide="ignore", invalid="ignore"):
            if self._n_seg:
                ex, ey = self._ex_c, self._ey_c
                cross = ey * dx
                cross -= ex * dy
                inv = np.divide(1.0, cross, out=cross)  # 1 / cross(d, e), (S, B)
                t = (self._k_c - ox * ey + oy * ex) * inv  # cross(a - o, e) / cross(d, e)
                u = (self._ax_c - ox) * dy
                u -= (self._ay_c - oy) * dx
                u *= inv  # cross(a - o, d) / cross(d, e)
                bad = t < 0.0
                bad |= u < 0.0
                bad |= u > 1.0
                np.copyto(t, np.inf, where=bad)
                best = t.min(axis=0)
            else:
                best = self._inf_beams.copy()
            cc = self._circ_c
            cr2 = self._circ_r2
            if self.world.people:
                cc = np.vstack((cc, self.world.people_positions()))
                cr2 = np.concatenate((cr2, self.world.people_radius_m**2))
            if len(cc):
                mx, my = ox - cc[:, 0], oy - cc[:, 1]  # (C,)
                mxc, myc = mx[:, None], my[:, None]
                bq = mxc * dx
                bq += myc * dy  # (C, B)
                disc = bq * bq
                disc -= (mx * mx + my * my - cr2)[:, None]
                t = np.negative(bq, out=bq)
                t -= np.sqrt(disc, out=disc)
                np.copyto(t, np.inf, where=~(t >= 0.0))  # also drops NaN (no hit)
                np.minimum(best, t.min(axis=0), out=best)
        return best

    def _ranges_compiled(self, pose: Pose2D) -> np.ndarray:
        """:meth:`_ranges_numpy` by the compiled kernel (``bsc_qp/sim/_kernels.c``, ``ray_cast``), bit for bit."""
        k = self._kernels
        if k is None:
            return self._ranges_numpy(pose)
        out = np.empty(len(self._beam_x))
        k.ray_cast(out, np.array((pose.x, pose.y)), np.array((math.cos(pose.theta), math.sin(pose.theta))),
                   self._beam_x, self._beam_y, self._faces, None, self._circles, None, self._people_rows(), None)
        return out

    def _people_rows(self) -> np.ndarray:
        """The people's rows (cx, cy, r**2) of the compiled cast, positions refreshed from the world."""
        people = self._people
        if len(people):
            people[:, :2] = self.world.people_positions()
        return people

    def _ranges_pymunk(self, pose: Pose2D) -> np.ndarray:
        rmax = self.config.max_range_m
        out = np.full(len(self.angles_rad), np.inf)
        query = self.world.space.segment_query_first
        dirs = Pose2D(0.0, 0.0, pose.theta).to_world(self._dir_robot)  # beam directions, map frame
        for i, (dx, dy) in enumerate(dirs.tolist()):
            info = query((pose.x, pose.y), (pose.x + rmax * dx, pose.y + rmax * dy), 0.0, self._filter)
            if info is not None:
                out[i] = info.alpha * rmax
        return out


def _offsets(counts: list[int]) -> np.ndarray:
    """Offsets (B + 1, int64) of a ragged batch input with these row counts."""
    return np.concatenate(([0], np.cumsum(counts, dtype=np.int64))).astype(np.int64)


class BatchCast:
    """The noise-free ray casts of several scanners with the same :attr:`LaserScanner.batch_key` in one
    compiled call (the kernel's batch form, ``bsc_qp/sim/_kernels.c``: each episode's floats are those of its
    own :meth:`LaserScanner.ranges` call, tested).

    The static rows (wall faces, circles) are stacked once, here; the people's rows are refreshed per call.

    Args:
        scanners: At least one scanner, all with the same non-None ``batch_key``.

    Raises:
        ValueError: No scanner, or one whose key differs (another beam set, or no compiled cast).
    """

    def __init__(self, scanners: list[LaserScanner]) -> None:
        if not scanners or scanners[0].batch_key is None or any(s.batch_key != scanners[0].batch_key
                                                                 for s in scanners):
            raise ValueError("BatchCast needs scanners with one compiled beam set (equal batch_key, not None)")
        self.scanners = scanners
        self._k = scanners[0]._kernels
        self._faces = np.ascontiguousarray(np.vstack([s._faces for s in scanners]))
        self._face_off = _offsets([len(s._faces) for s in scanners])
        self._circles = np.ascontiguousarray(np.vstack([s._circles for s in scanners]))
        self._circle_off = _offsets([len(s._circles) for s in scanners])
        self._people_off = _offsets([len(s._people) for s in scanners])

    def __call__(self, poses: list[Pose2D]) -> np.ndarray:
        """Casts (B, beams) [m] (inf: no hit) from one pose per scanner (map frame); a new array per call."""
        k = self._k
        assert k is not None  # batch_key is set only with the compiled cast
        xy = np.array([(p.x, p.y) for p in poses])
        cs = np.array([(math.cos(p.theta), math.sin(p.theta)) for p in poses])  # math, as the single cast
        people = np.ascontiguousarray(np.vstack([s._people_rows() for s in self.scanners]))
        first = self.scanners[0]
        out = np.empty((len(self.scanners), len(first._beam_x)))
        k.ray_cast(out, xy, cs, first._beam_x, first._beam_y, self._faces, self._face_off, self._circles,
                   self._circle_off, people, self._people_off)
        return out


def point_velocities(
    pose: Pose2D, points: np.ndarray, people_xy: np.ndarray, people_velocity: np.ndarray,
    people_radius_m: np.ndarray, tolerance_m: float = 0.05,
) -> np.ndarray:
    """Velocity over ground of each point [m/s] in robot-frame axes, as a people tracker gives it.

    A point (robot frame, seen from ``pose``) within ``tolerance_m`` of a person's outline moves
    with that person (map-frame ``people_velocity``, rotated into the robot's axes); every other
    point is static (zero).
    """
    vel = np.zeros_like(points)
    if not len(people_xy) or not len(points):
        return vel
    world_pts = pose.to_world(points)
    gap = np.hypot(world_pts[:, None, 0] - people_xy[None, :, 0], world_pts[:, None, 1] - people_xy[None, :, 1])
    gap -= people_radius_m[None, :]
    who = np.argmin(gap, axis=1)
    on = gap[np.arange(len(points)), who] < tolerance_m
    v = people_velocity[who[on]]
    c, s = math.cos(pose.theta), math.sin(pose.theta)
    vel[on] = np.column_stack((c * v[:, 0] + s * v[:, 1], -s * v[:, 0] + c * v[:, 1]))
    return vel


class Odometry:
    """Odometry: the true pose seen through a drift model.

    Args:
        drift: The drift model (:class:`~bsc_qp.sim.disturbances.GyroBiasDrift` or
            :class:`~bsc_qp.sim.disturbances.OdometryDrift`; rate 0 for perfect odometry).
    """

    def __init__(self, drift: OdometryDrift | GyroBiasDrift) -> None:
        self.drift = drift

    def read(self, true_pose: Pose2D, t: float) -> Pose2D:
        """Odometry pose (odom frame) at sim time ``t`` [s] for the true map pose."""
        return self.drift.apply(true_pose, t)
