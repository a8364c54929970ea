"""The latency an operator perceives (and adapts to) under a :class:`~bsc_qp.sim.disturbances.Disturbance`."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ...kinematics import RobotModel
from ..disturbances import Disturbance
from .driver import SimulatedOperator
from .params import OperatorParams

__all__ = ["perceived_latency_s", "make_operator"]


def _order_kept_mean(lo: float, hi: float, dt_s: float) -> float:
    """E[max_j (lo + U_{n-j} - j dt)], U ~ uniform(0, hi - lo): lo + int_0^w (1 - prod_j F(x + j dt)) dx [s]."""
    w = hi - lo
    if w <= 1e-12 or dt_s <= 0.0:
        return lo + 0.5 * max(w, 0.0)
    xs = np.linspace(0.0, w, 201)
    cdf = np.ones_like(xs)
    for j in range(int(math.ceil(w / dt_s)) + 1):
        cdf *= np.clip((xs + j * dt_s) / w, 0.0, 1.0)
    return lo + float(np.sum(0.5 * (2.0 - cdf[1:] - cdf[:-1]) * np.diff(xs)))


def perceived_latency_s(disturbance: Disturbance | None, dt_s: float) -> float:
    """Perceived latency [s] = expected input latency + expected visual delay.

    Each is the latency a message of the order-keeping channel actually has:
    ``delay_s`` for a fixed delay; for a per-message range (or jitter) the
    expectation of ``max_j (X_{n-j} - j dt_s)`` - messages sent every ``dt_s``
    that may not overtake - which exceeds the range's mean (0.5-1.5 s at 20 Hz:
    1.26 s, not 1.0 s).
    """
    if disturbance is None:
        return 0.0
    d = disturbance
    lo, hi = d.delay_range_s if d.delay_range_s is not None else (d.delay_s, d.delay_s)
    lat = _order_kept_mean(lo, hi + d.jitter_s, dt_s)  # range plus jitter: approximated by one wider uniform range
    vlo, vhi = d.visual_delay_range_s if d.visual_delay_range_s is not None else (d.visual_delay_s,) * 2
    return lat + _order_kept_mean(vlo, vhi, dt_s)


def make_operator(
    params: OperatorParams,
    robot: RobotModel,
    route: Sequence[tuple[float, float]],
    rng: np.random.Generator,
    disturbance: Disturbance | None = None,
    dt_s: float = 0.05,
) -> SimulatedOperator:
    """The simulated operator of an episode; it adapts to the latency of ``disturbance`` that it perceives."""
    return SimulatedOperator(params, robot, route, rng, perceived_latency_s=perceived_latency_s(disturbance, dt_s))
