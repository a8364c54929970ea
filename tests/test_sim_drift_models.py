"""Odometry drift models: gyro bias (dead reckoning) and frame rotation; the agent's control period."""

from __future__ import annotations

import math

import pytest

from bsc_qp import ConfigurationError, Pose2D
from bsc_qp.sim import Disturbance, run_episode
from bsc_qp.sim.disturbances import DRIFT_MODELS, GyroBiasDrift, OdometryDrift, make_drift

START = Pose2D(1.0, 2.0, 0.3)


def test_gyro_bias_standing_still_turns_the_heading_but_not_the_position() -> None:
    d = GyroBiasDrift(0.1, START)
    for k in range(1, 101):
        o = d.apply(START, 0.05 * k)
    assert (o.x, o.y) == (START.x, START.y)
    assert o.theta - START.theta == pytest.approx(0.1 * 5.0, abs=1e-12)


def test_frame_rotation_moves_a_robot_standing_still() -> None:
    away = Pose2D(START.x + 3.0, START.y, 0.0)
    d = OdometryDrift(0.1, START)
    o = d.apply(away, 10.0)
    assert math.hypot(o.x - away.x, o.y - away.y) == pytest.approx(2 * 3.0 * math.sin(0.5), rel=1e-12)
    assert d.apply(away, 20.0) != o  # keeps moving with time alone


def test_gyro_bias_straight_drive_bends_the_odometry_path_as_dead_reckoning_does() -> None:
    """Driving straight at v along x with bias b: odometry follows the arc of heading b t,
    endpoint ((v/b) sin(bT), (v/b)(1 - cos(bT))) from the start, up to the chord error O(dt)."""
    b, v, dt, n = 0.2, 0.5, 0.01, 1000
    start = Pose2D(0.0, 0.0, 0.0)
    d = GyroBiasDrift(b, start)
    for k in range(1, n + 1):
        o = d.apply(Pose2D(v * dt * k, 0.0, 0.0), dt * k)
    T = n * dt
    assert o.theta == pytest.approx(b * T, abs=1e-12)
    assert o.x == pytest.approx(v / b * math.sin(b * T), abs=5e-3)
    assert o.y == pytest.approx(v / b * (1 - math.cos(b * T)), abs=5e-3)
    # the error grows with the path: twice the path, more than twice the lateral error at small b T
    assert abs(o.y) > 0.4


def test_zero_drift_is_perfect_odometry_in_both_models() -> None:
    for model in DRIFT_MODELS:
        d = make_drift(model, 0.0, START)
        p = Pose2D(4.0, -1.0, 2.0)
        assert d.apply(p, 3.0) == p


def test_unknown_drift_model_is_a_configuration_error() -> None:
    with pytest.raises(ConfigurationError, match="drift_model"):
        Disturbance(drift_rad_per_s=0.1, drift_model="imu")
    with pytest.raises(ConfigurationError, match="drift_model"):
        make_drift("imu", 0.1, START)


def test_gyro_bias_reads_must_be_in_time_order() -> None:
    d = GyroBiasDrift(0.1, START)
    d.apply(START, 1.0)
    with pytest.raises(ConfigurationError):
        d.apply(START, 0.5)


def test_drift_models_differ_in_an_episode_and_record_their_name() -> None:
    recs = {m: run_episode("doorway", "qp", disturbance=Disturbance(drift_rad_per_s=0.3, drift_model=m), seed=1)
            for m in DRIFT_MODELS}
    a, b = (recs[m].series for m in DRIFT_MODELS)
    n = min(len(a["odom_x"]), len(b["odom_x"]))
    assert (a["odom_x"][:n] != b["odom_x"][:n]).any()
    for m, rec in recs.items():
        assert rec.to_dict()["disturbance"]["drift_model"] == m
        assert rec.metrics["robot_at_fault_collisions"] == 0


def test_agent_plans_with_the_control_period() -> None:
    from bsc_qp.sim import Episode

    ep = Episode("doorway", "qp", seed=0, control_hz=10.0, physics_hz=100.0, record_series=False)
    assert ep.agent is not None and ep.agent.config.dt == pytest.approx(0.1)
    ep.tick()
    assert ep.k == 1 and ep.end_t == pytest.approx(0.1)
