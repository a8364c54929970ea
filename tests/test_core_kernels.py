"""The compiled core kernels (bsc_qp/_core_kernels.c) and the lean tick give the numpy references' numbers, bit for bit.

Each level on random inputs (hypothesis seeds), compared byte for byte (signed zeros included) with the numpy
references of the same code:

* the obstacle barrier's sector choice (``ObstacleBarrier.select``): many points, repeated points (equal keys: the
  first index wins, as numpy's stable argsort), bearings of exactly +-pi, points at the centre and beyond the
  reach - the chosen indices and the filled rows (G, h);
* the input check: ``check_inputs``' distances, extremes and verdicts (NaN, inf, huge and -0.0 coordinates,
  velocities out of range) with the compiled one-pass distances and with numpy's;
* the fill :meth:`ObstacleBarrier.bind` binds (range filter, rows and padding in C) against the generic
  :meth:`ObstacleBarrier.fill`, tick after tick on the same buffers (fewer rows after more, points at the
  centre, every point in range or none, more points than sectors, static points whose velocity products are
  -0.0, inputs that are not C-contiguous);
* the whole tick: compiled and numpy-reference controllers stepped through the same random episodes give the
  same commands, QP buffers, answers, active rows, reasons and obstacle reports.

Without the built extension these tests skip; CI sets ``BSC_QP_REQUIRE_KERNELS=1`` so that they fail instead.
"""

from __future__ import annotations

import math
import os

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bsc_qp import BlendedQPController, InvalidInput, LinearBlendController, _compiled
from bsc_qp.constraints import ObstacleBarrier, SpeedSeparationBarrier
from bsc_qp.context import TickContext
from bsc_qp.inputs import _check_inputs, check_inputs
from bsc_qp.kinematics import DifferentialDrive
from bsc_qp.types import Pose2D, Twist

if _compiled._ext is None:
    if os.environ.get("BSC_QP_REQUIRE_KERNELS") == "1":
        raise RuntimeError(f"BSC_QP_REQUIRE_KERNELS=1 but the compiled core kernels are not built: {_compiled._why}")
    pytest.skip(f"compiled core kernels not built ({_compiled._why})", allow_module_level=True)

K = _compiled._ext
TB = DifferentialDrive.turtlebot2()


def built(mode, make):
    """``make()`` with the core kernels' mode ``"compiled"`` or ``"numpy"`` (as BSC_QP_KERNELS would select);
    the mode this session runs with is put back."""
    before = _compiled.CORE.mode
    _compiled.use(mode)
    try:
        return make()
    finally:
        _compiled.use(before)


def numpy_built(make):
    """``make()`` with the numpy references selected."""
    return built("numpy", make)


def compiled_built(make):
    """``make()`` with the compiled kernels selected."""
    return built("compiled", make)


def both(max_points: int) -> tuple[ObstacleBarrier, ObstacleBarrier]:
    """(numpy reference barrier, compiled barrier)."""
    ref = numpy_built(lambda: ObstacleBarrier(max_points=max_points))
    fast = compiled_built(lambda: ObstacleBarrier(max_points=max_points))
    assert ref._kernels is None and fast._kernels is not None
    return ref, fast


