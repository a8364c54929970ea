"""Deterministic stand-ins for the simulator used by the other tests/test_study_*.py files (no tests here)."""

from __future__ import annotations

import os
import time
import types

import numpy as np

CALLS: list[tuple] = []


def fake_operators(n: int, seed: int) -> list[None]:
    """Stand-in for ``sample_operators``: the simulator default operator n times."""
    return [None] * n


def fake_episode(scenario, controller, *, operator=None, disturbance=None, seed=0, record_series=True, **kw):
    """Metrics that depend deterministically on seed, disturbance and controller."""
    CALLS.append((scenario, controller, seed))
    rng = np.random.default_rng(seed)
    delay = disturbance.delay_s if disturbance.delay_range_s is None else float(np.mean(disturbance.delay_range_s))
    drift = disturbance.drift_rad_per_s
    ctrl_cost = {"manual": 0.0, "qp": 0.5, "linear": 1.0, "linear-angular": 1.5}.get(controller, 2.0)
    time_s = 10.0 + rng.uniform(0, 2) + 3.0 * delay + 4.0 * drift + ctrl_cost
    distance_m = 5.0 + rng.uniform(0, 0.5) + 0.5 * delay + ctrl_cost * 0.1
    n = 20
    t = np.linspace(0.0, time_s, n)
    metrics = {
        "success": bool(rng.uniform() > 0.1),
        "time_s": time_s,
        "distance_m": distance_m,
        "collisions": int(ctrl_cost > 0.9),  # all-zero differences for qp vs nothing
        "robot_at_fault_collisions": 0,  # identical for all: "no difference"
        "min_clearance_m": 0.3 - 0.05 * ctrl_cost + rng.uniform(0, 0.01),
        "mean_alpha": 0.4,
        "alpha_total_variation": 1.0,
        "operator_deviation": 0.1 * ctrl_cost + rng.uniform(0, 0.01),
        "fallback_count": 0,
    }
    series = {"t": t, "x": np.linspace(0, distance_m, n), "y": np.sin(t) * 0.2}
    return types.SimpleNamespace(metrics=metrics, series=series, geometry={"walls": []})


class Interrupt:
    """Episode function that raises KeyboardInterrupt on its (k+1)-th call."""

    def __init__(self, k: int) -> None:
        self.k = k
        self.calls = 0

    def __call__(self, *args, **kwargs):
        if self.calls >= self.k:
            raise KeyboardInterrupt("simulated Ctrl-C")
        self.calls += 1
        return fake_episode(*args, **kwargs)


class Counting:
    """Episode function that counts calls and raises for one chosen seed."""

    def __init__(self, bad_seed: int | None = None) -> None:
        self.calls = 0
        self.bad_seed = bad_seed

    def __call__(self, *args, **kwargs):
        self.calls += 1
        if kwargs.get("seed") == self.bad_seed:
            raise RuntimeError("boom\nsecond line, with, commas")
        return fake_episode(*args, **kwargs)


_PROCESS_CALLS = {"n": 0}


class InterruptInProcess:
    """Like :class:`Interrupt` but counts per process (each pickled copy shares the worker's count)."""

    def __init__(self, k: int) -> None:
        self.k = k

    def __call__(self, *args, **kwargs):
        if _PROCESS_CALLS["n"] >= self.k:
            raise KeyboardInterrupt("simulated Ctrl-C in a worker")
        _PROCESS_CALLS["n"] += 1
        return fake_episode(*args, **kwargs)


class ExitForSeed:
    """Episode function whose worker process dies (``os._exit(1)``) for one chosen seed and controller.

    Picklable (module-level class), for ``jobs > 1``; the other runs sleep a little so that
    several are in flight when the worker dies.
    """

    def __init__(self, bad_seed: int, bad_controller: str = "qp", sleep_s: float = 0.05) -> None:
        self.bad_seed = bad_seed
        self.bad_controller = bad_controller
        self.sleep_s = sleep_s

    def __call__(self, scenario, controller, **kwargs):
        if kwargs.get("seed") == self.bad_seed and controller == self.bad_controller:
            os._exit(1)
        time.sleep(self.sleep_s)
        return fake_episode(scenario, controller, **kwargs)


class Slow:
    """``fake_episode`` that takes ``sleep_s`` of wall time (for the SIGTERM test)."""

    def __init__(self, sleep_s: float) -> None:
        self.sleep_s = sleep_s

    def __call__(self, *args, **kwargs):
        time.sleep(self.sleep_s)
        return fake_episode(*args, **kwargs)
