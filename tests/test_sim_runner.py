"""Episodes end to end: solvability, determinism, safety of the QP controller, records."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from bsc_qp.exceptions import ConfigurationError
from bsc_qp.sim.metrics import METRIC_NAMES
from bsc_qp.sim.runner import CONTROLLERS, SERIES_NAMES, Disturbance, EpisodeRecord, make_controller, run_episode
from bsc_qp.sim.scenarios import load_scenario


@pytest.mark.parametrize("name", ["doorway", "construction", "lab"])
def test_every_scenario_is_solvable_by_the_agent_alone(name):
    rec = run_episode(name, "autonomy", seed=0)
    assert rec.metrics["success"] is True
    assert rec.metrics["robot_at_fault_collisions"] == 0
    assert rec.metrics["mean_alpha"] == pytest.approx(1.0)


def test_manual_operator_reaches_the_goal_on_the_doorway():
    rec = run_episode("doorway", "manual", seed=0)
    assert rec.metrics["success"] is True
    assert rec.metrics["mean_alpha"] == 0.0
    # manual sends the received operator command straight through, only saturated to the limits
    robot = load_scenario("doorway").robot_model()
    s = rec.series
    prev = np.zeros(2)
    for k in range(len(s["t"])):
        if np.isfinite(s["op_v"][k]):
            expected = robot.saturate(np.array([s["op_v"][k], s["op_w"][k]]), prev, 0.05)
            np.testing.assert_allclose([s["cmd_v"][k], s["cmd_w"][k]], expected, atol=1e-9)
        prev = np.array([s["cmd_v"][k], s["cmd_w"][k]])


def _comparable(rec: EpisodeRecord) -> dict:
    d = rec.to_dict()
    d["series"].pop("solve_time_s")
    return d


@pytest.mark.parametrize(("name", "controller"), [("doorway", "qp"), ("construction", "linear")])
def test_same_seed_gives_an_identical_record(name, controller):
    dist = Disturbance(delay_range_s=(0.2, 0.6), jitter_s=0.1, visual_delay_s=0.2, drift_rad_per_s=0.1)
    scen = dataclasses.replace(load_scenario(name), time_limit_s=30.0)  # long enough for people, contacts
    a = run_episode(scen, controller, seed=3, disturbance=dist)
    b = run_episode(scen, controller, seed=3, disturbance=dist)
    assert _comparable(a) == _comparable(b)
    for key in SERIES_NAMES:
        if key != "solve_time_s":
            np.testing.assert_array_equal(a.series[key], b.series[key])


# A handful of (scenario, delay, drift) cells of the grid delay {0, 0.5, 1, 2} s x drift {0, 0.1, 0.3, 0.5}
# rad/s; the whole grid runs in benchmarks/bench_sim_safety.py.
SAFETY_CELLS = [
    ("doorway", 0.0, 0.0),
    ("doorway", 1.0, 0.3),
    ("doorway", 2.0, 0.5),
    ("construction", 0.5, 0.1),
    ("construction", 2.0, 0.3),
    ("lab", 1.0, 0.0),
    ("lab", 0.5, 0.5),
]


@pytest.mark.parametrize(("name", "delay_s", "drift"), SAFETY_CELLS)
def test_qp_has_no_robot_at_fault_collisions(name, delay_s, drift):
    rec = run_episode(name, "qp", seed=1, disturbance=Disturbance(delay_s=delay_s, drift_rad_per_s=drift),
                      record_series=False)
    assert rec.metrics["robot_at_fault_collisions"] == 0, rec.collision_events
    assert rec.metrics["min_clearance_m"] > -0.005


def test_record_has_the_contract_fields_and_round_trips(tmp_path):
    rec = run_episode("doorway", "linear-angular", seed=0, disturbance=Disturbance(delay_s=0.5))
    assert tuple(rec.metrics) == METRIC_NAMES
    assert set(rec.series) == set(SERIES_NAMES)
    n = len(rec.series["t"])
    assert all(len(v) == n for v in rec.series.values())
    assert rec.metrics["time_s"] == pytest.approx(n * 0.05)
    # the operator's first command arrives after the 0.5 s delay
    assert np.all(np.isnan(rec.series["op_v"][:10])) and np.isfinite(rec.series["op_v"][10])
    path = tmp_path / "rec.json"
    rec.to_json(path)
    back = EpisodeRecord.from_json(path)
    assert back.metrics == rec.metrics
    assert back.disturbance == rec.disturbance
    assert back.operator == rec.operator
    np.testing.assert_array_equal(back.series["x"], rec.series["x"])
    json.loads(path.read_text())  # strict JSON (no NaN tokens)
    assert "NaN" not in path.read_text()


def test_record_series_false_keeps_metrics():
    rec = run_episode("doorway", "autonomy", seed=0, record_series=False)
    assert rec.series == {} and rec.people_paths == []
    assert rec.metrics["success"] is True


def test_people_paths_are_recorded():
    rec = run_episode("construction", "autonomy", seed=0)
    assert 2 <= len(rec.people_paths) <= 4
    assert all(p.shape == (len(rec.series["t"]), 2) for p in rec.people_paths)


def test_bad_arguments():
    with pytest.raises(ConfigurationError, match="choose one of"):
        run_episode("doorway", "telepathy")
    with pytest.raises(ConfigurationError, match="integer multiple"):
        run_episode("doorway", "qp", physics_hz=30.0)
    with pytest.raises(ConfigurationError, match="delay_s"):
        Disturbance(delay_s=-1.0)
    with pytest.raises(ConfigurationError, match="delay_range_s"):
        Disturbance(delay_range_s=(1.0, 0.5))


def test_controller_factory_knows_every_name():
    robot = load_scenario("doorway").robot_model()
    for name in CONTROLLERS:
        assert hasattr(make_controller(name, robot), "step")