def select_scan(rng: np.random.Generator) -> np.ndarray:
    n = int(rng.choice([0, 5, 17, 60, 180, 400]))
    r = rng.uniform(0.0, 2.5, n)
    a = rng.uniform(-np.pi, np.pi, n)
    pts = np.column_stack((r * np.cos(a), r * np.sin(a)))
    if n:
        k = int(rng.integers(0, n))
        pts[rng.integers(0, n, size=max(1, n // 5))] = pts[k]  # repeated points: equal keys
        pts[0] = (-1.0, 0.0)  # bearing +pi: the last sector
        if n > 1:
            pts[1] = (-0.5, -0.0)  # bearing -pi: the first
        if n > 2 and rng.random() < 0.3:
            pts[2] = (0.0, 0.0)  # at the centre: dropped
    return pts


@settings(max_examples=150, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), max_points=st.sampled_from([1, 3, 7, 16, 33]))
def test_sector_choice_and_rows_are_the_numpy_ones(seed: int, max_points: int) -> None:
    rng = np.random.default_rng(seed)
    robot = DifferentialDrive.turtlebot2()
    ref, fast = both(max_points)
    pts = select_scan(rng)
    vel = rng.normal(0.0, 0.3, pts.shape) if rng.random() < 0.5 else None
    inp = check_inputs(Pose2D(0.3, -0.2, float(rng.uniform(-3, 3))), Twist(0.3, 0.1), Twist(0.2, -0.1), (3.0, 1.0),
                       pts, 0.05, obstacle_velocities=vel)
    args = (inp.obstacles_in_robot, inp.obstacle_dist, robot.radius, inp.obstacle_dist_min, inp.obstacle_dist_max)
    i_ref, c_ref = ref.select(*args)
    i_fast, c_fast = fast.select(*args)
    assert c_fast == c_ref
    assert (i_ref is None) == (i_fast is None)
    if i_ref is not None:
        assert i_fast.dtype == i_ref.dtype and i_fast.tolist() == i_ref.tolist()
    ctx = TickContext(robot, inp, inp.operator, inp.autonomy, 0.5, Twist(0.25, 0.0), np.zeros(robot.n_u))
    G1, h1 = np.empty((max_points + 1, 4)), np.empty(max_points + 1)
    G2, h2 = np.empty((max_points + 1, 4)), np.empty(max_points + 1)
    r1, r2 = ref.fill(ctx, G1, h1), fast.fill(ctx, G2, h2)
    assert G1.tobytes() == G2.tobytes() and h1.tobytes() == h2.tobytes() and r1 == r2


def test_a_bearing_that_is_not_finite_leaves_the_choice_to_numpy_and_bad_shapes_are_value_errors() -> None:
    chosen = np.empty(4, dtype=np.int64)
    assert K.barrier_select(chosen, np.array([0.1, np.nan]), np.array([0.5, 0.6]), 4, 1.7) == -1
    assert K.barrier_select(chosen, np.array([0.1, 0.1, -3.0]), np.array([0.5, 0.5, 0.2]), 4, 1.7) == 2
    assert chosen[:2].tolist() == [2, 0]  # sectors ascending; the first of the equal keys
    with pytest.raises(ValueError, match="chosen"):
        K.barrier_select(np.empty(3, dtype=np.int64), np.zeros(2), np.zeros(2), 4, 1.7)
    with pytest.raises(ValueError, match="m=0"):
        K.barrier_select(np.empty(0, dtype=np.int64), np.zeros(2), np.zeros(2), 0, 1.7)


def same_bytes(a: np.ndarray | None, b: np.ndarray | None) -> bool:
    if a is None or b is None:
        return a is None and b is None
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def scan(rng: np.random.Generator, n: int) -> np.ndarray:
    """n points around the robot: some at the centre, beyond the reach, repeated, on the axes (-0.0 too)."""
    r = rng.uniform(0.0, 2.5, n) * (rng.random(n) < 0.9)
    a = rng.uniform(-math.pi, math.pi, n)
    pts = np.column_stack((r * np.cos(a), r * np.sin(a)))
    if n:
        pts[rng.integers(0, n, size=max(1, n // 6))] = pts[int(rng.integers(0, n))]
        pts[0] = (-1.0, -0.0)  # bearing -pi
        if n > 1:
            pts[1] = (-0.0, 0.7)
    return pts


def velocities(rng: np.random.Generator, n: int) -> np.ndarray | None:
    """None, or velocities of which many are exactly zero (a static point: n * 0 may be -0.0)."""
    if rng.random() < 0.3:
        return None
    vel = rng.normal(0.0, 0.5, (n, 2))
    vel[rng.random(n) < 0.6] = 0.0
    return vel


# ------------------------------------------------------------------------------------------- input check
def check_both(*args):
    """(compiled, numpy) results of the input check: a TickInputs or the InvalidInput's text."""
    out = []
    for kern in (K, None):
        try:
            with np.errstate(over="ignore"):  # numpy's x * x of a 1e200 m coordinate (bad input either way)
                out.append(_check_inputs(kern, *args))
        except InvalidInput as exc:
            out.append(str(exc))
    return out


@settings(max_examples=200, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.sampled_from([1, 2, 7, 180, 401]), bad=st.sampled_from(
    ["none", "nan", "inf", "huge", "overflow", "vel_nan", "vel_big", "zero"]))
def test_input_check_distances_and_verdicts_are_numpys(seed: int, n: int, bad: str) -> None:
    rng = np.random.default_rng(seed)
    pts = scan(rng, n)
    vel = rng.normal(0.0, 1.0, (n, 2)) if rng.random() < 0.6 or bad.startswith("vel") else None
    i = int(rng.integers(0, n))
    if bad in ("nan", "inf", "huge", "overflow", "zero"):
        pts[i, int(rng.integers(0, 2))] = {"nan": np.nan, "inf": -np.inf, "huge": 2e9, "overflow": 1e200,
                                           "zero": -0.0}[bad]
    elif bad == "vel_nan":
        vel[i, 1] = np.nan  # type: ignore[index]
    elif bad == "vel_big":
        vel[i, 0] = -1.5e3  # type: ignore[index]
    a, b = check_both(Pose2D(0.1, 0.2, 0.3), Twist(0.2, 0.1), Twist(0.1, 0.0), (2.0, 1.0), pts, 0.05, 0.0, 0.0,
                      vel, None, False)
    if isinstance(b, str):
        assert a == b
        return
    assert not isinstance(a, str)
    assert same_bytes(a.obstacle_dist, b.obstacle_dist)
    assert (a.obstacle_dist_min, a.obstacle_dist_max) == (b.obstacle_dist_min, b.obstacle_dist_max)
    assert a.obstacles_in_robot is b.obstacles_in_robot or same_bytes(a.obstacles_in_robot, b.obstacles_in_robot)


def test_input_check_kernel_refuses_wrong_lengths_by_name() -> None:
    with pytest.raises(ValueError, match="pts"):
        K.points_dist(np.empty(3), np.zeros((2, 2)), None, 1e3)
    with pytest.raises(ValueError, match="vel"):
        K.points_dist(np.empty(2), np.zeros((2, 2)), np.zeros((3, 2)), 1e3)
    with pytest.raises(ValueError, match="at least one point"):
        K.points_dist(np.empty(0), np.zeros((0, 2)), None, 1e3)
    with pytest.raises(ValueError, match="C-contiguous"):
        K.points_dist(np.empty(2), np.zeros((2, 4))[:, :2], None, 1e3)  # not C-contiguous
    # a Fortran-ordered scan is read by numpy instead, with the same numbers
    pts = np.asfortranarray(scan(np.random.default_rng(3), 50))
    a, b = check_both(Pose2D(0.0, 0.0, 0.0), None, None, None, pts, 0.05, 0.0, 0.0, None, None, False)
    assert same_bytes(a.obstacle_dist, b.obstacle_dist)


# ------------------------------------------------------------------------------------------- barrier fill
def context(rng: np.random.Generator, pts: np.ndarray, vel: np.ndarray | None, kern=K) -> TickContext:
    dt = float(rng.choice([0.02, 0.05, 0.1, 0.3]))
    inp = _check_inputs(kern, Pose2D(0.4, -0.3, float(rng.uniform(-4, 4))), Twist(0.3, 0.2), Twist(0.2, -0.1),
                        (3.0, 1.0), pts, dt, 0.0, 0.0, vel, None, False)
    u_prev = TB.clamp_to_velocity_limits(rng.uniform(-1, 1, 2) * TB.velocity_bounds())
    return TickContext(TB, inp, inp.operator, inp.autonomy, 0.5, Twist(0.25, 0.1), u_prev)


@settings(max_examples=150, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), max_points=st.sampled_from([1, 3, 16, 33]),
       influence=st.sampled_from([0.3, 1.5, 5.0]))
def test_bound_barrier_fill_writes_the_generic_rows_tick_after_tick(seed: int, max_points: int,
                                                                    influence: float) -> None:
    rng = np.random.default_rng(seed)
    fast = compiled_built(lambda: ObstacleBarrier(max_points=max_points, influence_m=influence))
    ref = numpy_built(lambda: ObstacleBarrier(max_points=max_points, influence_m=influence))
    rows = max_points + 1
    G, h = np.full((rows, 4), np.nan), np.full(rows, np.nan)  # NaN: every entry must be written
    fill = fast.bind(TB, G, h)
    assert fill.__name__ == "fill_compiled"
    for _ in range(12):  # the same buffers: rows of an earlier tick must not survive
        n = int(rng.choice([0, 1, 2, max_points, max_points + 1, 40, 180]))
        pts = scan(rng, n)
        if rng.random() < 0.2:
            pts = pts * 0.01  # every point in range (or at the centre)
        vel = velocities(rng, n)
        if rng.random() < 0.15 and n:
            pts = np.asfortranarray(pts)  # not C-contiguous: the generic fill runs
        ctx = context(rng, pts, vel)
        rep = fill(ctx)
        G2, h2 = np.full((rows, 4), np.nan), np.full(rows, np.nan)
        rep2 = ref.fill(ctx, G2, h2)
        assert G.tobytes() == G2.tobytes() and h.tobytes() == h2.tobytes()
        assert rep == rep2 and same_bytes(rep.points, rep2.points)
        if rep2.points is ctx.obstacles_in_robot:  # every point has its row: the report holds the input itself
            assert rep.points is ctx.obstacles_in_robot


def test_barrier_kernels_refuse_bad_arguments_by_name() -> None:
    G, h, nrm, rot = np.zeros((5, 4)), np.zeros(5), np.zeros((4, 2)), np.zeros((2, 2))
    pts, dist = np.ones((3, 2)), np.ones(3)
    with pytest.raises(ValueError, match="k=5"):
        K.barrier_rows(G, h, nrm, rot, None, pts, dist, None, None, 5, 0.2, 1.0, 1.0, 0.0)
    with pytest.raises(ValueError, match="sel"):
        K.barrier_rows(G, h, nrm, rot, None, pts, dist, None, np.array([0, 3]), 2, 0.2, 1.0, 1.0, 0.0)
    with pytest.raises(ValueError, match="k=4 rows from 3 points"):
        K.barrier_rows(G, h, nrm, rot, None, pts, dist, None, None, 4, 0.2, 1.0, 1.0, 0.0)
    with pytest.raises(ValueError, match="points"):
        K.barrier_rows(G, h, nrm, rot, np.zeros((1, 2)), pts, dist, None, None, 2, 0.2, 1.0, 1.0, 0.0)
    with pytest.raises(ValueError, match="p_out"):
        K.barrier_gather(np.zeros(3, dtype=np.int64), np.zeros((2, 2)), np.zeros(3), None, pts, dist, None, 1.7)
    with pytest.raises(ValueError, match="both vel and v_out"):
        K.barrier_gather(np.zeros(3, dtype=np.int64), np.zeros((3, 2)), np.zeros(3), None, pts, dist, pts, 1.7)
    with pytest.raises(ValueError, match="G"):
        K.actuator_columns(np.zeros((2, 4)), np.ones(3), 1.0, 0.0)


def test_subclasses_and_the_numpy_references_keep_the_generic_fill() -> None:
    G, h = np.zeros((17, 4)), np.zeros(17)
    assert numpy_built(ObstacleBarrier).bind(TB, G, h).__name__ == "fill"
    assert compiled_built(SpeedSeparationBarrier).bind(TB, G, h).__name__ != "fill_compiled"


# ------------------------------------------------------------------------------------------- whole tick
def episode(rng: np.random.Generator, ticks: int) -> list[dict]:
    """A random drive among points: commands that often ask beyond the limits, stale and absent inputs."""
    out = []
    theta = float(rng.uniform(-3, 3))
    for k in range(ticks):
        n = int(rng.choice([0, 3, 16, 60, 180]))
        pts = scan(rng, n) * float(rng.choice([0.3, 1.0]))
        theta += float(rng.normal(0.0, 0.3))
        op = Twist(float(rng.uniform(-1.0, 1.0)), float(rng.uniform(-4.0, 4.0))) if rng.random() < 0.95 else None
        out.append(dict(pose=Pose2D(0.01 * k, -0.02 * k, theta), operator=op,
                        autonomy=Twist(float(rng.uniform(-0.8, 0.8)), float(rng.uniform(-3.0, 3.0))),
                        goal=(float(rng.uniform(-5, 5)), 2.0), obstacles=pts, dt=float(rng.choice([0.02, 0.05])),
                        operator_age_s=float(rng.choice([0.0, 0.1, 0.7])), obstacle_velocities=velocities(rng, n)))
    return out


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_compiled_and_numpy_controllers_give_the_same_ticks(seed: int) -> None:
    rng = np.random.default_rng(seed)
    make = [lambda: BlendedQPController(TB), lambda: BlendedQPController(TB, obstacle_barrier=ObstacleBarrier(
        max_points=5, influence_m=0.6)), lambda: LinearBlendController(TB)]
    pairs = [(compiled_built(m), numpy_built(m)) for m in make]
    assert pairs[0][0]._kernels is K and pairs[0][1]._kernels is None
    for kw in episode(rng, 30):
        for fast, ref in pairs:
            a, b = fast.step(**kw), ref.step(**kw)
            assert (a.command, a.status, a.fallback, a.active, a.reason, a.alpha) == \
                (b.command, b.status, b.fallback, b.active, b.reason, b.alpha)
            assert a.slack == b.slack and a.stage == b.stage
            if isinstance(fast, BlendedQPController):
                for buf in ("M", "upper", "lower", "q", "P"):
                    assert getattr(fast._qp, buf).tobytes() == getattr(ref._qp, buf).tobytes(), buf
                assert same_bytes(a.extras.get("x"), b.extras.get("x"))
                assert a.extras.get("obstacles") == b.extras.get("obstacles")
                ra, rb = a.extras.get("reports", {}), b.extras.get("reports", {})
                assert ra == rb and all(same_bytes(ra[k].points, rb[k].points) for k in ra)


def test_an_older_build_without_a_needed_kernel_counts_as_unbuilt() -> None:
    """A ``.so`` left by an earlier install (before a kernel was added) runs the numpy references, with the reason."""
    switch = _compiled.KernelSwitch("bsc_qp._core_kernels", needs=("barrier_rows", "no_such_kernel"))
    assert switch.ext is None and switch.compiled() is None
    assert "no_such_kernel" in switch.why and "barrier_rows" not in switch.why
    with pytest.raises(ImportError, match="no_such_kernel"):
        switch.use("compiled")
    assert _compiled.KernelSwitch("bsc_qp._core_kernels", needs=("barrier_rows",)).ext is K


# ------------------------------------------------------------------------------------------- post-check
def numpy_row_checks(G: np.ndarray, h: np.ndarray, x: np.ndarray, skip: int) -> tuple[bool, tuple[int, ...]]:
    gap = (h - G @ x).tolist()
    return min(gap, default=0.0) < -1e-6, tuple(i for i, g in enumerate(gap) if g <= 1e-7 and i != skip)


@settings(max_examples=300, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), rows=st.sampled_from([0, 1, 5, 29, 80]),
       near=st.sampled_from([None, 1e-7, -1e-6]))
def test_row_decisions_are_numpys_or_left_to_numpy(seed: int, rows: int, near: float | None) -> None:
    """Where the kernel decides, it decides as numpy's gaps do; gaps a few ulps from a threshold are left to numpy."""
    rng = np.random.default_rng(seed)
    G = rng.normal(0.0, 1.0, (rows, 4)) * (rng.random((rows, 4)) < 0.7)
    x = rng.normal(0.0, 2.0, 4)
    h = G @ x + rng.choice([0.0, 1e-9, 1e-7, -1e-6, 0.3, 1.0], rows) * (rng.random(rows) < 0.8)
    if near is not None and rows:
        i = int(rng.integers(0, rows))  # a gap within a few ulps of a threshold, as numpy computes it
        h[i] = G[i] @ x + near
        h[i] = np.nextafter(h[i], h[i] + float(rng.choice([-1.0, 1.0])) * np.inf) if rng.random() < 0.5 else h[i]
    skip = int(rng.integers(-1, rows)) if rows else -1
    decided = K.row_checks(G, h, x, skip, 1e-7, -1e-6)
    if decided is not None:
        assert (decided[0], tuple(decided[1])) == numpy_row_checks(G, h, x, skip)
    elif near is None:
        gap = h - G @ x
        assert rows and (np.any(np.abs(gap - 1e-7) < 1e-12) or np.any(np.abs(gap + 1e-6) < 1e-12))


def test_a_gap_on_a_threshold_is_left_to_numpy_and_bad_shapes_are_value_errors() -> None:
    G, x = np.eye(4), np.array([0.5, -0.25, 1.0, 0.0])
    assert K.row_checks(G, G @ x + np.array([1.0, 0.0, 0.3, 0.5]), x, 3, 1e-7, -1e-6) == (False, (1,))
    assert K.row_checks(G, G @ x + np.array([1.0, -2e-6, 0.3, 0.5]), x, -1, 1e-7, -1e-6) == (True, (1,))
    assert K.row_checks(G, G @ x + np.array([1.0, 1e-7, 0.3, 0.5]), x, -1, 1e-7, -1e-6) is None
    assert K.row_checks(G, np.array([np.nan, 1.0, 1.0, 1.0]), x, -1, 1e-7, -1e-6) is None
    assert K.row_checks(np.zeros((0, 4)), np.zeros(0), x, -1, 1e-7, -1e-6) == (False, ())
    with pytest.raises(ValueError, match="G"):
        K.row_checks(np.zeros((3, 4)), np.zeros(2), x, -1, 1e-7, -1e-6)
    with pytest.raises(ValueError, match="x"):
        K.row_checks(G, np.zeros(4), np.zeros(3), -1, 1e-7, -1e-6)
