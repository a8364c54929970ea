"""The example scenarios in examples/scenarios/ (issue 12, part 4a): they load, pass the checks, the agent's planner
can reach the goal, and closed-loop episodes finish.

Seeds: seed 0 only, the first one tried (no seed was searched for); what other seeds do is in the README.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pymunk", reason="the 'sim' extra is not installed")

from bsc_qp.cli import main  # noqa: E402
from bsc_qp.sim.agent.config import DWAConfig  # noqa: E402
from bsc_qp.sim.scenarios import build_layout, load_scenario  # noqa: E402
from bsc_qp.sim.scenarios.validation import static_clearance  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = {name: ROOT / "examples" / "scenarios" / f"{name}.json" for name in ("zigzag", "hall")}


@pytest.mark.parametrize("name", sorted(EXAMPLES))
def test_example_loads_through_the_public_loader_and_round_trips(name):
    scen = load_scenario(EXAMPLES[name])  # runs every check of bsc_qp.sim.scenarios.validation
    assert scen.name == name and scen.robot_preset == "jackal"
    assert load_scenario(str(EXAMPLES[name])) == scen
    from bsc_qp.sim.scenarios import parse_scenario

    assert parse_scenario(json.loads(json.dumps(scen.to_dict())), name) == scen


def _planner_reachable(layout, robot_radius: float, config: DWAConfig) -> bool:
    """Is the goal's cell connected to the start's on the agent planner's grid over the whole (static) map?

    The planner's rule (bsc_qp.sim.agent.navfn): a cell is free when its clearance is at least
    ``radius + margin_m + planner_resolution_m / 2``; cells connect to their 8 neighbours. Here the clearance is
    the exact distance to the static geometry (the planner sees the same surfaces through the scan).
    """
    from scipy import ndimage

    res = config.planner_resolution_m
    s = layout.scenario
    xs = [p[0] for w in layout.walls for p in (w.a, w.b)]
    ys = [p[1] for w in layout.walls for p in (w.a, w.b)]
    ix = np.arange(math.floor((min(xs) - s.start.x) / res), math.ceil((max(xs) - s.start.x) / res) + 1)
    iy = np.arange(math.floor((min(ys) - s.start.y) / res), math.ceil((max(ys) - s.start.y) / res) + 1)
    gx, gy = np.meshgrid(s.start.x + ix * res, s.start.y + iy * res)
    d, _ = static_clearance(np.column_stack((gx.ravel(), gy.ravel())), layout.walls, layout.circles, layout.boxes)
    free = (d.min(axis=1) >= robot_radius + config.margin_m + 0.5 * res).reshape(gx.shape)
    labels, _ = ndimage.label(free, structure=np.ones((3, 3), dtype=bool))
    start = (int(np.argmin(np.abs(iy))), int(np.argmin(np.abs(ix))))
    goal = (int(np.argmin(np.abs(gy[:, 0] - s.goal[1]))), int(np.argmin(np.abs(gx[0] - s.goal[0]))))
    return bool(free[start] and free[goal] and labels[start] == labels[goal])


@pytest.mark.parametrize("name", sorted(EXAMPLES))
def test_start_and_goal_are_connected_on_the_planners_grid(name):
    scen = load_scenario(EXAMPLES[name])
    robot = scen.robot_model()
    for seed in range(5):  # the hall's boxes and barrels move with the seed
        layout = build_layout(scen, np.random.default_rng(seed))
        assert _planner_reachable(layout, robot.radius, DWAConfig()), (name, seed)


def test_the_zigzag_passage_is_narrow_for_the_planner():
    """The passage (0.95 m clear) is within one planner cell of what the planner can pass.

    The planner needs a cell row with ``radius + margin + res / 2 = 0.42 m`` to both sides, i.e. 0.84 m clear plus
    up to one cell (0.1 m) for the grid's alignment. Deepen the south cabinet by 12 cm (0.83 m clear) and no row
    is free.
    """
    import dataclasses

    scen = load_scenario(EXAMPLES["zigzag"])
    robot = scen.robot_model()
    layout = build_layout(scen, np.random.default_rng(0))
    assert _planner_reachable(layout, robot.radius, DWAConfig())
    (south,) = [b for b in layout.boxes if b.label == "cabinet south"]
    deeper = dataclasses.replace(south, center=(south.center[0], south.center[1] + 0.06),
                                 size_m=(south.size_m[0], south.size_m[1] + 0.12))
    boxes = tuple(deeper if b is south else b for b in layout.boxes)
    assert not _planner_reachable(dataclasses.replace(layout, boxes=boxes), robot.radius, DWAConfig())


@pytest.mark.parametrize("name", sorted(EXAMPLES))
@pytest.mark.parametrize("controller", ["autonomy", "qp"])
def test_an_episode_finishes_through_the_cli(name, controller, tmp_path, capsys):
    """``bsc-qp run --scenario examples/scenarios/NAME.json --controller CONTROLLER`` finishes on seed 0."""
    out = tmp_path / "rec.json"
    assert main(["run", "--scenario", str(EXAMPLES[name]), "--controller", controller, "--seed", "0",
                 "--no-progress", "--out", str(out)]) == 0
    assert f"scenario {name}" in capsys.readouterr().out
    metrics = json.loads(out.read_text())["metrics"]
    assert metrics["success"] is True, metrics
    assert metrics["robot_at_fault_collisions"] == 0, metrics
