"""Alpha laws: values at known points, monotonicity, range, conventions."""

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from bsc_qp import AlphaContext, ConfigurationError, ConstantAlpha, EnesBookAlpha, ObstacleDistanceAlpha, Twist


def ctx(d, w_op=0.0, w_ag=0.0, clearance=math.inf):
    return AlphaContext(d, Twist(0.5, w_op), Twist(0.5, w_ag), clearance, 0.05)


@pytest.mark.parametrize(
    "d,delta,expected",
    [
        (0.0, 0.0, 1.0),
        (7.5, 0.0, 0.5),
        (0.0, 1.5, 0.75),
        (7.5, 1.5, 0.375),
        (15.0, 0.0, 0.0),
        (20.0, 0.0, 0.0),
        (0.0, 3.0, 0.0),
        (0.0, -4.0, 0.0),
        (3.0, -1.0, 0.8 * (1 - 1 / 9)),
    ],
)
def test_enes_book_known_values(d, delta, expected):
    law = EnesBookAlpha(d0=15.0, delta0=3.0)
    assert law(ctx(d, w_op=delta, w_ag=0.0)) == pytest.approx(expected, abs=1e-12)
    # Delta is operator minus agent yaw rate, as in the published code
    assert law(ctx(d, w_op=0.2 + delta, w_ag=0.2)) == pytest.approx(expected, abs=1e-12)


def test_literal_eq1_swaps_roles():
    a = EnesBookAlpha()(ctx(3.0, 0.4, 0.1))
    b = EnesBookAlpha(literal_eq1=True)(ctx(3.0, 0.4, 0.1))
    assert b == pytest.approx(1.0 - a)


def test_twist_difference_mode():
    law = EnesBookAlpha(difference="twist")
    c = AlphaContext(0.0, Twist(1.0, 0.0), Twist(0.0, 0.0), math.inf, 0.05)
    assert law(c) == pytest.approx(1 - 1 / 9)


@given(
    d1=st.floats(0, 40),
    d2=st.floats(0, 40),
    dl1=st.floats(-6, 6),
    dl2=st.floats(-6, 6),
)
def test_enes_book_range_and_monotonicity(d1, d2, dl1, dl2):
    law = EnesBookAlpha()
    a = law(ctx(d1, dl1))
    assert 0.0 <= a <= 1.0
    lo_d, hi_d = sorted((d1, d2))
    assert law(ctx(hi_d, dl1)) <= law(ctx(lo_d, dl1)) + 1e-15
    lo, hi = sorted((abs(dl1), abs(dl2)))
    assert law(ctx(d1, hi)) <= law(ctx(d1, lo)) + 1e-15


def test_obstacle_distance_alpha():
    law = ObstacleDistanceAlpha(d0=10.0, c0=1.0)
    assert law(ctx(20.0)) == 0.0
    assert law(ctx(5.0)) == pytest.approx(0.5)
    assert law(ctx(20.0, clearance=0.25)) == pytest.approx(0.75)
    assert law(ctx(5.0, clearance=0.25)) == pytest.approx(0.75)
    # the command difference does not enter
    assert law(ctx(5.0, w_op=3.0)) == law(ctx(5.0))


def test_constant_alpha_and_errors():
    assert ConstantAlpha(0.3)(ctx(1.0)) == 0.3
    for bad in (-0.1, 1.1, float("nan")):
        with pytest.raises(ConfigurationError, match="value"):
            ConstantAlpha(bad)
    with pytest.raises(ConfigurationError, match="d0"):
        EnesBookAlpha(d0=0.0)
    with pytest.raises(ConfigurationError, match="delta0"):
        EnesBookAlpha(delta0=-1.0)
    with pytest.raises(ConfigurationError, match="difference"):
        EnesBookAlpha(difference="pose")
