"""BlendedQPController: constraints hold, answers are exact, failures are safe."""

import math
import subprocess
import sys

import numpy as np
import pytest
import qpsolvers
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bsc_qp import (
    SAFE_DT_S,
    BlendedPrimaryTask,
    BlendedQPController,
    BscQPError,
    ConfigurationError,
    ConstantAlpha,
    DifferentialDrive,
    EnesBookAlpha,
    HeadingTask,
    InvalidInput,
    LinearBlendController,
    ObstacleBarrier,
    Omnidirectional,
    OperatorFidelityTask,
    Pose2D,
    QPProblem,
    Twist,
    UnknownBackend,
    available_backends,
)
from bsc_qp.backends import QPBackend

TB = DifferentialDrive.turtlebot2()
OMNI = Omnidirectional(max_linear=1.0, max_angular=2.0, max_linear_accel=1.0, max_angular_accel=2.0, radius=0.3)
NO_OBS = np.zeros((0, 2))


def test_public_call_as_written():
    robot = DifferentialDrive.turtlebot2()
    ctrl = BlendedQPController(robot, alpha=EnesBookAlpha(d0=15.0, delta0=3.0))
    kwargs = dict(
        pose=Pose2D(x=0.0, y=0.0, theta=0.0),
        operator=Twist(v=0.5, w=0.2),
        autonomy=Twist(v=0.4, w=-0.1),
        goal=(3.0, 1.0),
        obstacles=np.array([[1.0, 0.2], [1.2, -0.3]]),
        dt=0.05,
    )
    result = ctrl.step(**kwargs)
    assert abs(result.command.v) <= robot.max_linear and abs(result.command.w) <= robot.max_angular
    assert abs(result.command.v) <= robot.max_linear_accel * 0.05 + 1e-12
    assert 0.0 <= result.alpha <= 1.0
    assert result.fallback is False
    assert result.status == "optimal"
    lin = LinearBlendController(robot, alpha=EnesBookAlpha()).step(**kwargs)
    assert type(lin) is type(result)
    assert issubclass(InvalidInput, BscQPError)


def _random_case(rng, robot):
    pose = Pose2D(*rng.uniform(-10, 10, 2), float(rng.uniform(-math.pi, math.pi)))
    vb = robot.velocity_bounds()
    op = robot.u_to_twist(rng.uniform(-1.5, 1.5, robot.n_u) * vb)
    ag = robot.u_to_twist(rng.uniform(-1.5, 1.5, robot.n_u) * vb)
    goal = tuple(rng.uniform(-10, 10, 2))
    n = int(rng.integers(0, 40))
    # obstacles: a mix of near (active rows, some inside the safety margin) and far points
    r = rng.uniform(robot.radius * 0.8, 3.0, n)
    a = rng.uniform(-math.pi, math.pi, n)
    obs = np.column_stack((r * np.cos(a), r * np.sin(a)))
    prev = robot.u_to_twist(robot.clamp_to_velocity_limits(rng.uniform(-1, 1, robot.n_u) * vb))
    dt = float(rng.uniform(0.01, 0.2))
    return pose, op, ag, goal, obs, prev, dt


def _check_answer(ctrl, robot, case):
    pose, op, ag, goal, obs, prev, dt = case
    ctrl.reset(prev)
    qp = ctrl.build_qp(pose, op, ag, goal, obs, dt)
    x, status = ctrl.solve_problem(qp, raise_on_failure=True)
    assert qp.max_violation(x) <= 1e-9, (status, qp.max_violation(x))
    res = ctrl.step(pose, op, ag, goal, obs, dt)
    assert not res.fallback, res.reason
    u = robot.twist_to_u(res.command)
    assert np.all(np.isfinite(u))
    assert robot.is_within_limits(u, robot.twist_to_u(prev), dt, tol=1e-9)
    return qp, x, res


@pytest.mark.parametrize("robot", [TB, OMNI], ids=["diff", "omni"])
@settings(max_examples=600, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1))
def test_every_answer_satisfies_every_constraint(robot, seed):
    ctrl = BlendedQPController(robot)
    _check_answer(ctrl, robot, _random_case(np.random.default_rng(seed), robot))


