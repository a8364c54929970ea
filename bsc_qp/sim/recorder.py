"""The per-tick series of an episode: one table of columns, each with the one place its value comes from."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..types import Pose2D, Twist

__all__ = ["Tick", "SeriesRecorder", "SERIES_NAMES", "TIMING_NAMES"]

_NAN = float("nan")


@dataclass(frozen=True, slots=True)
class Tick:
    """What one control tick did (returned by :meth:`bsc_qp.sim.episode.Episode.tick`).

    Attributes:
        k: Tick index (0-based).
        t: Simulated time at the start of the tick [s].
        true_pose: Ground-truth pose (map frame) at the start of the tick.
        odom_pose: The (drifted) odometry pose the controller and agent were given.
        operator_sent: What the simulated operator issued (before latency).
        operator_received: The latest delivered operator command, or None.
        agent: The agent's command, or None (``manual``).
        result: The controller's result (``command``, ``alpha``, ``fallback``, ``active``, ``status``, ...).
        clearance_m: Smallest robot clearance during the tick's physics [m].
        done: The finish rule was met after this tick's physics.
    """

    k: int
    t: float
    true_pose: Pose2D
    odom_pose: Pose2D
    operator_sent: Twist
    operator_received: Twist | None
    agent: Twist | None
    result: Any
    clearance_m: float
    done: bool


def _obstacle_active(tick: Tick) -> float:
    return 1.0 if any(str(a).startswith("obstacle_") for a in tick.result.active) else 0.0


#: (series name, value of one tick) - the record's ``series`` keys, in order.
COLUMNS: tuple[tuple[str, Callable[[Tick], float]], ...] = (
    ("t", lambda s: s.t),
    ("x", lambda s: s.true_pose.x),
    ("y", lambda s: s.true_pose.y),
    ("theta", lambda s: s.true_pose.theta),
    ("odom_x", lambda s: s.odom_pose.x),
    ("odom_y", lambda s: s.odom_pose.y),
    ("odom_theta", lambda s: s.odom_pose.theta),
    ("op_v", lambda s: _NAN if s.operator_received is None else s.operator_received.v),
    ("op_w", lambda s: _NAN if s.operator_received is None else s.operator_received.w),
    ("op_sent_v", lambda s: s.operator_sent.v),
    ("op_sent_w", lambda s: s.operator_sent.w),
    ("ag_v", lambda s: _NAN if s.agent is None else s.agent.v),
    ("ag_w", lambda s: _NAN if s.agent is None else s.agent.w),
    ("cmd_v", lambda s: s.result.command.v),
    ("cmd_w", lambda s: s.result.command.w),
    ("alpha", lambda s: float(s.result.alpha)),
    ("fallback", lambda s: 1.0 if s.result.fallback else 0.0),
    ("n_active", lambda s: float(len(tuple(s.result.active)))),
    ("obstacle_active", _obstacle_active),
    ("clearance_m", lambda s: s.clearance_m),
)
SERIES_NAMES = tuple(name for name, _ in COLUMNS)
#: Wall-clock series kept in ``EpisodeRecord.timing`` (not deterministic, so not in ``series``).
TIMING_NAMES = ("solve_time_s",)


class SeriesRecorder:
    """Collects the series of every tick (always: the metrics need them) and, with ``detail``, the
    active-constraint labels, statuses, solver times and people's positions.

    Args:
        n_people: Number of walking people.
        detail: Keep the per-tick details (``record_series`` of :func:`~bsc_qp.sim.runner.run_episode`).
    """

    def __init__(self, n_people: int, detail: bool) -> None:
        self.detail = detail
        self._cols: list[list[float]] = [[] for _ in COLUMNS]
        self.solve_times: list[float] = []
        self.active: list[list[str]] = []
        self.status: list[str] = []
        self.people: list[list[tuple[float, float]]] = [[] for _ in range(n_people)]

    def record(self, tick: Tick, people_xy: Callable[[], list[tuple[float, float]]]) -> None:
        """Append one tick; ``people_xy`` gives the people's positions after its physics (called with detail)."""
        for (_, value), col in zip(COLUMNS, self._cols, strict=True):
            col.append(value(tick))
        self.solve_times.append(float(tick.result.solve_time_s))
        if self.detail:
            self.active.append([str(a) for a in tick.result.active])
            self.status.append(str(tick.result.status))
            for row, xy in zip(self.people, people_xy(), strict=True):
                row.append(xy)

    def series(self) -> dict[str, np.ndarray]:
        """The series as float arrays, keyed by :data:`SERIES_NAMES`."""
        return {name: np.asarray(col, dtype=float) for name, col in zip(SERIES_NAMES, self._cols, strict=True)}

    def people_paths(self) -> list[np.ndarray]:
        """One (T, 2) path per person [m] (empty lists without detail)."""
        return [np.asarray(r, dtype=float).reshape(-1, 2) for r in self.people] if self.detail else []
