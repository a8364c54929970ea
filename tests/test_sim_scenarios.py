"""Scenario loading, validation errors and seeded layouts."""

from __future__ import annotations

import json

import numpy as np
import pytest

from bsc_qp.exceptions import ConfigurationError
from bsc_qp.sim.geometry import polyline_distance
from bsc_qp.sim.scenarios import Scenario, ScenarioError, build_layout, list_scenarios, load_scenario


def test_builtin_scenarios_load():
    assert list_scenarios() == ["construction", "doorway", "lab"]
    door = load_scenario("doorway")
    assert door.robot_preset == "turtlebot2"
    assert door.robot_model().radius == pytest.approx(0.18)
    assert door.finish.kind == "line"
    jackal = load_scenario("construction").robot_model()
    assert jackal.max_linear == pytest.approx(1.0)  # paper: speeds set to 1.0 m/s


def test_doorway_geometry_matches_the_paper():
    door = load_scenario("doorway")
    route = np.vstack(([[door.start.x, door.start.y]], np.asarray(door.route)))
    length = float(np.sum(np.hypot(*np.diff(route, axis=0).T)))
    assert 6.0 <= length <= 8.0
    bucket = [c for c in door.circles if c.label == "bucket"]
    assert len(bucket) == 1 and bucket[0].radius_m == pytest.approx(0.15)
    # the door gap in the y = 3.4 wall is 0.85 m between wall surfaces
    door_walls = sorted((w for w in door.walls if w.a[1] == w.b[1] == 3.4), key=lambda w: w.a[0])
    gap = door_walls[1].a[0] - door_walls[0].b[0] - 0.5 * (door_walls[0].thickness_m + door_walls[1].thickness_m)
    assert gap == pytest.approx(0.85)


def test_round_trip_through_dict():
    for name in list_scenarios():
        s = load_scenario(name)
        assert Scenario.from_dict(s.to_dict()) == s


@pytest.mark.parametrize("name", ["construction", "lab"])
def test_seeded_layout_is_deterministic_and_keeps_the_route_clear(name):
    s = load_scenario(name)
    a = build_layout(s, np.random.default_rng(7))
    b = build_layout(s, np.random.default_rng(7))
    assert a == b
    robot_r = s.robot_model().radius
    route = np.vstack(([[s.start.x, s.start.y]], np.asarray(s.route)))
    spec = s.random_obstacles
    fixed = set(s.circles) | set(s.boxes)
    for seed in range(10):
        lay = build_layout(s, np.random.default_rng(seed))
        assert s.people.count[0] <= len(lay.people) <= s.people.count[1]
        for p in lay.people:
            assert s.people.speed_m_s[0] <= p.speed_m_s <= s.people.speed_m_s[1]
        for obs in [*lay.circles, *lay.boxes]:
            if obs in fixed:
                continue
            bound = getattr(obs, "radius_m", None) or obs.bounding_radius_m
            assert polyline_distance(np.asarray([obs.center]), route)[0] >= bound + robot_r + spec.route_clearance_m


def test_construction_layout_changes_with_the_seed():
    s = load_scenario("construction")
    assert build_layout(s, np.random.default_rng(0)) != build_layout(s, np.random.default_rng(1))


def _doorway_dict() -> dict:
    return load_scenario("doorway").to_dict()


def _write(tmp_path, data) -> str:
    path = tmp_path / "s.json"
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    return str(path)


def test_user_scenario_from_file(tmp_path):
    d = _doorway_dict()
    d["name"] = "my_doorway"
    s = load_scenario(_write(tmp_path, d))
    assert s.name == "my_doorway"


@pytest.mark.parametrize(
    ("mutate", "needle"),
    [
        (lambda d: d.pop("goal"), "goal: missing required key"),
        (lambda d: d.update(goal="here"), "goal: expected a list of 2 numbers"),
        (lambda d: d.update(time_limit_s=-1), "time_limit_s: must be > 0"),
        (lambda d: d.update(goal=[0.0, 3.4]), "goal: (0.00, 3.40) is inside walls["),
        (lambda d: d.update(start=[2.0, 1.7, 0.0]), "start: (2.00, 1.70) is inside circles[0] (bucket)"),
        (lambda d: d["robot"].update(preset="pr2"), "unknown robot preset 'pr2'"),
        (lambda d: d.update(colour="blue"), "colour: unknown key"),
        (lambda d: d["walls"][0].update(a=[1, 2, 3]), "walls[0].a: expected a list of 2 numbers"),
        (lambda d: d.update(route=[[2.0, 3.4], [2.0, 4.2]]), "route: the route from the start passes walls["),
        (lambda d: d["finish"].update(kind="teleport"), "finish.kind"),
    ],
)
def test_bad_scenarios_raise_clear_errors(tmp_path, mutate, needle):
    d = _doorway_dict()
    mutate(d)
    with pytest.raises(ScenarioError) as info:
        load_scenario(_write(tmp_path, d))
    assert needle in str(info.value)
    assert isinstance(info.value, ConfigurationError)


def test_bad_json_and_unknown_name(tmp_path):
    with pytest.raises(ScenarioError, match="not valid JSON"):
        load_scenario(_write(tmp_path, "{nope"))
    with pytest.raises(ScenarioError, match="built-in: \\['construction', 'doorway', 'lab'\\]"):
        load_scenario("moon_base")