def test_generated_cases_exercise_active_obstacle_rows():
    rng = np.random.default_rng(7)
    ctrl = BlendedQPController(TB)
    n_active = n_slack = 0
    for _ in range(300):
        _, _, res = _check_answer(ctrl, TB, _random_case(rng, TB))
        n_active += any(a.startswith("obstacle_") for a in res.active)
        n_slack += res.slack > 0
    assert n_active >= 20, n_active
    assert n_slack >= 1


@pytest.mark.parametrize("reference", ["quadprog", "clarabel"])
@pytest.mark.parametrize("priority", ["strict", "weighted"])
def test_answers_agree_with_independent_solver(reference, priority):
    if reference not in qpsolvers.available_solvers:
        pytest.skip(f"{reference} not installed")
    rng = np.random.default_rng(11)
    ctrl = BlendedQPController(TB, priority=priority)
    for _ in range(200):
        pose, op, ag, goal, obs, prev, dt = _random_case(rng, TB)
        ctrl.reset(prev)
        qp = ctrl.build_qp(pose, op, ag, goal, obs, dt)
        x, _ = ctrl.solve_problem(qp, raise_on_failure=True)
        kw = {"tol_gap_abs": 1e-12, "tol_gap_rel": 1e-12, "tol_feas": 1e-12} if reference == "clarabel" else {}
        ref = qpsolvers.solve_qp(qp.P, qp.q, qp.G, qp.h, qp.A, qp.b, solver=reference, **kw)
        np.testing.assert_allclose(x, ref, atol=1e-6)


@pytest.mark.parametrize("backend", [b for b in available_backends() if b in ("osqp", "casadi", "qpsolvers:quadprog")])
def test_other_backends_agree_with_daqp(backend):
    rng = np.random.default_rng(12)
    a, b = BlendedQPController(TB, backend="daqp"), BlendedQPController(TB, backend=backend)
    for _ in range(100):
        case = _random_case(rng, TB)
        pose, op, ag, goal, obs, prev, dt = case
        a.reset(prev)
        b.reset(prev)
        ra, rb = a.step(pose, op, ag, goal, obs, dt), b.step(pose, op, ag, goal, obs, dt)
        assert not rb.fallback, rb.reason
        np.testing.assert_allclose(TB.twist_to_u(ra.command), TB.twist_to_u(rb.command), atol=1e-6)


def test_alpha_zero_with_nothing_active_reproduces_operator():
    rng = np.random.default_rng(3)
    for robot in (TB, OMNI):
        ctrl = BlendedQPController(robot, alpha=ConstantAlpha(0.0))
        for _ in range(50):
            u_op = rng.uniform(-0.5, 0.5, robot.n_u) * robot.velocity_bounds()
            op = robot.u_to_twist(robot.clamp_to_velocity_limits(u_op))
            ag = robot.u_to_twist(rng.uniform(-1, 1, robot.n_u) * robot.velocity_bounds())
            ctrl.reset(op)  # no acceleration row active
            th = float(rng.uniform(-3, 3))
            res = ctrl.step(Pose2D(1.0, 2.0, th), op, ag, (5.0, 5.0), NO_OBS, 0.05)
            assert res.active == ()
            np.testing.assert_allclose(robot.twist_to_u(res.command), robot.twist_to_u(op), atol=1e-9)


def test_agent_alone_follows_agent_inside_limits():
    ctrl = BlendedQPController(TB, alpha=ConstantAlpha(1.0))
    ag = Twist(0.3, -0.4)
    ctrl.reset(ag)
    res = ctrl.step(Pose2D(0, 0, 0.3), Twist(0.1, 1.0), ag, None, NO_OBS, 0.05)
    np.testing.assert_allclose([res.command.v, res.command.w], [0.3, -0.4], atol=1e-9)


