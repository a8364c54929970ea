"""Latency channel, visual delay, odometry drift and yaw-rate bias."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from bsc_qp.sim.disturbances import LatencyChannel, OdometryDrift, VisualDelay, YawRateBias
from bsc_qp.types import Pose2D, Twist


@pytest.mark.parametrize("delay_s", [0.0, 0.05, 0.5, 1.0, 2.0])
def test_fixed_delay_delivers_exactly_after_the_delay_in_order(delay_s):
    dt = 0.05
    ch = LatencyChannel(delay_s=delay_s)
    for k in range(200):
        t = k * dt
        ch.send(t, k)
        got = ch.receive(t)
        lag_ticks = int(round(delay_s / dt))
        if k < lag_ticks:
            assert got is None
        else:
            msg, arrived = got
            assert msg == k - lag_ticks  # the message sent exactly delay_s ago, no earlier, no later
            assert arrived == pytest.approx(msg * dt + delay_s, abs=1e-12)


@given(
    lo=st.floats(0.0, 1.0),
    width=st.floats(0.0, 1.0),
    jitter=st.floats(0.0, 0.5),
    seed=st.integers(0, 2**16),
)
def test_random_latency_never_reorders(lo, width, jitter, seed):
    ch = LatencyChannel(delay_range_s=(lo, lo + width), jitter_s=jitter, rng=np.random.default_rng(seed))
    seen = []
    deliveries = []
    for k in range(100):
        t = 0.05 * k
        deliveries.append(ch.send(t, k))
        got = ch.receive(t)
        if got is not None:
            seen.append(got[0])
            assert got[1] <= t + 1e-9
    assert seen == sorted(seen)
    assert all(b >= a for a, b in zip(deliveries, deliveries[1:], strict=False))
    for k, d in enumerate(deliveries):
        assert d >= 0.05 * k + lo - 1e-12


def test_channel_reset_and_in_flight():
    ch = LatencyChannel(delay_s=1.0)
    ch.send(0.0, "a")
    assert ch.in_flight == 1 and ch.receive(0.5) is None
    ch.reset()
    assert ch.in_flight == 0 and ch.receive(5.0) is None


def test_visual_delay_shows_the_old_frame():
    vis = VisualDelay(delay_s=0.5)
    for k in range(40):
        t = 0.05 * k
        vis.push(t, k)
        seen = vis.view(t)
        assert seen == max(0, k - 10)


@pytest.mark.parametrize("rate", [0.1, 0.3, 0.5])
def test_drift_heading_error_grows_at_the_set_rate(rate):
    start = Pose2D(1.0, 2.0, 0.3)
    drift = OdometryDrift(rate, start)
    for t in (0.0, 1.0, 2.5, 10.0):
        true = Pose2D(3.0, -1.0, 1.2)
        odom = drift.apply(true, t)
        assert odom.theta - true.theta == pytest.approx(rate * t, abs=1e-12)
        # rotation about the start: distance to the start is preserved
        assert math.hypot(odom.x - start.x, odom.y - start.y) == pytest.approx(math.hypot(2.0, -3.0))
    assert drift.apply(start, 7.0).x == pytest.approx(start.x)  # the start does not move


def test_drift_rotates_positions_about_the_start():
    drift = OdometryDrift(0.5, Pose2D(0.0, 0.0, 0.0))
    odom = drift.apply(Pose2D(1.0, 0.0, 0.0), math.pi)  # phi = pi/2
    assert (odom.x, odom.y) == pytest.approx((0.0, 1.0), abs=1e-12)


def test_yaw_bias_adds_to_the_operator_yaw_rate():
    assert YawRateBias(0.3).apply(Twist(0.5, 0.1)) == Twist(0.5, pytest.approx(0.4))
    cmd = Twist(0.5, 0.1)
    assert YawRateBias(0.0).apply(cmd) is cmd


def test_latency_channel_rejects_bad_values_with_configuration_error():
    import math

    import pytest

    from bsc_qp.exceptions import ConfigurationError
    from bsc_qp.sim.disturbances import LatencyChannel, OdometryDrift, YawRateBias
    from bsc_qp.types import Pose2D

    for kwargs in ({"delay_s": -1.0}, {"delay_s": math.nan}, {"jitter_s": math.inf},
                   {"delay_range_s": (0.5, math.nan)}, {"delay_range_s": (1.0, 0.5)}):
        with pytest.raises(ConfigurationError):
            LatencyChannel(**kwargs)
    with pytest.raises(ConfigurationError, match="drift_rad_per_s"):
        OdometryDrift(math.nan, Pose2D(0.0, 0.0, 0.0))
    with pytest.raises(ConfigurationError, match="yaw_bias_rad_per_s"):
        YawRateBias(math.inf)
