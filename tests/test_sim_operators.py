"""Tests of the simulated operators (bsc_qp.sim.operators)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from bsc_qp.exceptions import ConfigurationError
from bsc_qp.kinematics import DifferentialDrive
from bsc_qp.sim.operators import OperatorParams, SimulatedOperator, sample_operators
from bsc_qp.types import Pose2D, Twist

TURTLEBOT = DifferentialDrive.turtlebot2()
L_ROUTE = [(0.0, 0.0), (3.0, 0.0), (3.0, 3.0)]
DT = 0.05


def drive(
    op: SimulatedOperator,
    robot: DifferentialDrive = TURTLEBOT,
    start: Pose2D = Pose2D(0.0, 0.0, 0.0),  # noqa: B008
    time_s: float = 30.0,
) -> tuple[Pose2D, list[Twist]]:
    pose, cmds = start, []
    for k in range(int(time_s / DT)):
        cmd = op.command(k * DT, pose, np.zeros((0, 2)))
        cmds.append(cmd)
        pose = robot.integrate(pose, cmd, DT)
    return pose, cmds


def assert_within_limits(robot: DifferentialDrive, cmd: Twist) -> None:
    assert cmd.is_finite()
    assert cmd.vy == 0.0
    assert robot.is_within_limits(robot.twist_to_u(cmd), None, DT, tol=1e-9)


@pytest.mark.parametrize("params", [OperatorParams(), *sample_operators(6, seed=1)])
def test_follows_l_route_to_the_end_and_stops(params: OperatorParams) -> None:
    op = SimulatedOperator(params, TURTLEBOT, L_ROUTE, np.random.default_rng(0))
    pose, cmds = drive(op)
    assert math.hypot(pose.x - 3.0, pose.y - 3.0) < 0.3
    assert op.arrived
    for cmd in cmds:
        assert_within_limits(TURTLEBOT, cmd)
    # it stopped: the last second of commands is (noise-free) zero
    assert all(c.v == 0.0 and c.w == 0.0 for c in cmds[-int(1.0 / DT) :])
    # it went round the corner, not across it
    assert max(c.v for c in cmds) > 0.3


def test_noise_is_deterministic_given_the_seed() -> None:
    params = OperatorParams(steering_noise_rad_per_s=0.3)
    runs = []
    for seed in (7, 7, 8):
        op = SimulatedOperator(params, TURTLEBOT, L_ROUTE, np.random.default_rng(seed))
        _, cmds = drive(op, time_s=5.0)
        runs.append([(c.v, c.w) for c in cmds])
    assert runs[0] == runs[1]
    assert runs[0] != runs[2]


def test_reset_restarts_route_and_buffer() -> None:
    op = SimulatedOperator(OperatorParams(steering_noise_rad_per_s=0.0), TURTLEBOT, L_ROUTE, np.random.default_rng(0))
    first = [(c.v, c.w) for c in drive(op, time_s=6.0)[1]]
    op.reset()
    again = [(c.v, c.w) for c in drive(op, time_s=6.0)[1]]
    assert first == again


def test_sample_operators_deterministic_and_distinct() -> None:
    a = sample_operators(14, seed=3)
    b = sample_operators(14, seed=3)
    c = sample_operators(14, seed=4)
    assert a == b
    assert a != c
    assert len(a) == 14 and len(set(a)) == 14
    assert sample_operators(0, seed=0) == []
    for p in a:
        assert 0.18 <= p.reaction_time_s <= 0.6
        assert dataclasses.asdict(p)  # plain data (JSON-able numbers)
    with pytest.raises(ConfigurationError):
        sample_operators(-1, seed=0)


@pytest.mark.parametrize("reaction_time_s", [0.2, 0.5, 1.0])
def test_reaction_time_delays_the_response_to_a_route_change(reaction_time_s: float) -> None:
    params = OperatorParams(reaction_time_s=reaction_time_s, steering_noise_rad_per_s=0.0, deadzone_fraction=0.0)
    # straight route ahead; at t_change the robot is seen turned by 90 deg, so the route is to its right
    op = SimulatedOperator(params, TURTLEBOT, [(0.0, 0.0), (10.0, 0.0)], np.random.default_rng(0))
    t_change = 2.0
    first_turn = None
    for k in range(int(4.0 / DT)):
        t = k * DT
        seen = Pose2D(1.0, 0.0, 0.0) if t < t_change - 1e-9 else Pose2D(1.0, 0.0, math.pi / 2)
        cmd = op.command(t, seen, np.zeros((0, 2)))
        if t < t_change:
            assert abs(cmd.w) < 1e-9
        if first_turn is None and cmd.w < -0.1:
            first_turn = t
    assert first_turn is not None
    assert first_turn == pytest.approx(t_change + reaction_time_s, abs=DT + 1e-9)


def test_nothing_is_sent_before_the_first_reaction() -> None:
    op = SimulatedOperator(OperatorParams(reaction_time_s=0.4), TURTLEBOT, L_ROUTE, np.random.default_rng(0))
    cmds = [op.command(k * DT, Pose2D(0.0, 0.0, 0.0), np.zeros((0, 2))) for k in range(12)]
    assert all(c.v == 0.0 and c.w == 0.0 for c in cmds[:8])
    assert cmds[-1].v > 0.0


def test_slows_and_turns_away_near_obstacles_ahead() -> None:
    params = OperatorParams(reaction_time_s=0.0, steering_noise_rad_per_s=0.0)
    free = SimulatedOperator(params, TURTLEBOT, [(0.0, 0.0), (10.0, 0.0)], np.random.default_rng(0))
    v_free = free.command(0.0, Pose2D(0.0, 0.0, 0.0), np.zeros((0, 2))).v
    near_pts = np.array([[0.18 + 0.4, 0.05]])  # 0.4 m clearance ahead, slightly left
    op = SimulatedOperator(params, TURTLEBOT, [(0.0, 0.0), (10.0, 0.0)], np.random.default_rng(0))
    cmd = op.command(0.0, Pose2D(0.0, 0.0, 0.0), near_pts)
    assert 0.0 < cmd.v < v_free
    assert cmd.w < 0.0  # away from the point on the left
    op.reset()
    blocked = np.array([[0.23 + 0.12, 0.0]])  # footprint (+5 cm) front edge 0.12 m away: inside the stop distance
    assert op.command(0.0, Pose2D(0.0, 0.0, 0.0), blocked).v == 0.0
    op.reset()
    touching = np.array([[0.23 + 0.02, 0.0]])  # closer than half of it: backs off
    assert op.command(0.0, Pose2D(0.0, 0.0, 0.0), touching).v < 0.0
    # blocked while the route is to the side: turns on the spot toward the route
    side = SimulatedOperator(params, TURTLEBOT, [(0.0, 0.0), (0.0, 5.0)], np.random.default_rng(0))
    cmd = side.command(0.0, Pose2D(0.0, 0.0, 0.0), np.array([[0.35, -0.05]]))
    assert cmd.v == 0.0 and cmd.w > 0.0


def test_saturation_and_quantisation() -> None:
    jackal = DifferentialDrive.jackal()
    params = OperatorParams(
        reaction_time_s=0.0,
        steering_noise_rad_per_s=0.0,
        linear_saturation=0.5,
        angular_saturation=0.5,
        linear_steps=4,
        angular_steps=4,
        cruise_speed_m_per_s=3.0,
    )
    op = SimulatedOperator(params, jackal, L_ROUTE, np.random.default_rng(0))
    for k in range(200):
        cmd = op.command(k * DT, Pose2D(0.3 * math.sin(k), 0.2 * math.cos(k), 0.1 * k), np.zeros((0, 2)))
        assert_within_limits(jackal, cmd)
        assert abs(cmd.v) <= 0.5 * jackal.max_linear + 1e-12
        assert abs(cmd.w) <= 0.5 * jackal.max_angular + 1e-12
        for frac in (cmd.v / jackal.max_linear, cmd.w / jackal.max_angular):
            assert frac * 4 == pytest.approx(round(frac * 4), abs=1e-9)


def test_non_finite_percepts_give_finite_commands() -> None:
    op = SimulatedOperator(OperatorParams(reaction_time_s=0.0), TURTLEBOT, L_ROUTE, np.random.default_rng(0))
    pts = np.array([[np.nan, 0.0], [0.5, np.inf]])
    for k in range(5):
        assert_within_limits(TURTLEBOT, op.command(k * DT, Pose2D(0.0, 0.0, 0.0), pts))
    assert_within_limits(TURTLEBOT, op.command(1.0, Pose2D(float("nan"), 0.0, 0.0), np.zeros((0, 2))))


def test_bad_params_raise() -> None:
    with pytest.raises(ConfigurationError):
        OperatorParams(reaction_time_s=-0.1)
    with pytest.raises(ConfigurationError):
        OperatorParams(linear_saturation=1.5)
    with pytest.raises(ConfigurationError):
        OperatorParams(stop_distance_m=1.0, slowdown_distance_m=0.5)
    with pytest.raises(ConfigurationError):
        SimulatedOperator(OperatorParams(), TURTLEBOT, [], np.random.default_rng(0))
