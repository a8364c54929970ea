"""Tests of the DWA agent (bsc_qp.sim.autonomy) on a kinematic point-robot loop."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bsc_qp.exceptions import ConfigurationError
from bsc_qp.kinematics import DifferentialDrive
from bsc_qp.sim.autonomy import DWAAgent, DWAConfig
from bsc_qp.types import Pose2D, Twist

TURTLEBOT = DifferentialDrive.turtlebot2()
JACKAL_1MS = DifferentialDrive.jackal(max_linear=1.0, max_linear_accel=2.0, max_angular_accel=3.0)


def _wall(x: float, y0: float, y1: float, step: float = 0.05) -> np.ndarray:
    ys = np.arange(y0, y1 + 1e-9, step)
    return np.column_stack((np.full_like(ys, x), ys))


def _hwall(y: float, x0: float, x1: float, step: float = 0.05) -> np.ndarray:
    xs = np.arange(x0, x1 + 1e-9, step)
    return np.column_stack((xs, np.full_like(xs, y)))


def wall_with_gap(x: float = 2.0, half_gap: float = 0.5, span: float = 3.0, centre: float = 0.0) -> np.ndarray:
    pts = _wall(x, -span, span)
    return pts[np.abs(pts[:, 1] - centre) >= half_gap - 1e-9]


def post(cx: float = 2.0, cy: float = 0.0, r: float = 0.1, n: int = 16) -> np.ndarray:
    a = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    return np.column_stack((cx + r * np.cos(a), cy + r * np.sin(a)))


def drive(
    robot: DifferentialDrive,
    world_pts: np.ndarray,
    goal: tuple[float, float],
    *,
    start: Pose2D = Pose2D(0.0, 0.0, 0.0),  # noqa: B008
    route: list[tuple[float, float]] | None = None,
    time_s: float = 30.0,
    scan_range_m: float = 4.0,
    agent: DWAAgent | None = None,
) -> dict:
    """Closed loop: scan = world points within range, in the robot frame; exact arc integration."""
    agent = agent or DWAAgent(robot)
    dt = agent.config.dt
    pose, cmd = start, Twist(0.0, 0.0)
    min_clear = math.inf
    poses = [pose]
    cmds = []
    reached = False
    for _ in range(int(time_s / dt)):
        local = pose.to_local(world_pts) if len(world_pts) else np.zeros((0, 2))
        local = local[np.hypot(local[:, 0], local[:, 1]) < scan_range_m]
        new = agent.plan(pose, goal, local, cmd, route)
        u, u_prev = robot.twist_to_u(new), robot.twist_to_u(cmd)
        assert new.is_finite()
        assert robot.is_within_limits(u, u_prev, dt, tol=1e-7)
        cmd = new
        cmds.append(cmd)
        pose = robot.integrate(pose, cmd, dt)
        poses.append(pose)
        if len(world_pts):
            min_clear = min(min_clear, float(np.min(np.hypot(world_pts[:, 0] - pose.x, world_pts[:, 1] - pose.y))))
        if math.hypot(goal[0] - pose.x, goal[1] - pose.y) < 0.15:
            reached = True
            break
    return {"reached": reached, "min_clear": min_clear, "poses": poses, "cmds": cmds, "agent": agent}


@pytest.mark.parametrize("robot", [TURTLEBOT, JACKAL_1MS], ids=["turtlebot", "jackal"])
@pytest.mark.parametrize(
    "name, pts, goal",
    [
        ("gap", wall_with_gap(), (4.0, 0.3)),
        ("offset_gap", wall_with_gap(centre=0.3), (4.0, -0.5)),
        ("post", post(), (4.0, 0.3)),
        ("two_posts", np.vstack((post(1.5, 0.0), post(3.0, 0.5))), (4.5, 0.3)),
    ],
)
def test_reaches_goal_without_touching_points(robot: DifferentialDrive, name: str, pts: np.ndarray, goal) -> None:
    out = drive(robot, pts, goal)
    assert out["reached"], f"{name}: ended at {out['poses'][-1]}"
    assert out["min_clear"] > robot.radius


def test_follows_route_through_l_corridor() -> None:
    step = 0.05
    pts = np.vstack(
        (
            _hwall(-0.6, -0.5, 3.6, step),
            _hwall(0.6, -0.5, 2.4, step),
            _wall(2.4, 0.6, 4.0, step),
            _wall(3.6, -0.6, 4.0, step),
        )
    )
    route = [(3.0, 0.0), (3.0, 3.5)]
    agent = DWAAgent(TURTLEBOT)
    out = drive(TURTLEBOT, pts, (3.0, 3.5), route=route, agent=agent)
    assert out["reached"]
    assert out["min_clear"] > TURTLEBOT.radius
    assert agent.route.index == 1
    agent.reset()
    assert agent.route.index == 0 and agent.recoveries == 0


def test_no_obstacles_drives_straight_and_stops_at_goal() -> None:
    out = drive(TURTLEBOT, np.zeros((0, 2)), (3.0, 0.0), time_s=20.0)
    assert out["reached"]
    ys = np.array([p.y for p in out["poses"]])
    assert np.max(np.abs(ys)) < 0.01
    # once at the goal it commands a stop (decelerating within limits)
    agent = DWAAgent(TURTLEBOT)
    cmd = Twist(0.0, 0.0)
    for _ in range(5):
        cmd = agent.plan(Pose2D(3.0, 0.0, 0.0), (3.02, 0.0), np.zeros((0, 2)), cmd)
    assert cmd.v == 0.0 and cmd.w == 0.0


def test_leaves_a_dead_end_toward_a_goal_behind_it() -> None:
    # U-shaped pocket open toward -x; the robot starts inside, the goal is behind its back wall
    pts = np.vstack((_wall(1.5, -0.6, 0.6), _hwall(-0.6, -1.0, 1.5), _hwall(0.6, -1.0, 1.5)))
    agent = DWAAgent(TURTLEBOT)
    out = drive(TURTLEBOT, pts, (4.0, 0.0), time_s=40.0, agent=agent)
    assert out["reached"]
    assert out["min_clear"] > TURTLEBOT.radius
    assert agent.replans > 0


def _assert_keeps_moving(poses: list[Pose2D], dt: float, window_s: float = 8.0) -> None:
    xs = np.array([p.x for p in poses])
    ys = np.array([p.y for p in poses])
    ths = np.array([p.theta for p in poses])
    window = int(window_s / dt)
    for k in range(0, len(poses) - window, window):
        moved = np.ptp(xs[k : k + window]) + np.ptp(ys[k : k + window]) + np.ptp(ths[k : k + window])
        assert moved > 0.05, f"sat still from t = {k * dt:.1f} s"


def test_boxed_in_triggers_recovery_and_keeps_moving() -> None:
    # closed pen around the robot, goal outside: no plan exists, the agent must not freeze against a wall
    pen = np.vstack((_wall(1.2, -1.2, 1.2), _wall(-1.2, -1.2, 1.2), _hwall(-1.2, -1.2, 1.2), _hwall(1.2, -1.2, 1.2)))
    agent = DWAAgent(TURTLEBOT)
    out = drive(TURTLEBOT, pen, (4.0, 0.0), time_s=40.0, agent=agent)
    assert not out["reached"]
    assert out["min_clear"] > TURTLEBOT.radius
    assert agent.recoveries >= 2
    _assert_keeps_moving(out["poses"], agent.config.dt)
    agent.reset()
    assert agent.recoveries == 0 and agent.replans == 0 and not agent.in_recovery


def test_recovery_is_decisive_when_the_executed_command_is_held_near_zero() -> None:
    # Blended control: the executed twist is the blend with an operator who flips his yaw rate, and the robot
    # does not move. A window centred on that twist kept the agent's proposals near zero; the recovery must
    # turn at a meaningful rate (ramped from its own commands) and then drive, whatever the executed twist.
    robot = TURTLEBOT
    agent = DWAAgent(robot)
    c = agent.config
    pose = Pose2D(0.0, 0.0, 0.0)
    # a post just ahead-right, the goal straight through it, free space to the left
    pts = pose.to_local(post(0.45, -0.12, r=0.15, n=24))
    prev = Twist(0.0, 0.0)
    outs, in_rec = [], []
    for k in range(int((c.stuck_time_s + c.recovery_time_s) / c.dt)):
        current = Twist(0.0, 0.8 if (k // 10) % 2 else -0.8)  # the operator's flipping yaw rate, robot parked
        out = agent.plan(pose, (3.0, -0.5), pts, current)
        if agent.in_recovery:
            assert robot.is_within_limits(robot.twist_to_u(out), robot.twist_to_u(prev), c.dt, tol=1e-7)
        outs.append(out)
        in_rec.append(agent.in_recovery)
        prev = out
    assert agent.recoveries >= 1
    rec = [o for o, r in zip(outs, in_rec, strict=True) if r]
    assert rec
    w = np.array([o.w for o in rec])
    assert np.max(np.abs(w)) >= 0.9 * c.recovery_turn_fraction * robot.max_angular
    big = np.sign(w[np.abs(w) > 0.2])
    assert np.count_nonzero(np.diff(big)) <= 1  # at most the ramp out of the pre-recovery command, no flipping


def test_recovery_that_times_out_does_not_chain_into_the_next() -> None:
    # Blended control can cancel a recovery's turn (the agent spins one way, the operator the other): the robot
    # stays parked and the recovery times out. Its own turn in place is not idling, so normal planning must get
    # stuck_time_s before the next recovery; counted as idle it chained recoveries back to back (the dynamic
    # study's lab runs: 11 in a row, 45 s of the agent commanding v = 0).
    robot = TURTLEBOT
    agent = DWAAgent(robot)
    c = agent.config
    pose = Pose2D(0.0, 0.0, 0.0)
    pts = pose.to_local(post(0.45, -0.12, r=0.15, n=24))
    in_rec = []
    for _ in range(int((2.0 * c.stuck_time_s + c.recovery_time_s + 1.0) / c.dt)):
        agent.plan(pose, (3.0, -0.5), pts, Twist(0.0, 0.0))  # executed command held at zero, robot parked
        in_rec.append(agent.in_recovery)
    flags = np.asarray(in_rec, dtype=int)
    starts, ends = np.flatnonzero(np.diff(flags) == 1) + 1, np.flatnonzero(np.diff(flags) == -1) + 1
    assert len(starts) >= 1 and len(ends) >= 1 and ends[0] > starts[0]
    assert (ends[0] - starts[0]) * c.dt >= c.recovery_time_s - 2.0 * c.dt  # timed out: the escape was never reached
    later = starts[starts > ends[0]]
    gap_s = ((later[0] if len(later) else len(flags)) - ends[0]) * c.dt
    assert gap_s >= c.stuck_time_s - 2.0 * c.dt


def test_unreachable_goal_keeps_moving_without_collision() -> None:
    # the goal sits inside a closed box: the agent can never get there and must not freeze
    box = np.vstack((_wall(2.0, -0.8, 0.8), _wall(3.6, -0.8, 0.8), _hwall(-0.8, 2.0, 3.6), _hwall(0.8, 2.0, 3.6)))
    agent = DWAAgent(TURTLEBOT)
    out = drive(TURTLEBOT, box, (2.8, 0.0), time_s=25.0, agent=agent)
    assert not out["reached"]
    assert out["min_clear"] > TURTLEBOT.radius
    _assert_keeps_moving(out["poses"], agent.config.dt)


@pytest.mark.parametrize("robot", [TURTLEBOT, DifferentialDrive.jackal()], ids=["turtlebot", "jackal"])
def test_output_finite_and_within_limits_on_odd_inputs(robot: DifferentialDrive) -> None:
    rng = np.random.default_rng(3)
    agent = DWAAgent(robot)
    dt = agent.config.dt
    cases = [
        np.zeros((0, 2)),
        np.zeros((5, 2)),  # points on top of the robot
        np.array([[0.05, 0.0], [0.0, 0.1]]),  # inside the footprint
        np.array([[np.nan, 1.0], [np.inf, 0.0], [1.0, 0.0]]),
        rng.uniform(-3.0, 3.0, size=(180, 2)),
        np.array([[1e9, -1e9]]),
    ]
    currents = [
        Twist(0.0, 0.0),
        Twist(robot.max_linear, 0.0),
        Twist(-robot.max_linear, robot.max_angular),
        Twist(5.0 * robot.max_linear, -9.0),
        Twist(float("nan"), float("inf")),
    ]
    for pts in cases:
        for cur in currents:
            for goal in [(2.0, 1.0), (0.0, 0.0), (-3.0, 0.0), (float("nan"), 0.0)]:
                out = agent.plan(Pose2D(0.0, 0.0, 0.3), goal, pts, cur, route=[(1.0, 0.0), goal])
                assert out.is_finite()
                assert out.vy == 0.0
                u = robot.twist_to_u(out)
                prev = robot.clamp_to_velocity_limits(np.nan_to_num(robot.twist_to_u(cur), nan=0.0, posinf=0.0))
                assert robot.is_within_limits(u, prev, dt, tol=1e-7)
    out = agent.plan(Pose2D(float("nan"), 0.0, 0.0), (1.0, 0.0), np.zeros((0, 2)), Twist(0.2, 0.0))
    assert out.is_finite() and out.v < 0.2


def test_deterministic() -> None:
    pts = np.vstack((wall_with_gap(), post(1.0, 0.4)))
    a = drive(TURTLEBOT, pts, (4.0, 0.3), time_s=5.0)
    b = drive(TURTLEBOT, pts, (4.0, 0.3), time_s=5.0)
    assert [(c.v, c.w) for c in a["cmds"]] == [(c.v, c.w) for c in b["cmds"]]


def test_points_method_agrees_on_a_scene() -> None:
    out = drive(TURTLEBOT, wall_with_gap(), (4.0, 0.3), agent=DWAAgent(TURTLEBOT, DWAConfig(clearance_method="points")))
    assert out["reached"] and out["min_clear"] > TURTLEBOT.radius


def test_bad_config_raises() -> None:
    with pytest.raises(ConfigurationError):
        DWAConfig(dt=0.0)
    with pytest.raises(ConfigurationError):
        DWAConfig(clearance_method="kdtree")
    with pytest.raises(ConfigurationError):
        DWAConfig(samples_v=1)
