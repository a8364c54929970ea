"""Declarative scenarios: frozen dataclasses loaded from JSON.

A scenario is data: a robot preset, a start pose and a goal in the **map**
frame, a finish rule, a time limit, a route (the global plan the simulated
operator follows and the agent receives), static walls and obstacles, walking
people, and optional seeded randomisation (scattered obstacles, how many
people walk). :func:`build_layout` turns a scenario plus a
``numpy.random.Generator`` into the concrete, fully placed
:class:`ScenarioLayout` an episode runs in.

Built-in scenarios (``bsc_qp/sim/scenarios/*.json``):

* ``doorway`` - the paper's first study (TurtleBot 2): drive a short distance,
  turn left, go around a bucket, pass a doorway, finish past a marker.
* ``construction`` - the second study's construction area (Jackal): open
  ~15 x 10 m area, seeded scattered boxes/barrels, 2-4 walking people.
* ``lab`` - the second study's lab (Jackal): tight 1.5 m corridors, 1-3 people.

Add your own with :func:`load_scenario` on a JSON file of the same shape
(see ``doorway.json``); every key is checked at every level, and problems
raise :class:`ScenarioError` naming the file's key (``walls[2].thickness_m``).

Rooms: :mod:`.model` (the dataclasses and their JSON form), :mod:`.reader`
(typed reads naming the key path), :mod:`.loading` (names, files, parsing),
:mod:`.validation` (room for the robot), :mod:`.layout` (seeded choices).
"""

from .layout import ScenarioLayout, build_layout
from .loading import MAX_TIME_LIMIT_S, SCENARIO_DIR, list_scenarios, load_scenario, parse_scenario
from .model import (
    ROBOT_PRESETS,
    BoxObstacle,
    CircleObstacle,
    FinishRule,
    PeopleSpec,
    PersonRoute,
    RandomObstaclesSpec,
    Scenario,
    ScenarioError,
    Wall,
)

__all__ = [
    "ScenarioError",
    "Wall",
    "CircleObstacle",
    "BoxObstacle",
    "FinishRule",
    "PeopleSpec",
    "PersonRoute",
    "RandomObstaclesSpec",
    "Scenario",
    "ScenarioLayout",
    "ROBOT_PRESETS",
    "SCENARIO_DIR",
    "MAX_TIME_LIMIT_S",
    "list_scenarios",
    "load_scenario",
    "parse_scenario",
    "build_layout",
]