BAD_INPUTS = [
    ("pose", dict(pose=Pose2D(float("nan"), 0.0, 0.0))),
    ("pose", dict(pose=(0.0, 0.0, 0.0))),
    ("operator", dict(operator=Twist(float("inf"), 0.0))),
    ("autonomy", dict(autonomy=Twist(0.1, float("nan")))),
    ("goal", dict(goal=(float("nan"), 1.0))),
    ("goal", dict(goal=(1.0, 2.0, 3.0))),
    ("obstacles", dict(obstacles=np.array([[1.0, float("nan")]]))),
    ("obstacles", dict(obstacles=np.zeros((3, 3)))),
    ("obstacles", dict(obstacles=np.zeros(4))),
    ("dt", dict(dt=0.0)),
    ("dt", dict(dt=float("nan"))),
    ("dt", dict(dt="fast")),
    ("pose", dict(pose=Pose2D("a", 0.0, 0.0))),
    ("pose", dict(pose=Pose2D(np.array([1.0, 2.0]), 0.0, 0.0))),
    ("operator", dict(operator=Twist("a", 0.0))),
    ("operator", dict(operator=Twist(None, 0.0))),
    ("operator", dict(operator=Twist(0.1, 1e300))),
    ("operator", dict(operator=Twist(0.1, 0.0, vy=0.2))),
    ("autonomy", dict(autonomy=(0.1, 0.0))),
    ("operator_age_s", dict(operator_age_s=float("nan"))),
    ("autonomy_age_s", dict(autonomy_age_s=-1.0)),
]


def _base_kwargs():
    return dict(
        pose=Pose2D(0.0, 0.0, 0.0),
        operator=Twist(0.5, 0.2),
        autonomy=Twist(0.4, -0.1),
        goal=(3.0, 1.0),
        obstacles=np.array([[1.0, 0.2]]),
        dt=0.05,
    )


@pytest.mark.parametrize("cls", [BlendedQPController, LinearBlendController])
@pytest.mark.parametrize("field,bad", BAD_INPUTS, ids=[f"{f}-{i}" for i, (f, _) in enumerate(BAD_INPUTS)])
def test_bad_input_gives_flagged_braking_never_nan(cls, field, bad):
    ctrl = cls(TB)
    ctrl.reset(Twist(0.5, 1.0))
    res = ctrl.step(**{**_base_kwargs(), **bad})
    assert res.fallback and res.status == "invalid_input"
    assert field in res.reason
    u = TB.twist_to_u(res.command)
    assert np.all(np.isfinite(u))
    # braked within the acceleration limits of this tick's dt (0.05 s), or of SAFE_DT_S when dt is the bad field
    dt = SAFE_DT_S if field == "dt" else 0.05
    np.testing.assert_allclose(u, [0.5 - 1.0 * dt, 1.0 - 2.0 * dt])
    strict = cls(TB, strict=True)
    with pytest.raises(InvalidInput) as err:
        strict.step(**{**_base_kwargs(), **bad})
    assert err.value.field == field


def test_strict_mode_raises_for_a_failing_alpha_law():
    ctrl = BlendedQPController(TB, alpha=lambda ctx: 1 / 0, strict=True)
    with pytest.raises(InvalidInput) as err:
        ctrl.step(**_base_kwargs())
    assert err.value.field == "alpha"


def test_obstacle_point_at_the_centre_is_flagged():
    kw = _base_kwargs()
    kw["obstacles"] = np.array([[0.0, 0.0], [1.0, 0.2]])
    res = BlendedQPController(TB).step(**kw)
    assert not res.fallback and "centre" in res.reason


def test_construction_checks_name_the_parameter():
    from bsc_qp import HeadingTask, SmoothnessTask

    with pytest.raises(ConfigurationError, match="weight"):
        SmoothnessTask(weight=None)
    with pytest.raises(ConfigurationError, match="gain"):
        HeadingTask(gain="x")
    with pytest.raises(ConfigurationError, match="max_linear"):
        DifferentialDrive.turtlebot2(max_linear=True)
    assert DifferentialDrive.turtlebot2(max_linear=np.float32(0.5)).max_linear == 0.5
    with pytest.raises(ConfigurationError, match="max_points"):
        ObstacleBarrier(max_points=0)


def test_nan_alpha_law_is_caught():
    ctrl = BlendedQPController(TB, alpha=lambda ctx: float("nan"))
    res = ctrl.step(**_base_kwargs())
    assert res.fallback and "alpha" in res.reason
    ctrl = BlendedQPController(TB, alpha=lambda ctx: 1 / 0)
    res = ctrl.step(**_base_kwargs())
    assert res.fallback and "ZeroDivisionError" in res.reason


