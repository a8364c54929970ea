"""Tests of the simulated operators (bsc_qp.sim.operators)."""

from __future__ import annotations

import dataclasses
import math
from collections import deque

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


# ---------------------------------------------------------------- latency adaptation
def drive_delayed(
    op: SimulatedOperator, delay_s: float, time_s: float = 40.0, route_end: tuple[float, float] = (3.0, 3.0)
) -> tuple[Pose2D, list[Twist], float]:
    """Drive through a fixed input delay line (a deque of commands); returns final pose, sent commands, end time."""
    n_delay = int(round(delay_s / DT))
    line: deque[Twist] = deque([Twist(0.0, 0.0)] * n_delay)
    pose, sent = Pose2D(0.0, 0.0, 0.0), []
    t_end = time_s
    for k in range(int(time_s / DT)):
        cmd = op.command(k * DT, pose, np.zeros((0, 2)))
        sent.append(cmd)
        line.append(cmd)
        pose = TURTLEBOT.integrate(pose, line.popleft(), DT)
        if op.arrived and math.hypot(pose.x - route_end[0], pose.y - route_end[1]) < 0.3:
            t_end = (k + 1) * DT
            break
    return pose, sent, t_end


def sign_changes(cmds: list[Twist], hysteresis: float = 0.1) -> int:
    last, count = 0, 0
    for c in cmds:
        s = 1 if c.w > hysteresis else (-1 if c.w < -hysteresis else 0)
        if s:
            count += last != 0 and s != last
            last = s
    return count


def test_adapted_operator_follows_l_route_through_1s_delay_without_oscillating() -> None:
    base = dict(steering_noise_rad_per_s=0.0, caution_speed_per_s=0.3, caution_steer_per_s=0.3, wait_fraction=0.0)
    runs = {}
    for comp in (1.0, 0.0):
        params = OperatorParams(latency_compensation=comp, **base)
        op = SimulatedOperator(params, TURTLEBOT, L_ROUTE, np.random.default_rng(0), perceived_latency_s=1.0)
        runs[comp] = drive_delayed(op, 1.0)
    pose, sent, t_end = runs[1.0]
    assert math.hypot(pose.x - 3.0, pose.y - 3.0) < 0.3
    assert t_end < 40.0
    assert sign_changes(sent) / t_end <= 0.2  # a few corrections, no pilot-induced oscillation
    for cmd in sent:
        assert_within_limits(TURTLEBOT, cmd)
    _, sent0, t_end0 = runs[0.0]
    assert sign_changes(sent0) / t_end0 > 2.0 * max(sign_changes(sent) / t_end, 0.05)
    assert t_end0 > t_end  # steering from the stale view: slower (here: circles, does not arrive in 40 s)


def test_caution_slows_down_with_latency() -> None:
    params = OperatorParams(reaction_time_s=0.0, steering_noise_rad_per_s=0.0, caution_speed_per_s=0.5)
    route = [(0.0, 0.0), (10.0, 0.0)]
    v = []
    for lat in (0.0, 1.0, 2.0):
        op = SimulatedOperator(params, TURTLEBOT, route, np.random.default_rng(0), perceived_latency_s=lat)
        v.append(op.command(0.0, Pose2D(0.0, 0.0, 0.0), np.zeros((0, 2))).v)
    assert v[0] > v[1] > v[2] > 0.0
    assert v[1] == pytest.approx(v[0] / 1.5)


def test_forward_model_predicts_the_effect_of_sent_commands() -> None:
    # full compensation: the operator steers from seen pose + its last L seconds of commands
    params = OperatorParams(
        reaction_time_s=0.0, steering_noise_rad_per_s=0.0, latency_compensation=1.0, model_trust_tolerance_m=100.0
    )
    op = SimulatedOperator(params, TURTLEBOT, L_ROUTE, np.random.default_rng(0), perceived_latency_s=1.0)
    seen = Pose2D(0.0, 0.0, 0.0)
    sent = [op.command(k * DT, seen, np.zeros((0, 2))) for k in range(40)]  # view frozen: robot "not moving"
    pred, _ = op.model.predict(40 * DT, seen)
    expect = seen
    for c in sent[-int(1.0 / DT) :]:
        expect = TURTLEBOT.integrate(expect, c, DT)
    # the model averages commands over 0.2 s chunks: close to the exact integration, not equal
    assert (pred.x, pred.y, pred.theta) == pytest.approx((expect.x, expect.y, expect.theta), abs=0.02)
    assert pred.x > 0.2


