"""Scan points on a person carry the person's velocity (robot-frame axes); the rest are static."""

import math

import numpy as np

from bsc_qp.sim.sensors import point_velocities
from bsc_qp.types import Pose2D


def test_points_on_a_person_move_with_the_person_in_robot_axes():
    pose = Pose2D(1.0, 2.0, math.pi / 2)  # facing +y on the map
    people_xy = np.array([[1.0, 4.0]])  # 2 m ahead
    people_v = np.array([[0.0, -1.0]])  # walking toward the robot (map -y)
    radius = np.array([0.25])
    points = np.array([[1.75, 0.0], [1.0, 1.0], [1.76, 0.1]])  # on the person's outline, a wall point, near the outline
    vel = point_velocities(pose, points, people_xy, people_v, radius, tolerance_m=0.05)
    np.testing.assert_allclose(vel[0], [-1.0, 0.0], atol=1e-12)  # toward the robot = -x in its frame
    np.testing.assert_allclose(vel[1], [0.0, 0.0])
    np.testing.assert_allclose(vel[2], [-1.0, 0.0], atol=1e-12)
    assert point_velocities(pose, points, np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0)).shape == points.shape