class FailingBackend(QPBackend):
    """A test backend: DAQP's answers, except on the ticks listed in ``fail_on`` (0-based), which fail."""

    name = "failing"

    def __init__(self, fail_on):
        from bsc_qp.backends import DaqpBackend

        self._inner = DaqpBackend()
        self._fail_on = set(fail_on)
        self.calls = 0

    def solve_stacked(self, P, q, M, upper, lower, n_eq, P_changed=True):
        k, self.calls = self.calls, self.calls + 1
        if k in self._fail_on:
            return None, "injected_failure", 0.0
        return self._inner.solve_stacked(P, q, M, upper, lower, n_eq, P_changed)

    def solve(self, P, q, G, h, A, b):
        return self._inner.solve(P, q, G, h, A, b)


def test_injected_solver_failure_gives_braking_fallback():
    ctrl = BlendedQPController(TB, backend=FailingBackend(fail_on=[0]))
    ctrl.reset(Twist(0.5, -1.0))
    res = ctrl.step(**_base_kwargs())
    assert res.fallback and res.status == "solver_failed" and "injected_failure" in res.reason
    np.testing.assert_allclose([res.command.v, res.command.w], [0.45, -0.9])
    assert not ctrl.step(**_base_kwargs()).fallback


class _NaNBackend(QPBackend):
    name = "nan"

    def solve(self, P, q, G, h, A, b):
        return np.full(P.shape[0], np.nan), "optimal", 0.0


class _RaisingBackend(QPBackend):
    name = "raising"

    def solve(self, P, q, G, h, A, b):
        raise RuntimeError("boom")


class _WrongBackend(QPBackend):
    name = "wrong"

    def solve(self, P, q, G, h, A, b):
        return np.array([10.0, 0.0, 0.0, 0.0]), "optimal", 0.0


@pytest.mark.parametrize("backend", [_NaNBackend(), _RaisingBackend(), _WrongBackend()], ids=["nan", "raise", "wrong"])
def test_broken_backend_never_leaks(backend):
    ctrl = BlendedQPController(TB, backend=backend)
    ctrl.reset(Twist(0.5, -1.0))
    for _ in range(5):
        prev = TB.twist_to_u(ctrl.last_command)
        res = ctrl.step(**_base_kwargs())
        assert res.fallback
        assert TB.is_within_limits(TB.twist_to_u(res.command), prev, 0.05)
        assert np.all(np.isfinite(TB.twist_to_u(res.command)))


@pytest.mark.parametrize("cls", [BlendedQPController, LinearBlendController])
def test_stale_inputs(cls):
    kw = _base_kwargs()
    kw["obstacles"] = NO_OBS
    ctrl = cls(TB, operator_timeout_s=0.3, autonomy_timeout_s=0.3)
    # operator stale -> agent alone
    ctrl.reset(Twist(0.4, -0.1))
    res = ctrl.step(**kw, operator_age_s=0.5)
    assert res.alpha == 1.0 and not res.fallback and "operator command stale" in res.reason
    np.testing.assert_allclose([res.command.v, res.command.w], [0.4, -0.1], atol=1e-9)
    # operator absent -> agent alone
    res = ctrl.step(**{**kw, "operator": None})
    assert res.alpha == 1.0 and "operator command absent" in res.reason
    # agent stale -> operator alone inside the constraints
    ctrl.reset(Twist(0.5, 0.2))
    res = ctrl.step(**kw, autonomy_age_s=1.0)
    assert res.alpha == 0.0 and not res.fallback and "autonomy command stale" in res.reason
    np.testing.assert_allclose([res.command.v, res.command.w], [0.5, 0.2], atol=1e-9)
    # both stale -> braking
    res = ctrl.step(**kw, operator_age_s=1.0, autonomy_age_s=math.inf)
    assert res.fallback and res.status == "stale_inputs"
    np.testing.assert_allclose([res.command.v, res.command.w], [0.45, 0.1])
    # operator loss may be configured to brake
    braking = cls(TB, on_operator_loss="brake")
    assert braking.step(**kw, operator_age_s=10.0).fallback