@pytest.mark.parametrize("params", [OperatorParams(), *sample_operators(3, seed=2)])
def test_zero_perceived_latency_reproduces_the_unadapted_operator(params: OperatorParams) -> None:
    a = SimulatedOperator(params, TURTLEBOT, L_ROUTE, np.random.default_rng(5))
    b = SimulatedOperator(params, TURTLEBOT, L_ROUTE, np.random.default_rng(5), perceived_latency_s=0.0)
    # the adaptation traits do nothing without latency
    other = dataclasses.replace(params, latency_compensation=0.0, caution_speed_per_s=2.0, wait_fraction=0.9)
    c = SimulatedOperator(other, TURTLEBOT, L_ROUTE, np.random.default_rng(5))
    runs = [[(x.v, x.w) for x in drive(op, time_s=20.0)[1]] for op in (a, b, c)]
    assert runs[0] == runs[1] == runs[2]


def test_sampled_latency_traits_leave_the_other_traits_unchanged() -> None:
    ops = sample_operators(12, seed=0)
    assert len({p.latency_compensation for p in ops}) == 12
    assert all(0.0 <= p.latency_compensation <= 1.0 and p.caution_speed_per_s > 0.0 for p in ops)
    assert any(p.wait_fraction > 0.0 for p in ops) and any(p.wait_fraction == 0.0 for p in ops)
    assert sample_operators(12, seed=0) == ops
    # the pre-latency traits come from the same stream as before (first operator, seed 0)
    rng = np.random.default_rng(0)
    assert ops[0].reaction_time_s == float(np.clip(rng.normal(0.30, 0.07), 0.18, 0.6))


def test_delayed_drive_is_deterministic_with_the_seed() -> None:
    params = sample_operators(1, seed=4)[0]
    runs = []
    for seed in (3, 3, 4):
        op = SimulatedOperator(params, TURTLEBOT, L_ROUTE, np.random.default_rng(seed), perceived_latency_s=1.5)
        runs.append([(c.v, c.w) for c in drive_delayed(op, 1.5, time_s=8.0)[1]])
    assert runs[0] == runs[1]
    assert runs[0] != runs[2]


def test_bad_latency_raises() -> None:
    with pytest.raises(ConfigurationError):
        SimulatedOperator(OperatorParams(), TURTLEBOT, L_ROUTE, np.random.default_rng(0), perceived_latency_s=-1.0)
    with pytest.raises(ConfigurationError):
        OperatorParams(latency_compensation=1.5)


@pytest.mark.parametrize(
    ("params", "golden"),
    [
        (OperatorParams(), (115.98324950336261, 42.90683105845351, 2.985585149515108, 2.9083372192704644)),
        (
            sample_operators(3, seed=2)[1],
            (120.13004905695573, 54.7692949930001, 2.9730904706431445, 2.9528681417132407),
        ),
    ],
)
def test_no_latency_matches_the_operator_before_latency_adaptation(
    params: OperatorParams, golden: tuple[float, float, float, float]
) -> None:
    # golden: sum v, sum |w| over 20 s and the final pose, recorded with the operator as it was before the
    # latency adaptation was added (commit 43b4b81), same route, generator seed and drive loop
    op = SimulatedOperator(params, TURTLEBOT, L_ROUTE, np.random.default_rng(5))
    pose, cmds = drive(op, time_s=20.0)
    got = (sum(c.v for c in cmds), sum(abs(c.w) for c in cmds), pose.x, pose.y)
    assert got == pytest.approx(golden, rel=1e-12, abs=1e-12)
