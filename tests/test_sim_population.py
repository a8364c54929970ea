"""Operators that vary like people: learning, fatigue, run-to-run variability."""

from __future__ import annotations

import numpy as np
import pytest

from bsc_qp import ConfigurationError
from bsc_qp.sim.operators import OperatorParams, sample_operators
from bsc_qp.sim.population import SessionEffects, sample_session_effects, session_operator

BASE = sample_operators(1, 0)[0]


def test_no_effects_gives_the_base_operator() -> None:
    assert session_operator(BASE, SessionEffects(), 3, 8, 11) is BASE


def test_learning_makes_early_runs_slower_and_noisier_and_the_last_run_the_base() -> None:
    e = SessionEffects(learning_exponent=0.2)
    first, last = session_operator(BASE, e, 0, 8, 1), session_operator(BASE, e, 7, 8, 1)
    assert first.cruise_speed_m_per_s == pytest.approx(BASE.cruise_speed_m_per_s * (1 / 8) ** 0.2)
    assert first.steering_noise_rad_per_s > BASE.steering_noise_rad_per_s
    assert first.reaction_time_s > BASE.reaction_time_s
    assert last.cruise_speed_m_per_s == pytest.approx(BASE.cruise_speed_m_per_s)


def test_fatigue_grows_reaction_time_over_the_session() -> None:
    e = SessionEffects(fatigue=0.1)
    assert session_operator(BASE, e, 7, 8, 1).reaction_time_s == pytest.approx(BASE.reaction_time_s * 1.1)
    assert session_operator(BASE, e, 0, 8, 1).reaction_time_s == pytest.approx(BASE.reaction_time_s)


def test_run_to_run_variability_is_seeded_and_has_the_stated_spread() -> None:
    e = SessionEffects(within_sd=0.1)
    a, b = session_operator(BASE, e, 7, 8, 5), session_operator(BASE, e, 7, 8, 5)
    assert a == b
    speeds = np.array([session_operator(BASE, e, 7, 8, s).cruise_speed_m_per_s for s in range(2000)])
    assert np.std(np.log(speeds / BASE.cruise_speed_m_per_s)) == pytest.approx(0.1, rel=0.1)
    assert all(isinstance(session_operator(BASE, e, 3, 8, s), OperatorParams) for s in range(200))  # all valid


def test_population_effects_are_seeded_and_within_the_assumed_ranges() -> None:
    a, b = sample_session_effects(50, 3), sample_session_effects(50, 3)
    assert a == b and a != sample_session_effects(50, 4)
    assert all(0.05 <= e.learning_exponent <= 0.30 and 0 <= e.fatigue <= 0.1 and 0.05 <= e.within_sd <= 0.15
               for e in a)
    assert sample_operators(3, 3) == sample_operators(3, 3)  # base traits unchanged by the new stream


def test_bad_session_arguments_name_the_value() -> None:
    with pytest.raises(ConfigurationError, match="position"):
        session_operator(BASE, SessionEffects(), 8, 8, 0)
    with pytest.raises(ConfigurationError, match="n_runs"):
        session_operator(BASE, SessionEffects(), 0, 0, 0)
    with pytest.raises(ConfigurationError, match="within_sd"):
        SessionEffects(within_sd=2.0)


def test_study_runs_get_per_run_traits_shared_by_the_controllers_of_a_run() -> None:
    from bsc_qp.study.sweep import plan_study

    specs = plan_study("validation", ("qp", "linear"), n_operators=2, seed=0)
    by_run: dict = {}
    for s in specs:
        by_run.setdefault((s.operator, s.condition.name), set()).add(s.operator_params)
    assert all(len(v) == 1 for v in by_run.values())  # paired: one person per run
    op0 = {next(iter(v)) for (op, _), v in by_run.items() if op == 0}
    assert len(op0) == 8  # but the person differs from run to run
