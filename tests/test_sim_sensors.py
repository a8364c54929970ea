"""Laser scanner (numpy vs pymunk backends, robot frame, noise) and odometry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bsc_qp.exceptions import ConfigurationError
from bsc_qp.sim.disturbances import OdometryDrift
from bsc_qp.sim.scenarios import build_layout, load_scenario
from bsc_qp.sim.sensors import LaserScanner, Odometry, ScannerConfig
from bsc_qp.sim.world import World
from bsc_qp.types import Pose2D


def _world(name: str, seed: int = 0) -> tuple[World, Pose2D]:
    s = load_scenario(name)
    return World(build_layout(s, np.random.default_rng(seed)), s.robot_model(), s.start), s.start


@pytest.mark.parametrize("name", ["doorway", "construction", "lab"])
def test_numpy_and_pymunk_backends_agree(name):
    world, start = _world(name)
    fast = LaserScanner(world, ScannerConfig(beam_count=90, backend="numpy"))
    ref = LaserScanner(world, ScannerConfig(beam_count=90, backend="pymunk"))
    rng = np.random.default_rng(3)
    for _ in range(5):
        pose = Pose2D(start.x + rng.uniform(-0.3, 0.3), start.y + rng.uniform(-0.3, 0.3), rng.uniform(-3, 3))
        a, b = fast.ranges(pose), ref.ranges(pose)
        np.testing.assert_array_equal(np.isfinite(a), np.isfinite(b))
        np.testing.assert_allclose(a[np.isfinite(a)], b[np.isfinite(b)], atol=1e-9)


def test_scan_points_are_in_the_robot_frame():
    # doorway start (0, 0): hallway wall surface at y = 0.55 to the left, south wall surface at y = -0.65
    world, _ = _world("doorway")
    scanner = LaserScanner(world, ScannerConfig(beam_count=360, range_noise_m=0.0))
    pts = scanner.scan(Pose2D(0.0, 0.0, math.pi / 2))  # facing +y: the hallway wall is straight ahead
    ahead = pts[np.abs(pts[:, 1]) < 0.02]
    assert np.min(np.abs(ahead[ahead[:, 0] > 0, 0] - 0.55)) < 1e-9
    behind = ahead[ahead[:, 0] < 0]
    assert np.max(behind[:, 0]) == pytest.approx(-0.65, abs=1e-9)
    assert np.all(np.hypot(pts[:, 0], pts[:, 1]) <= scanner.config.max_range_m)


def test_scan_sees_people_and_wall_caps():
    world, start = _world("lab", seed=0)
    scanner = LaserScanner(world, ScannerConfig(beam_count=720, range_noise_m=0.0, max_range_m=20.0))
    person = world.people_positions()[0]
    pose = Pose2D(person[0] - 1.0, person[1], 0.0)
    r = scanner.ranges(pose)
    i = int(np.argmin(np.abs(scanner.angles_rad)))
    assert r[i] == pytest.approx(1.0 - world.people[0].radius_m, abs=1e-3)


def test_noise_is_seeded():
    world, start = _world("doorway")
    scanner = LaserScanner(world)
    a = scanner.scan(start, np.random.default_rng(5))
    b = scanner.scan(start, np.random.default_rng(5))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, scanner.scan(start))


def test_bad_backend():
    world, _ = _world("doorway")
    with pytest.raises(ConfigurationError, match="backend"):
        LaserScanner(world, ScannerConfig(backend="raytracer"))
    with pytest.raises(ConfigurationError, match="max_range_m"):
        LaserScanner(world, ScannerConfig(max_range_m=float("nan")))


def test_odometry_reads_through_the_drift():
    start = Pose2D(0.0, 0.0, 0.0)
    odo = Odometry(OdometryDrift(0.2, start))
    assert odo.read(Pose2D(1.0, 0.0, 0.0), 0.0) == Pose2D(1.0, 0.0, 0.0)
    assert odo.read(Pose2D(1.0, 0.0, 0.0), 5.0).theta == pytest.approx(1.0)