def test_strict_priority_is_strict():
    """With a 2-D primary on an omni base, secondaries act only in its null space."""
    rng = np.random.default_rng(5)
    primary = BlendedPrimaryTask((1.0, 1.0, 0.0))
    greedy = (OperatorFidelityTask(100.0), HeadingTask("goal", weight=100.0))
    strict = BlendedQPController(OMNI, primary=primary, secondary=greedy, priority="strict")
    weighted = BlendedQPController(OMNI, primary=primary, secondary=greedy, priority="weighted")
    alone = BlendedQPController(OMNI, primary=primary, secondary=(), priority="strict")
    differs = 0
    for _ in range(100):
        pose, op, ag, goal, obs, prev, dt = _random_case(rng, OMNI)
        costs = {}
        for name, c in (("strict", strict), ("weighted", weighted), ("alone", alone)):
            c.reset(prev)
            res = c.step(pose, op, ag, goal, obs, dt)
            assert not res.fallback
            xi = OMNI.jacobian(pose.theta) @ OMNI.twist_to_u(res.command)
            ctx = c.build_qp(pose, op, ag, goal, obs, dt).context
            costs[name] = primary.compute_cost(ctx, xi) + c.obstacle_barrier.slack_linear * res.slack
        assert costs["strict"] == pytest.approx(costs["alone"], abs=1e-7)
        differs += costs["weighted"] > costs["alone"] + 1e-4
    # the weighted sum does trade the primary away (often the limits pin the answer anyway)
    assert differs >= 5


def test_heading_secondary_turns_omni_base_toward_goal():
    ctrl = BlendedQPController(
        OMNI,
        alpha=ConstantAlpha(0.0),
        primary=BlendedPrimaryTask((1.0, 1.0, 0.0)),
        secondary=(HeadingTask("goal", gain=2.0),),
    )
    ctrl.reset(Twist(0.0, 0.0))
    res = ctrl.step(Pose2D(0, 0, 0), Twist(0.0, 0.0), Twist(0.0, 0.0), (0.0, 5.0), NO_OBS, 0.05)
    assert res.command.w == pytest.approx(OMNI.max_angular_accel * 0.05)  # turning left as fast as allowed


def test_barrier_keeps_robot_off_a_wall_under_full_operator_throttle():
    wall_x = 2.0
    wall = np.column_stack((np.full(401, wall_x), np.linspace(-2, 2, 401)))
    for cls_alpha in (ConstantAlpha(0.0), EnesBookAlpha()):
        ctrl = BlendedQPController(TB, alpha=cls_alpha, obstacle_barrier=ObstacleBarrier(safety_distance_m=0.05))
        pose = Pose2D(0.0, 0.1, 0.05)
        for _ in range(200):
            obs = pose.to_local(wall)
            res = ctrl.step(pose, Twist(0.7, 0.0), Twist(0.7, 0.0), (10.0, 0.0), obs, 0.05)
            pose = TB.integrate(pose, res.command, 0.05)
            gap = wall_x - pose.x - TB.radius
            assert gap >= 0.05 - 1e-4  # wall sampled every 1 cm
        assert gap < 0.1  # it did drive up to the wall


def test_configuration_errors():
    with pytest.raises(UnknownBackend) as err:
        BlendedQPController(TB, backend="gurobi-9000")
    assert "daqp" in str(err.value) and err.value.available
    with pytest.raises(ConfigurationError, match="priority"):
        BlendedQPController(TB, priority="lexi")
    with pytest.raises(ConfigurationError, match="robot"):
        BlendedQPController("turtlebot")
    with pytest.raises(ConfigurationError, match="operator_timeout_s"):
        BlendedQPController(TB, operator_timeout_s=-1)
    with pytest.raises(ConfigurationError, match="d0"):
        BlendedQPController(TB, alpha=EnesBookAlpha(d0=-3))
    with pytest.raises(ConfigurationError, match="variant"):
        LinearBlendController(TB, variant="yaw")
    with pytest.raises(ConfigurationError, match="decay_rate_per_s"):
        ObstacleBarrier(decay_rate_per_s=0.0)


