"""What the shared-control node does each tick, without ROS: latest inputs, watchdog, controller step.

:class:`SharedControlLoop` keeps the latest valid message of each input with
its *arrival* time; :meth:`SharedControlLoop.tick` runs the controller with
ages measured from those arrival times (the watchdog) and returns the command
and the status fields. The ROS node (:mod:`bsc_qp.ros.node`) only moves
messages in and out; the simulator-free tests drive this class directly.

Safety rules (in order):

* no odometry yet, or odometry older than ``odom_timeout_s`` -> zero command,
  ``fallback=True``, reason ``odometry_lost``;
* ``require_scan`` and no scan yet / older than ``scan_timeout_s`` -> zero
  command, reason ``scan_lost``;
* otherwise the controller decides (its watchdog handles stale operator or agent).

A malformed message raises nothing out of the ``on_*`` methods: it is counted,
remembered in ``last_rejection`` (shown in the status) and the input it would
have replaced is dropped, so it counts as absent (the controller's fallback
applies) instead of being used stale-but-trusted.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..controller import EMPTY_OBSTACLES, ControlResult, SharedController
from ..exceptions import InvalidInput
from ..types import Pose2D, Twist
from .convert import goal_from_pose_stamped, points_from_scan, pose_from_odometry, status_fields, twist_from_msg
from .params import NodeSettings

__all__ = ["SharedControlLoop", "TickOutput"]

_ZERO = Twist(0.0, 0.0)


@dataclass(frozen=True, slots=True)
class TickOutput:
    """One tick: the command to publish and the status fields (see :func:`~bsc_qp.ros.convert.status_fields`)."""

    command: Twist
    status: dict[str, Any]
    result: ControlResult | None


@dataclass
class _Latest:
    value: Any = None
    arrival_s: float = -1.0
    latency_s: float | None = None
    frame_id: str = ""


class SharedControlLoop:
    """Latest inputs + watchdog + controller (times in seconds on one clock, e.g. ROS time).

    Args:
        settings: Validated node settings.
        controller: The shared controller to step each tick.
    """

    def __init__(self, settings: NodeSettings, controller: SharedController) -> None:
        self.settings = settings
        self.controller = controller
        self.dt = 1.0 / settings.rate_hz
        self._in: dict[str, _Latest] = {k: _Latest() for k in ("operator", "agent", "odom", "scan", "goal")}
        self.rejected: dict[str, int] = {k: 0 for k in self._in}
        self.last_rejection = ""
        self.ticks = 0

    # -- inputs ---------------------------------------------------------------------------------
    def _reject(self, name: str, exc: Exception) -> str:
        self.rejected[name] += 1
        self._in[name] = _Latest()
        self.last_rejection = f"{name}: {exc}"
        return self.last_rejection

    def _accept(self, name: str, value: Any, now_s: float, stamp_s: float | None, frame_id: str = "") -> str | None:
        latency = None if stamp_s is None else now_s - stamp_s
        if (latency is not None and self.settings.max_latency_s > 0.0 and name in ("operator", "agent")
                and latency > self.settings.max_latency_s):
            return self._reject(name, InvalidInput("header.stamp", latency,
                                                   f"latency {latency:.3f} s > max_latency_s"))
        self._in[name] = _Latest(value, now_s, latency, frame_id)
        return None

    def _on(self, name: str, convert: Any, msg: Any, now_s: float) -> str | None:
        try:
            got = convert(msg)
        except (InvalidInput, TypeError, ValueError, AttributeError) as exc:
            return self._reject(name, exc)
        return self._accept(name, got.value, now_s, got.stamp_s, got.frame_id)

    def on_operator(self, msg: Any, now_s: float) -> str | None:
        """An operator ``Twist``/``TwistStamped`` arrived at ``now_s``; returns the rejection text or None."""
        return self._on("operator", twist_from_msg, msg, now_s)

    def on_agent(self, msg: Any, now_s: float) -> str | None:
        """An agent ``Twist``/``TwistStamped`` arrived at ``now_s``."""
        return self._on("agent", twist_from_msg, msg, now_s)

    def on_odometry(self, msg: Any, now_s: float) -> str | None:
        """A ``nav_msgs/Odometry`` arrived at ``now_s``."""
        return self._on("odom", pose_from_odometry, msg, now_s)

    def on_goal(self, msg: Any, now_s: float) -> str | None:
        """A ``geometry_msgs/PoseStamped`` goal arrived (kept until replaced)."""
        return self._on("goal", goal_from_pose_stamped, msg, now_s)

    def on_scan(self, msg: Any, now_s: float) -> str | None:
        """A ``sensor_msgs/LaserScan`` arrived at ``now_s``."""
        return self._on("scan", lambda m: points_from_scan(m, self.settings.scan_offset), msg, now_s)

    # -- tick -------------------------------------------------------------------------------------
    def frame_warning(self) -> str:
        """Non-empty when the goal's frame differs from the odometry's (the goal is read as odometry coordinates)."""
        g, o = self._in["goal"], self._in["odom"]
        if g.value is not None and o.value is not None and g.frame_id and o.frame_id and g.frame_id != o.frame_id:
            return (f"goal frame {g.frame_id!r} differs from odometry frame {o.frame_id!r}: the goal is read as "
                    f"{o.frame_id!r} coordinates (no tf lookup)")
        return ""

    def _age(self, name: str, now_s: float) -> float | None:
        got = self._in[name]
        if got.value is None:
            return None
        return max(0.0, now_s - got.arrival_s)

    def tick(self, now_s: float) -> TickOutput:
        """Run one control tick at ``now_s`` and return what to publish."""
        self.ticks += 1
        s = self.settings
        extra: dict[str, Any] = {
            "operator_age_s": self._age("operator", now_s), "agent_age_s": self._age("agent", now_s),
            "operator_latency_s": self._in["operator"].latency_s, "agent_latency_s": self._in["agent"].latency_s,
            "rejected": sum(self.rejected.values()), "last_rejection": self.last_rejection,
            "warning": self.frame_warning(),
        }
        odom_age = self._age("odom", now_s)
        if odom_age is None or odom_age > s.odom_timeout_s:
            return self._stop("odometry_lost", odom_age, extra)
        scan_age = self._age("scan", now_s)
        scan_ok = scan_age is not None and scan_age <= s.scan_timeout_s
        if s.require_scan and not scan_ok:
            return self._stop("scan_lost", scan_age, extra)
        obstacles: np.ndarray = self._in["scan"].value if scan_ok else EMPTY_OBSTACLES
        pose: Pose2D = self._in["odom"].value
        op_age, ag_age = extra["operator_age_s"], extra["agent_age_s"]
        res = self.controller.step(
            pose=pose,
            operator=self._in["operator"].value,
            autonomy=self._in["agent"].value,
            goal=self._in["goal"].value,
            obstacles=obstacles,
            dt=self.dt,
            operator_age_s=0.0 if op_age is None else op_age,
            autonomy_age_s=0.0 if ag_age is None else ag_age,
            # stamped latency for the alpha law; a stamp slightly ahead of this clock (skew) counts as 0
            operator_latency_s=None if (lat := self._in["operator"].latency_s) is None else max(0.0, lat),
        )
        return TickOutput(res.command, status_fields(res, **extra), res)

    def _stop(self, reason: str, age: float | None, extra: dict[str, Any]) -> TickOutput:
        self.controller.reset(_ZERO)  # the robot is told zero: acceleration limits restart from rest
        status = {"alpha": float("nan"), "fallback": True, "status": reason,
                  "reason": f"{reason} (age {'never received' if age is None else f'{age:.3f} s'})",
                  "active": (), "solve_time_s": 0.0, "cmd_v": 0.0, "cmd_w": 0.0, "error": True, **extra}
        return TickOutput(_ZERO, status, None)
