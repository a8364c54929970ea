"""Kinematic models: Jacobians, nonholonomic rows, limits, exact integration."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from bsc_qp import ConfigurationError, DifferentialDrive, Omnidirectional, Pose2D, Twist, integrate_arc

MODELS = [DifferentialDrive.turtlebot2(), DifferentialDrive.jackal(), Omnidirectional(1.0, 2.0, 1.0, 2.0, 0.3)]


def _random_u(robot, rng, scale=1.0):
    return rng.uniform(-1, 1, robot.n_u) * robot.velocity_bounds() * scale


@pytest.mark.parametrize("robot", MODELS, ids=lambda r: type(r).__name__)
def test_jacobian_matches_finite_difference_of_integration(robot):
    rng = np.random.default_rng(0)
    eps = 1e-6
    for _ in range(50):
        pose = Pose2D(*rng.uniform(-5, 5, 2), rng.uniform(-math.pi, math.pi))
        u = _random_u(robot, rng)
        nxt = robot.integrate(pose, robot.u_to_twist(u), eps)
        fd = (nxt.as_array() - pose.as_array()) / eps
        np.testing.assert_allclose(fd, robot.jacobian(pose.theta) @ u, atol=1e-5)


@pytest.mark.parametrize("robot", MODELS, ids=lambda r: type(r).__name__)
def test_actuator_map_inverts_jacobian_and_nonholonomic_rows_vanish(robot):
    rng = np.random.default_rng(1)
    for th in rng.uniform(-4, 4, 20):
        J, K = robot.jacobian(th), robot.actuator_map(th)
        np.testing.assert_allclose(K @ J, np.eye(robot.n_u), atol=1e-12)
        A, b = robot.equality_rows(th)
        np.testing.assert_allclose(A @ J, 0.0, atol=1e-12)
        assert A.shape[0] == (1 if isinstance(robot, DifferentialDrive) else 0)


def test_diff_drive_jacobian_derivative_finite_difference():
    robot = DifferentialDrive.turtlebot2()
    u = np.array([0.4, 0.7])
    for th in np.linspace(-3, 3, 13):
        h = 1e-7
        dJ = (robot.jacobian(th + h) - robot.jacobian(th - h)) / (2 * h)
        np.testing.assert_allclose(dJ @ u, [-math.sin(th) * u[0], math.cos(th) * u[0], 0.0], atol=1e-7)


def _euler(pose, v, w, dt, vy=0.0, n=200000):
    x, y, th = pose.x, pose.y, pose.theta
    h = dt / n
    for _ in range(n):
        # midpoint rule per step
        tm = th + 0.5 * w * h
        x += (v * math.cos(tm) - vy * math.sin(tm)) * h
        y += (v * math.sin(tm) + vy * math.cos(tm)) * h
        th += w * h
    return x, y, th


@pytest.mark.parametrize(
    "v,w,vy", [(0.5, 0.0, 0.0), (0.5, 1.3, 0.0), (-0.3, -2.0, 0.0), (0.4, 0.9, 0.2), (0.0, 1e-12, 0.0)]
)
def test_integrate_arc_is_exact(v, w, vy):
    pose = Pose2D(1.0, -2.0, 0.7)
    got = integrate_arc(pose, v, w, 1.7, vy)
    ref = _euler(pose, v, w, 1.7, vy, n=20000)
    np.testing.assert_allclose(got.as_array(), ref, atol=1e-8)


def test_full_circle_returns_to_start():
    pose = Pose2D(0.3, 0.4, 0.1)
    w = 0.8
    end = integrate_arc(pose, 0.5, w, 2 * math.pi / w)
    np.testing.assert_allclose([end.x, end.y], [pose.x, pose.y], atol=1e-12)


@pytest.mark.parametrize("robot", MODELS, ids=lambda r: type(r).__name__)
@given(data=st.data())
def test_saturate_and_brake_always_within_limits(robot, data):
    seed = data.draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    u_prev = robot.clamp_to_velocity_limits(_random_u(robot, rng, 1.5))
    u = _random_u(robot, rng, 4.0)
    dt = float(rng.uniform(0.005, 0.3))
    out = robot.saturate(u, u_prev, dt)
    assert robot.is_within_limits(out, u_prev, dt, tol=1e-12)
    br = robot.brake(u_prev, dt)
    assert robot.is_within_limits(br, u_prev, dt, tol=1e-12)
    assert np.all(np.abs(br) <= np.abs(u_prev) + 1e-15)


def test_saturate_keeps_feasible_commands():
    robot = DifferentialDrive.turtlebot2()
    u = np.array([0.3, 0.5])
    np.testing.assert_array_equal(robot.saturate(u, u, 0.05), u)


def test_wheel_speed_rows():
    robot = DifferentialDrive.turtlebot2()
    r, l = robot.wheel_speeds(Twist(0.7, 0.0))
    assert r == pytest.approx(20.0) and l == pytest.approx(20.0)
    # full speed forward plus a turn exceeds one wheel's limit
    assert not robot.is_within_limits(np.array([0.7, 1.0]), None, 0.05)


@pytest.mark.parametrize("field", ["max_linear", "max_angular", "max_linear_accel", "radius", "wheel_radius"])
@pytest.mark.parametrize("bad", [-1.0, 0.0, float("nan"), float("inf")])
def test_bad_limits_raise_naming_the_field(field, bad):
    with pytest.raises(ConfigurationError, match=field):
        DifferentialDrive.turtlebot2(**{field: bad})


def test_presets_carry_cited_numbers():
    tb = DifferentialDrive.turtlebot2()
    assert (tb.max_linear, tb.wheel_radius, tb.track_width) == (0.7, 0.035, 0.230)
    assert "Kobuki" in DifferentialDrive.turtlebot2.__doc__
    jk = DifferentialDrive.jackal()
    assert jk.max_linear == 2.0 and "jackal_control" in DifferentialDrive.jackal.__doc__


@given(seed=st.integers(0, 2**32 - 1))
def test_diff_drive_fast_paths_match_generic_numpy(seed):
    from bsc_qp.kinematics import RobotModel

    robot = DifferentialDrive.turtlebot2()
    rng = np.random.default_rng(seed)
    u_prev = rng.uniform(-1.5, 1.5, 2) * robot.velocity_bounds()
    u = rng.uniform(-3, 3, 2) * robot.velocity_bounds()
    dt = float(rng.uniform(0.005, 0.3))
    np.testing.assert_allclose(robot.clamp_to_velocity_limits(u), RobotModel.clamp_to_velocity_limits(robot, u))
    np.testing.assert_allclose(robot.saturate(u, u_prev, dt), RobotModel.saturate(robot, u, u_prev, dt), atol=1e-12)
    np.testing.assert_allclose(robot.brake(u_prev, dt), RobotModel.brake(robot, u_prev, dt))
    for cand in (u, robot.saturate(u, u_prev, dt)):
        assert robot.is_within_limits(cand, u_prev, dt) == RobotModel.is_within_limits(robot, cand, u_prev, dt)