def test_qp_problem_inspect_save_load(tmp_path):
    ctrl = BlendedQPController(TB)
    qp = ctrl.build_qp(**_base_kwargs())
    assert qp.P.shape == (4, 4) and qp.G.shape[1] == 4 and len(qp.ineq_labels) == qp.G.shape[0]
    assert np.all(np.isfinite(qp.G)) and np.all(np.isfinite(qp.h))
    path = tmp_path / "tick.npz"
    qp.save(path)
    back = QPProblem.load(path)
    np.testing.assert_array_equal(back.G, qp.G)
    assert back.ineq_labels == qp.ineq_labels
    x = qpsolvers.solve_problem(qp.to_qpsolvers(), solver="daqp").x
    assert qp.max_violation(x) <= 1e-9


def test_no_obstacle_rows_without_barrier():
    ctrl = BlendedQPController(TB, obstacle_barrier=None)
    qp = ctrl.build_qp(**_base_kwargs())
    assert not any(lab.startswith("obstacle") for lab in qp.ineq_labels)


def test_linear_blend_variants():
    kw = _base_kwargs()
    task = LinearBlendController(TB, alpha=ConstantAlpha(0.25))
    ang = LinearBlendController(TB, alpha=ConstantAlpha(0.25), variant="angular")
    task.reset(Twist(0.475, 0.125))
    ang.reset(Twist(0.5, 0.125))
    rt, ra = task.step(**kw), ang.step(**kw)
    assert (rt.command.v, rt.command.w) == pytest.approx((0.75 * 0.5 + 0.25 * 0.4, 0.75 * 0.2 - 0.25 * 0.1))
    assert (ra.command.v, ra.command.w) == pytest.approx((0.5, 0.125))
    assert rt.status == "ok"


def test_determinism_bit_for_bit():
    def run():
        rng = np.random.default_rng(99)
        ctrl = BlendedQPController(TB)
        out = []
        for _ in range(200):
            pose, op, ag, goal, obs, _, dt = _random_case(rng, TB)
            r = ctrl.step(pose, op, ag, goal, obs, dt)
            out.append((r.command.v, r.command.w, r.alpha, r.active))
        return out

    assert run() == run()


def test_core_imports_no_simulator_or_plotting():
    code = (
        "import sys, bsc_qp; import numpy as np; "
        "c = bsc_qp.BlendedQPController(bsc_qp.DifferentialDrive.turtlebot2()); "
        "c.step(bsc_qp.Pose2D(0,0,0), bsc_qp.Twist(0.1,0), bsc_qp.Twist(0.1,0), (1,1), np.zeros((0,2)), 0.05); "
        "bad = [m for m in sys.modules if m.split('.')[0] in ('pymunk','matplotlib','tqdm','bsc_qp.sim')"
        " or m.startswith(('bsc_qp.sim', 'bsc_qp.study'))]; "
        "print(bad); sys.exit(1 if bad else 0)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr


def test_barrier_keeps_nearest_point_per_sector():
    rng = np.random.default_rng(4)
    barrier = ObstacleBarrier(max_points=8, influence_m=5.0)
    for _ in range(50):
        pts = rng.uniform(-4, 4, (60, 2))
        sel = barrier.select_points(pts, 0.2)
        ang = np.arctan2(pts[:, 1], pts[:, 0])
        sector = np.minimum(((ang + math.pi) * (8 / (2 * math.pi))).astype(int), 7)
        dist = np.hypot(pts[:, 0], pts[:, 1])
        expected = {tuple(pts[np.flatnonzero(sector == k)[np.argmin(dist[sector == k])]]) for k in set(sector)}
        assert {tuple(p) for p in sel} == expected


def test_example_control_loop_runs_headless():
    out = subprocess.run(
        [sys.executable, "examples/control_loop.py", "--ticks", "400"],
        capture_output=True,
        text=True,
        cwd=__import__("pathlib").Path(__file__).resolve().parents[1],
        timeout=120,
    )
    assert out.returncode == 0, out.stdout + out.stderr
    assert "goal reached" in out.stdout
