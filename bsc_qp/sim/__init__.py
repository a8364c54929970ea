"""The simulator wing: a pymunk world of the paper's studies, used as any user would use the core.

Main entry points (needs the ``sim`` extra: pymunk, matplotlib)::

    from bsc_qp.sim import Disturbance, run_episode
    rec = run_episode("doorway", "qp", disturbance=Disturbance(delay_s=1.0, drift_rad_per_s=0.3), seed=0)
    rec.metrics["success"], rec.metrics["time_s"]

Modules: :mod:`~bsc_qp.sim.scenarios` (declarative JSON scenarios),
:mod:`~bsc_qp.sim.world` (pymunk physics, contacts), :mod:`~bsc_qp.sim.sensors`
(laser scanner, odometry), :mod:`~bsc_qp.sim.disturbances` (latency, visual
delay, drift), :mod:`~bsc_qp.sim.people`, :mod:`~bsc_qp.sim.autonomy` (DWA
agent), :mod:`~bsc_qp.sim.operators` (simulated humans),
:mod:`~bsc_qp.sim.runner`, :mod:`~bsc_qp.sim.metrics`, :mod:`~bsc_qp.sim.plotting`.
"""

from .metrics import METRIC_NAMES
from .runner import CONTROLLERS, Disturbance, EpisodeRecord, make_controller, run_episode
from .scenarios import Scenario, ScenarioError, build_layout, list_scenarios, load_scenario

__all__ = [
    "CONTROLLERS",
    "METRIC_NAMES",
    "Disturbance",
    "EpisodeRecord",
    "Scenario",
    "ScenarioError",
    "build_layout",
    "list_scenarios",
    "load_scenario",
    "make_controller",
    "run_episode",
]
