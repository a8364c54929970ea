"""What one episode produced (:class:`EpisodeRecord`), and its JSON form."""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .disturbances import Disturbance
from .files import write_text_atomic
from .operators import OperatorParams

__all__ = ["EpisodeRecord"]

_NAN = float("nan")


@dataclass
class EpisodeRecord:
    """Everything one episode produced.

    Attributes:
        scenario: Scenario name.
        controller: Controller name (one of :data:`CONTROLLERS`).
        seed: Seed.
        disturbance: Injected faults.
        operator: Operator parameters used.
        metrics: See :mod:`bsc_qp.sim.metrics` (keys exactly ``METRIC_NAMES``).
        series: Per-control-tick arrays (keys :data:`SERIES_NAMES`); poses true/map
            unless ``odom_*``; ``op_*`` is the operator command the controller received
            (NaN before the first arrives), ``op_sent_*`` the one the operator issued;
            ``n_active`` the number of active constraints of the controller's tick (float),
            ``obstacle_active`` 1.0 when one of them is an obstacle row (label ``obstacle_*``).
        geometry: Static geometry for plotting (JSON-able).
        people_paths: One (T, 2) array per person [m].
        collision_events: Dicts with ``t, x, y, impulse, robot_at_fault, other, approach_speed_m_s``.
        active: Per tick, the labels of the controller's active constraints (empty
            unless ``record_series``).
        status: Per tick, the controller's status string (empty unless ``record_series``).
        timing: Wall-clock measurements, not reproducible: ``solve_time_s`` (per-tick
            solver time [s], an array; only with ``record_series``) and ``wall_s``
            (episode wall time [s]).
    """

    scenario: str
    controller: str
    seed: int
    disturbance: Disturbance
    operator: Any
    metrics: dict[str, float | int | bool]
    series: dict[str, np.ndarray]
    geometry: dict = field(default_factory=dict)
    people_paths: list[np.ndarray] = field(default_factory=list)
    collision_events: list[dict] = field(default_factory=list)
    active: list[list[str]] = field(default_factory=list)
    status: list[str] = field(default_factory=list)
    timing: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able dict (NaN/inf become None)."""
        return {
            "scenario": self.scenario,
            "controller": self.controller,
            "seed": self.seed,
            "disturbance": dataclasses.asdict(self.disturbance),
            "operator": None if self.operator is None else dataclasses.asdict(self.operator),
            "metrics": {k: _json_num(v) for k, v in self.metrics.items()},
            "series": {k: [_json_num(x) for x in np.asarray(v, dtype=float).tolist()] for k, v in self.series.items()},
            "geometry": self.geometry,
            "people_paths": [np.asarray(p, dtype=float).tolist() for p in self.people_paths],
            "collision_events": [dict(e) for e in self.collision_events],
            "active": [list(a) for a in self.active],
            "status": list(self.status),
            "timing": {k: _json_timing(v) for k, v in self.timing.items()},
        }

    def to_json(self, path: str | Path) -> None:
        """Write :meth:`to_dict` as JSON, atomically (temporary file in the same folder, then ``os.replace``)."""
        write_text_atomic(path, json.dumps(self.to_dict(), indent=1))

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> EpisodeRecord:
        """Rebuild a record from :meth:`to_dict` output."""
        op = d.get("operator")
        if op is not None:
            op = OperatorParams(**{k: tuple(v) if isinstance(v, list) else v for k, v in op.items()})  # type: ignore[arg-type]
        metrics = {k: (_NAN if v is None else v) for k, v in d["metrics"].items()}
        return cls(
            scenario=d["scenario"],
            controller=d["controller"],
            seed=int(d["seed"]),
            disturbance=Disturbance.from_dict(d["disturbance"]),
            operator=op,
            metrics=metrics,
            series={k: np.array([_NAN if x is None else x for x in v], dtype=float) for k, v in d["series"].items()},
            geometry=d.get("geometry", {}),
            people_paths=[np.asarray(p, dtype=float).reshape(-1, 2) for p in d.get("people_paths", [])],
            collision_events=list(d.get("collision_events", [])),
            active=[[str(x) for x in a] for a in d.get("active", [])],
            status=[str(x) for x in d.get("status", [])],
            timing={k: np.array([_NAN if x is None else x for x in v], dtype=float) if isinstance(v, list) else v
                    for k, v in d.get("timing", {}).items()},
        )

    @classmethod
    def from_json(cls, path: str | Path) -> EpisodeRecord:
        """Read a record written by :meth:`to_json`."""
        return cls.from_dict(json.loads(Path(path).read_text()))


def _json_timing(v: Any) -> Any:
    if isinstance(v, (np.ndarray, list, tuple)):
        return [_json_num(x) for x in np.asarray(v, dtype=float).tolist()]
    return _json_num(v)


def _json_num(v: Any) -> Any:
    if isinstance(v, bool) or v is None:
        return v
    if isinstance(v, (int, np.integer)):
        return int(v)
    f = float(v)
    return f if math.isfinite(f) else None
