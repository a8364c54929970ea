"""Fair baselines: the collision-monitor blend and the operator-only CBF filter."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bsc_qp import BlendedQPController, ConstantAlpha, DifferentialDrive, Pose2D, Twist
from bsc_qp.baselines import CollisionMonitorBlend, MonitorConfig, OperatorCBFFilter
from bsc_qp.baselines.collision_monitor import monitor_action
from bsc_qp.kinematics import integrate_arc

TB = DifferentialDrive.turtlebot2()
JACKAL = DifferentialDrive.jackal()
POSE = Pose2D(0.0, 0.0, 0.0)
WALL_Y = np.linspace(-2.0, 2.0, 401)


def wall_at(x: float) -> np.ndarray:
    return np.column_stack((np.full(WALL_Y.shape, x), WALL_Y))


def test_operator_cbf_passes_the_operator_and_ignores_the_agent() -> None:
    f = OperatorCBFFilter(TB)
    f.reset(Twist(0.3, 0.2))
    a = f.step(pose=POSE, operator=Twist(0.32, 0.25), autonomy=Twist(-0.5, 1.0), goal=(3.0, 0.0),
               obstacles=None, dt=0.05)
    g = OperatorCBFFilter(TB)
    g.reset(Twist(0.3, 0.2))
    b = g.step(pose=POSE, operator=Twist(0.32, 0.25), autonomy=None, goal=None, obstacles=None, dt=0.05)
    assert a.alpha == 0.0 and not a.fallback
    assert a.command.v == pytest.approx(0.32, abs=1e-7) and a.command.w == pytest.approx(0.25, abs=1e-7)
    assert (a.command.v, a.command.w) == pytest.approx((b.command.v, b.command.w), abs=1e-12)


def test_operator_cbf_brakes_without_an_operator() -> None:
    f = OperatorCBFFilter(TB)
    f.reset(Twist(0.5, 0.0))
    r = f.step(pose=POSE, operator=Twist(0.5, 0.0), autonomy=Twist(0.5, 0.0), goal=None, obstacles=None,
               dt=0.05, operator_age_s=2.0)
    assert r.fallback and r.command.v == pytest.approx(0.5 - TB.max_linear_accel * 0.05)


def test_operator_cbf_keeps_the_safety_distance_under_full_throttle() -> None:
    f = OperatorCBFFilter(TB)
    wall = wall_at(2.0)
    pose = Pose2D(0.0, 0.0, 0.0)
    for _ in range(400):
        r = f.step(pose=pose, operator=Twist(TB.max_linear, 0.0), autonomy=None, goal=None,
                   obstacles=pose.to_local(wall), dt=0.05)
        pose = integrate_arc(pose, r.command.v, r.command.w, 0.05)
        assert 2.0 - pose.x - TB.radius >= 0.05 - 1e-4
    assert 2.0 - pose.x - TB.radius < 0.1


@pytest.mark.parametrize("alpha", [0.0, 0.3, 0.8, 1.0])
def test_default_qp_is_the_cbf_filter_of_the_linear_blend(alpha: float) -> None:
    """The algebra in bsc_qp.baselines: qp(op, ag) == CBF filter of u_lin = (1 - a) u_op + a u_ag."""
    rng = np.random.default_rng(7)
    for _ in range(50):
        op = Twist(float(rng.uniform(-0.2, 0.7)), float(rng.uniform(-2.0, 2.0)))
        ag = Twist(float(rng.uniform(-0.2, 0.7)), float(rng.uniform(-2.0, 2.0)))
        prev = Twist(float(rng.uniform(0.0, 0.6)), float(rng.uniform(-1.0, 1.0)))
        pose = Pose2D(*rng.uniform(-1, 1, 2), float(rng.uniform(-math.pi, math.pi)))
        obs = rng.uniform(-1.0, 1.0, (12, 2))
        obs = obs[np.hypot(obs[:, 0], obs[:, 1]) > TB.radius + 0.1]
        lin = Twist((1 - alpha) * op.v + alpha * ag.v, (1 - alpha) * op.w + alpha * ag.w)
        qp = BlendedQPController(TB, alpha=ConstantAlpha(alpha))
        flt = OperatorCBFFilter(TB)
        qp.reset(prev)
        flt.reset(prev)
        a = qp.step(pose=pose, operator=op, autonomy=ag, goal=None, obstacles=obs, dt=0.05)
        b = flt.step(pose=pose, operator=lin, autonomy=None, goal=None, obstacles=obs, dt=0.05)
        assert (a.command.v, a.command.w) == pytest.approx((b.command.v, b.command.w), abs=1e-7)


def test_monitor_stops_only_when_translating_into_the_stop_box() -> None:
    r = TB.radius
    pts = np.array([[r + 0.05, y] for y in np.linspace(-0.1, 0.1, 5)])
    assert monitor_action(pts, 0.3, 0.0, r, MonitorConfig())[1] == "stop"
    assert monitor_action(pts, -0.3, 0.0, r, MonitorConfig())[1] != "stop"  # reversing away
    scale, action = monitor_action(pts, 0.0, 1.0, r, MonitorConfig())  # turning in place
    assert action == "slowdown" and scale == pytest.approx(0.3)


def test_monitor_slowdown_zone_and_ratio() -> None:
    r = TB.radius
    pts = np.array([[0.0, r + 0.15 + 0.001 * k] for k in range(5)])  # beside the robot, inside +-(r + 0.2)
    assert monitor_action(pts, 0.3, 0.0, r, MonitorConfig()) == (pytest.approx(0.3), "slowdown")
    assert monitor_action(pts, 0.3, 0.0, r, MonitorConfig(slowdown_ratio=0.5))[0] == pytest.approx(0.5)
    assert monitor_action(pts[:3], 0.3, 0.0, r, MonitorConfig()) == (1.0, None)  # fewer than min_points


def test_monitor_approach_ratio_follows_nav2_loop() -> None:
    """Wall 0.5 m beyond the footprint, v = 0.5 m/s: the footprint first overlaps >= 6 points at the
    projected time 1.1 s (t = 1.0 s only touches it), Nav2 returns the loop time 1.0 s: scale 1.0 / 2.0."""
    r = TB.radius
    wall = wall_at(r + 0.5 + 1e-3)
    scale, action = monitor_action(wall, 0.5, 0.0, r, MonitorConfig(stop_margin_m=0.0, slowdown_margin_m=0.0))
    assert action == "approach"
    assert scale == pytest.approx(1.0 / 2.0)
    assert monitor_action(wall, 0.1, 0.0, r, MonitorConfig(stop_margin_m=0.0, slowdown_margin_m=0.0)) == (1.0, None)


def test_collision_monitor_blend_stays_within_limits_and_stops_short_of_a_wall() -> None:
    c = CollisionMonitorBlend(JACKAL, alpha=ConstantAlpha(0.5))
    wall = wall_at(3.0)
    pose = Pose2D(0.0, 0.0, 0.0)
    prev = np.zeros(2)
    seen = set()
    for _ in range(300):
        r = c.step(pose=pose, operator=Twist(JACKAL.max_linear, 0.1), autonomy=Twist(JACKAL.max_linear, -0.1),
                   goal=None, obstacles=pose.to_local(wall), dt=0.05)
        u = JACKAL.twist_to_u(r.command)
        assert JACKAL.is_within_limits(u, prev, 0.05, tol=1e-9)
        prev = u
        seen.add(r.status)
        pose = integrate_arc(pose, r.command.v, r.command.w, 0.05)
        assert 3.0 - pose.x > JACKAL.radius
    assert "monitor_approach" in seen or "monitor_stop" in seen
    assert c.last_command == r.command


def test_collision_monitor_blend_rejects_a_bad_config() -> None:
    from bsc_qp import ConfigurationError

    with pytest.raises(ConfigurationError, match="slowdown_ratio"):
        MonitorConfig(slowdown_ratio=1.5)
    with pytest.raises(ConfigurationError, match="monitor"):
        CollisionMonitorBlend(TB, monitor="nav2")  # type: ignore[arg-type]


def test_control_benchmark_paired_table_on_a_tiny_grid(tmp_path) -> None:
    """The benchmark runs qp against every baseline, pairs by (cell, seed), and Holm-corrects."""
    import importlib.util
    import json
    from pathlib import Path

    path = Path(__file__).resolve().parent.parent / "benchmarks" / "bench_control.py"
    spec = importlib.util.spec_from_file_location("bench_control", path)
    mod = importlib.util.module_from_spec(spec)
    assert spec.loader is not None
    spec.loader.exec_module(mod)
    code = mod.main(["--seeds", "1", "--scenarios", "doorway", "--delays", "0", "--drifts", "0,0.3",
                     "--drift-models", "gyro-bias,frame-rotation", "--controllers", "qp,operator-cbf,linear-stop",
                     "--jobs", "1", "--out", str(tmp_path)])
    assert code == 0
    summary = json.loads((tmp_path / "control.json").read_text())
    assert summary["n_runs"] == 1 * 2 * 2 * 3
    rows = summary["paired"]
    assert {r["baseline"] for r in rows} == {"operator-cbf", "linear-stop"}
    assert all(r["n"] <= 4 for r in rows) and all(r["p_holm"] >= r["p"] or r["p"] != r["p"] for r in rows)
    assert {c["drift_model"] for c in summary["cells"]} == {"gyro-bias", "frame-rotation"}
    assert "qp against each controller" in (tmp_path / "control.md").read_text()
