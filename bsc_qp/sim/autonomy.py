"""Old import path of the DWA agent; the agent lives in :mod:`bsc_qp.sim.agent`."""

from .agent import DWAAgent, DWAConfig

__all__ = ["DWAConfig", "DWAAgent"]
