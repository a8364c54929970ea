"""Seeded fuzz of ``step``: good and adversarial input mixed, every controller, invariants on every tick.

Invariants: no exception with ``strict=False``; only ``BscQPError`` with ``strict=True`` (and
``InvalidInput`` for bad input); every command finite and within the speed, wheel and acceleration
limits of the current tick's dt (``SAFE_DT_S`` when dt itself is bad); alpha in [0, 1]; fallback
flagged on bad input.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from bsc_qp import (
    SAFE_DT_S,
    BlendedPrimaryTask,
    BlendedQPController,
    BscQPError,
    DifferentialDrive,
    HeadingTask,
    InvalidInput,
    LinearBlendController,
    LinearConstraint,
    Omnidirectional,
    Pose2D,
    Twist,
)

TB = DifferentialDrive.turtlebot2()
JACKAL = DifferentialDrive.jackal()
OMNI = Omnidirectional(max_linear=1.0, max_angular=2.0, max_linear_accel=1.0, max_angular_accel=2.0, radius=0.3)
HUGE = 10**400


class _Unreadable:
    def __float__(self):
        raise RuntimeError("no float here")

    def __len__(self):
        raise RuntimeError("no len here")


#: (value, is_bad) per field; every value is something a careless caller might pass
BAD_REALS = [math.nan, math.inf, -math.inf, HUGE, -HUGE, 1e300, "0.05", True, np.bool_(False), None, object(),
             _Unreadable(), complex(1, 2), [0.1], np.array([0.1])]
ADVERSARIAL = {
    "pose": [(None, True), ((0.0, 0.0, 0.0), True), (Pose2D(HUGE, 0.0, 0.0), True), (Pose2D(0.0, "1", 0.0), True),
             (Pose2D(0.0, 0.0, math.nan), True), (Pose2D(True, 0.0, 0.0), True), (Pose2D(1, 2, np.float32(0.5)), False),
             (Pose2D(np.int64(3), 0.0, 0.0), False)],
    "operator": [(None, False), (Twist(HUGE, 0.0), True), (Twist(0.1, "0.2"), True), (Twist(True, 0.0), True),
                 (Twist(0.1, math.inf), True), (Twist(_Unreadable(), 0.0), True), ((0.1, 0.2), True),
                 (Twist(1, 0), False), (Twist(np.float32(0.2), np.int32(1)), False)],
    "goal": [(None, False), ((HUGE, 0.0), True), (("1", "2"), True), ("ab", True), ((1.0,), True), ((True, 1.0), True),
             (np.array([1.0, math.nan]), True), (np.array(["a", "b"]), True), ([3, 4], False),
             (np.array([3, 4]), False), (_Unreadable(), True)],
    "obstacles": [(None, False), ([], False), ((), False), (np.zeros((0, 2)), False), (np.zeros(0), False),
                  ([[1.0, 0.5]], False), ([[1, 2], [3, 4]], False), ([[1.0, "0.5"]], True), ([[HUGE, 0.0]], True),
                  ([[True, 0.0]], True), (np.array([[1.0, math.nan]]), True), (np.array([[1e300, 0.0]]), True),
                  (np.zeros((3, 3)), True), (np.array([["a", "b"]]), True), (np.array([[1, 2]], dtype=object), True),
                  ("obstacles", True), (_Unreadable(), True), ([[1.0, 0.5, 0.2]], True), (5.0, True),
                  (np.array([[True, False]]), True)],
    "dt": [(v, True) for v in BAD_REALS]
    + [(0.0, True), (-0.05, True), (100.0, True), (1, False), (np.float32(0.02), False)],
    # for ages None and inf both mean "never received": valid
    "operator_age_s": [(v, v is not None and v is not math.inf) for v in BAD_REALS] + [(-1.0, True), (0, False)],
}
ADVERSARIAL["autonomy"] = ADVERSARIAL["operator"]
ADVERSARIAL["autonomy_age_s"] = ADVERSARIAL["operator_age_s"]


def _good_inputs(rng, robot, k):
    vb = robot.velocity_bounds()
    n = int(rng.choice([0, 3, 16, 180]))
    r = rng.uniform(0.1, 3.0, n)
    a = rng.uniform(-math.pi, math.pi, n)
    kw = dict(
        pose=Pose2D(*rng.uniform(-20, 20, 2), float(rng.uniform(-7, 7))),
        operator=robot.u_to_twist(rng.uniform(-1.3, 1.3, robot.n_u) * vb),
        autonomy=robot.u_to_twist(rng.uniform(-1.3, 1.3, robot.n_u) * vb),
        goal=tuple(rng.uniform(-20, 20, 2)),
        obstacles=np.column_stack((r * np.cos(a), r * np.sin(a))),
        dt=float(rng.choice([0.001, 0.01, 0.05, 0.1, 0.5])),  # big and small dt in turn: the fallback must use this one
        operator_age_s=float(rng.choice([0.0, 0.1, 2.0])),
        autonomy_age_s=float(rng.choice([0.0, 0.2, 5.0])),
    )
    if rng.random() < 0.3:
        kw["obstacle_velocities"] = rng.uniform(-2, 2, (n, 2))
    return kw


def _valid_dt(dt):
    if isinstance(dt, (bool, np.bool_)) or not isinstance(dt, (int, float, np.integer, np.floating)):
        return None
    return float(dt) if 0.0 < dt <= 10.0 else None


CONTROLLERS = {
    "turtlebot-strict": lambda s: BlendedQPController(TB, strict=s),
    "jackal-strict": lambda s: BlendedQPController(JACKAL, strict=s),
    "turtlebot-weighted": lambda s: BlendedQPController(TB, priority="weighted", strict=s),
    "jackal-weighted-capped": lambda s: BlendedQPController(
        JACKAL, priority="weighted", strict=s, constraints=[LinearConstraint([[1.0, 0.3]], [1.0], "cap")]),
    "omni-strict-2d": lambda s: BlendedQPController(
        OMNI, primary=BlendedPrimaryTask((1.0, 1.0, 0.0)), secondary=(HeadingTask("goal"),), strict=s),
    "omni-weighted": lambda s: BlendedQPController(OMNI, priority="weighted", strict=s),
    "linear-turtlebot": lambda s: LinearBlendController(TB, strict=s),
    "linear-jackal-angular": lambda s: LinearBlendController(JACKAL, variant="angular", strict=s),
    "linear-omni": lambda s: LinearBlendController(OMNI, strict=s),
}


@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_fuzz_invariants(name):
    rng = np.random.default_rng(sum(map(ord, name)))  # seeded by the name (not hash(): salted per process)
    lenient, strict = CONTROLLERS[name](False), CONTROLLERS[name](True)
    robot = lenient.robot
    fields = list(ADVERSARIAL)
    n_bad = n_fallback_ok = 0
    for k in range(400):
        kw = _good_inputs(rng, robot, k)
        bad = False
        if rng.random() < 0.45:
            for field in rng.choice(fields, size=int(rng.integers(1, 3)), replace=False):
                value, is_bad = ADVERSARIAL[str(field)][int(rng.integers(len(ADVERSARIAL[str(field)])))]
                kw[str(field)] = value
                bad |= is_bad
        if isinstance(kw.get("obstacle_velocities"), np.ndarray) and not (
            isinstance(kw["obstacles"], np.ndarray) and kw["obstacles"].shape == kw["obstacle_velocities"].shape
        ):
            bad = True  # velocities that no longer match the points
        if robot.n_u == 2 and any(isinstance(kw[f], Twist) and kw[f].vy != 0 for f in ("operator", "autonomy")):
            bad = True
        dt = _valid_dt(kw["dt"])
        dt_eff = SAFE_DT_S if dt is None else dt
        for ctrl in (lenient, strict):
            prev = robot.twist_to_u(ctrl.last_command)
            try:
                res = ctrl.step(**kw)
            except BscQPError as exc:
                assert ctrl is strict, f"tick {k}: {exc!r} raised with strict=False"
                assert not bad or isinstance(exc, InvalidInput), f"tick {k}: bad input raised {exc!r}"
                continue
            except Exception as exc:  # the invariant: nothing but BscQPError, ever
                pytest.fail(f"{name} tick {k} (strict={ctrl.strict}): {exc!r} from {kw!r}")
            assert not (bad and ctrl is strict), f"tick {k}: strict mode accepted bad input {kw!r}"
            u = robot.twist_to_u(res.command)
            assert np.all(np.isfinite(u)), (k, res)
            assert robot.is_within_limits(u, prev, dt_eff, tol=1e-9), (k, kw["dt"], prev, u, res.status)
            assert 0.0 <= res.alpha <= 1.0
            if bad:
                assert res.fallback and res.status == "invalid_input", (k, kw, res)
                n_fallback_ok += 1
            else:
                assert res.status != "invalid_input", (k, res.reason, kw)
        n_bad += bad
    assert n_bad >= 100 and n_fallback_ok == n_bad


def test_fallback_after_a_long_tick_brakes_within_this_ticks_dt():
    """The fuzz's first finding: a 10 ms tick with a NaN pose after a 0.5 s tick."""
    ctrl = BlendedQPController(JACKAL)
    kw = dict(operator=Twist(2.0, 0.0), autonomy=Twist(2.0, 0.0), goal=None, obstacles=None)
    for _ in range(3):
        ctrl.step(Pose2D(0.0, 0.0, 0.0), dt=0.5, **kw)
    assert ctrl.last_command.v == pytest.approx(2.0)
    res = ctrl.step(Pose2D(math.nan, 0.0, 0.0), dt=0.01, **kw)
    assert res.fallback and res.command.v == pytest.approx(2.0 - JACKAL.max_linear_accel * 0.01)
    res = ctrl.step(Pose2D(0.0, 0.0, 0.0), dt="0.01", **kw)
    assert res.fallback and "dt" in res.reason
    assert res.command.v == pytest.approx(2.0 - JACKAL.max_linear_accel * (0.01 + SAFE_DT_S))


def test_none_ages_mean_never_received_and_empty_obstacles_mean_none():
    ctrl = BlendedQPController(TB)
    kw = dict(pose=Pose2D(0, 0, 0), operator=Twist(0.2, 0.0), autonomy=Twist(0.3, 0.0), goal=None, dt=0.05)
    res = ctrl.step(**kw, obstacles=[], operator_age_s=None)
    assert not res.fallback and res.alpha == 1.0 and "never received" in res.reason
    res = ctrl.step(**kw, obstacles=(), operator_age_s=None, autonomy_age_s=None)
    assert res.fallback and res.status == "stale_inputs"
    with pytest.raises(InvalidInput, match="dt"):
        BlendedQPController(TB, strict=True).step(**{**kw, "dt": "0.05"}, obstacles=None)
    with pytest.raises(InvalidInput, match="operator_age_s"):
        BlendedQPController(TB, strict=True).step(**kw, obstacles=None, operator_age_s=True)


def test_an_error_message_names_a_huge_value_without_exploding():
    with pytest.raises(InvalidInput) as err:
        BlendedQPController(TB, strict=True).step(Pose2D(HUGE, 0.0, 0.0), Twist(0, 0), Twist(0, 0), None, None, 0.05)
    assert err.value.field == "pose" and len(str(err.value)) < 400
