"""The shared-control node's settings from ROS parameters (or a YAML file), validated at start.

:func:`load_settings` takes the node's private parameters as one nested dict
(what ``rospy.get_param("~")`` returns, or a YAML file's content) and returns
:class:`NodeSettings` plus a ready controller; every bad parameter is reported
at once in one :class:`ParameterError` (one line per parameter, naming it, its
value and what it must be). No ROS import here: tested without ROS.

Defaults are the published code's topics (piraka9011/jackal_bsc,
``config/bsc_params.yaml``), so the node replaces its ``bsc_node``; that file's
own keys (``bsc_teleop_topic``, ``bsc_nav_topic``, ``bsc_topic``, ``odom_topic``,
``goal_topic``) are accepted as they are, so an existing parameter file loads.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from ..arbitration import AlphaLaw, ConstantAlpha, EnesBookAlpha, ObstacleDistanceAlpha
from ..blend_qp import BlendedQPController
from ..controller import SharedController
from ..exceptions import BscQPError
from ..kinematics import DifferentialDrive, RobotModel
from ..linear_blend import LinearBlendController
from ..tasks import ObstacleBarrier
from .convert import ScanOffset

__all__ = ["NodeSettings", "ParameterError", "load_settings", "build_controller", "DEFAULTS", "PARAMETER_DOCS"]


class ParameterError(BscQPError, ValueError):
    """One or more node parameters are invalid; ``problems`` holds one line per bad parameter."""

    def __init__(self, problems: list[str]) -> None:
        self.problems = list(problems)
        super().__init__("invalid node parameters:\n  " + "\n  ".join(self.problems))


#: Every parameter with its default (nested dicts = ROS sub-namespaces).
DEFAULTS: dict[str, Any] = {
    "operator_topic": "/jackal_bsc/key_vel_stamped",
    "operator_stamped": True,
    "agent_topic": "/jackal_bsc/nav_vel_stamped",
    "agent_stamped": True,
    "odom_topic": "/odometry/filtered",
    "goal_topic": "/move_base_simple/goal",
    "scan_topic": "/scan",
    "cmd_topic": "/jackal_bsc/bsc_vel",
    "cmd_stamped": False,
    "cmd_frame_id": "base_link",
    "status_topic": "/jackal_bsc/status",
    "rate_hz": 20.0,
    "odom_timeout_s": 0.5,
    "scan_timeout_s": 0.5,
    "require_scan": True,
    "max_latency_s": 0.0,
    "scan_offset": {"x": 0.0, "y": 0.0, "yaw": 0.0},
    "controller": "qp",
    "robot": {"preset": "jackal"},
    "alpha": {"law": "enes_book", "d0": 15.0, "delta0": 3.0, "difference": "yaw", "literal_eq1": False,
              "c0": 1.0, "alpha_min": 0.0, "value": 0.5},
    "priority": "strict",
    "barrier": {"enabled": True, "safety_distance_m": 0.05, "decay_rate_per_s": 0.0, "max_points": 16,
                "influence_m": 1.5},
    "deflection": {"enabled": False},
    "backend": "daqp",
    "operator_timeout_s": 0.5,
    "autonomy_timeout_s": 0.5,
    "on_operator_loss": "autonomy",
}

#: One line of documentation per parameter (the README's table is generated from the same words).
PARAMETER_DOCS: dict[str, str] = {
    "operator_topic": "operator command in (published code: `/jackal_bsc/key_vel_stamped`)",
    "operator_stamped": "operator topic is `geometry_msgs/TwistStamped` (else `Twist`)",
    "agent_topic": "autonomous agent's command in (move_base's, stamped by the published code's relay)",
    "agent_stamped": "agent topic is `TwistStamped` (else `Twist`)",
    "odom_topic": "`nav_msgs/Odometry`: the pose the controller uses",
    "goal_topic": "`geometry_msgs/PoseStamped` goal, read in the odometry frame (alpha law's distance)",
    "scan_topic": "`sensor_msgs/LaserScan`: obstacle points for the barrier rows",
    "cmd_topic": "command out (published code: `/jackal_bsc/bsc_vel`, muxed to `/cmd_vel`)",
    "cmd_stamped": "publish `TwistStamped` (else `Twist`)",
    "cmd_frame_id": "frame_id of a stamped command",
    "status_topic": "`diagnostic_msgs/DiagnosticStatus` per tick: alpha, fallback, reason, active constraints, "
                    "solve time; `<status_topic>/alpha` is a `std_msgs/Float64`",
    "rate_hz": "control rate [Hz] of the timer",
    "odom_timeout_s": "odometry older than this [s] (by arrival) -> publish zero",
    "scan_timeout_s": "scan older than this [s] (by arrival) counts as lost",
    "require_scan": "a lost scan -> publish zero (false: run without obstacle rows)",
    "max_latency_s": "stamped commands whose stamp is older than this on arrival [s] are dropped (0 = off)",
    "scan_offset": "`{x, y, yaw}`: laser frame in the base frame [m, m, rad]",
    "controller": "`qp`, `linear` or `linear-angular` (published code's yaw-only blend)",
    "robot": "`{preset: jackal or turtlebot2, max_linear, max_angular, max_linear_accel, max_angular_accel, "
             "radius, wheel_radius, track_width, max_wheel_speed}` (SI units)",
    "alpha": "`{law: enes_book, adaptive (Eq. 2 inside AdaptiveAlpha), obstacle_distance or constant, d0, delta0, "
             "difference (yaw or twist), literal_eq1, c0, alpha_min, value}`",
    "priority": "`strict` (lexicographic) or `weighted`",
    "deflection": "`{enabled}`: turn a blocked forward command toward the nearest free heading "
                  "(ObstacleDeflection; qp only; the simulator's `adaptive` recipe turns it on)",
    "barrier": "`{enabled, safety_distance_m, decay_rate_per_s (0 = default), max_points, influence_m}`",
    "backend": "QP backend: `daqp`, `osqp`, `casadi`, `qpsolvers:<name>`",
    "operator_timeout_s": "operator command older than this [s] (by arrival) is absent",
    "autonomy_timeout_s": "agent command older than this [s] (by arrival) is absent",
    "on_operator_loss": "`autonomy` (agent alone) or `brake`",
}

#: The published code's parameter names -> ours (those it reads but we do not need are ignored).
_ALIASES = {"bsc_teleop_topic": "operator_topic", "bsc_nav_topic": "agent_topic", "bsc_topic": "cmd_topic"}
_IGNORED = {"nav_topic", "teleop_topic", "nav_topic_stamped", "teleop_topic_stamped"}
_ROBOT_FIELDS = ("max_linear", "max_angular", "max_linear_accel", "max_angular_accel", "radius", "wheel_radius",
                 "track_width", "max_wheel_speed")


@dataclass(frozen=True)
class NodeSettings:
    """Validated node settings (see :data:`PARAMETER_DOCS` for each field's meaning)."""

    operator_topic: str
    operator_stamped: bool
    agent_topic: str
    agent_stamped: bool
    odom_topic: str
    goal_topic: str
    scan_topic: str
    cmd_topic: str
    cmd_stamped: bool
    cmd_frame_id: str
    status_topic: str
    rate_hz: float
    odom_timeout_s: float
    scan_timeout_s: float
    require_scan: bool
    max_latency_s: float
    scan_offset: ScanOffset
    controller_params: dict[str, Any] = field(repr=False, default_factory=dict)


class _Checker:
    def __init__(self, params: dict[str, Any]) -> None:
        self.params = params
        self.problems: list[str] = []

    def bad(self, name: str, value: Any, requirement: str) -> None:
        self.problems.append(f"~{name}={value!r}: {requirement}")

    def _raw(self, name: str) -> Any:
        node: Any = self.params
        default: Any = DEFAULTS
        for part in name.split("/"):
            node = node.get(part, None) if isinstance(node, dict) else None
            default = default.get(part) if isinstance(default, dict) else None
        return default if node is None else node

    def text(self, name: str, choices: tuple[str, ...] | None = None) -> str:
        val = self._raw(name)
        if not isinstance(val, str) or not val:
            self.bad(name, val, "must be a non-empty string")
            return str(DEFAULTS.get(name, ""))
        if choices is not None and val not in choices:
            self.bad(name, val, f"must be one of {', '.join(choices)}")
        return val

    def flag(self, name: str) -> bool:
        val = self._raw(name)
        if not isinstance(val, bool):
            self.bad(name, val, "must be true or false")
            return False
        return val

    def number(self, name: str, *, low: float = -math.inf, positive: bool = False, nonneg: bool = False) -> float:
        val = self._raw(name)
        if isinstance(val, bool) or not isinstance(val, int | float) or not math.isfinite(float(val)):
            self.bad(name, val, "must be a finite number")
            return 1.0
        val = float(val)
        if positive and val <= 0.0:
            self.bad(name, val, "must be > 0")
        elif nonneg and val < 0.0:
            self.bad(name, val, "must be >= 0")
        elif val < low:
            self.bad(name, val, f"must be >= {low}")
        return val


def _normalise(params: dict[str, Any], chk: _Checker) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, val in params.items():
        if key in _IGNORED:
            continue
        name = _ALIASES.get(key, key)
        if name not in DEFAULTS:
            chk.bad(key, val, f"unknown parameter (known: {', '.join(sorted(DEFAULTS))})")
            continue
        if isinstance(DEFAULTS[name], dict):
            if not isinstance(val, dict):
                chk.bad(key, val, "must be a namespace (a mapping)")
                continue
            for sub in val:
                if sub not in DEFAULTS[name] and not (name == "robot" and sub in _ROBOT_FIELDS):
                    chk.bad(f"{name}/{sub}", val[sub], f"unknown parameter (known: {', '.join(DEFAULTS[name])})")
        out[name] = val
    return out


def load_settings(params: dict[str, Any] | None) -> tuple[NodeSettings, SharedController]:
    """Validate the node's parameters and build the controller.

    Args:
        params: The node's private parameters (nested dict; missing keys take :data:`DEFAULTS`).

    Raises:
        ParameterError: Listing every bad parameter, one per line.
    """
    if params is None:
        params = {}
    if not isinstance(params, dict):
        raise ParameterError([f"~={params!r}: the parameters must be a mapping"])
    chk = _Checker({})
    chk.params = _normalise(params, chk)
    topics = {n: chk.text(n) for n in ("operator_topic", "agent_topic", "odom_topic", "goal_topic", "scan_topic",
                                       "cmd_topic", "status_topic", "cmd_frame_id")}
    flags = {n: chk.flag(n) for n in ("operator_stamped", "agent_stamped", "cmd_stamped", "require_scan")}
    rate = chk.number("rate_hz", positive=True)
    if rate > 1000.0:
        chk.bad("rate_hz", rate, "must be <= 1000 Hz")
    nums = {n: chk.number(n, positive=True) for n in ("odom_timeout_s", "scan_timeout_s")}
    max_latency = chk.number("max_latency_s", nonneg=True)
    offset = ScanOffset(chk.number("scan_offset/x"), chk.number("scan_offset/y"), chk.number("scan_offset/yaw"))
    ctrl_params = _controller_params(chk)
    controller: SharedController | None = None
    if not chk.problems:
        try:
            controller = build_controller(ctrl_params)
        except BscQPError as exc:  # a value the core's own checks reject (e.g. an unknown backend)
            chk.problems.append(f"controller: {exc}")
        except (TypeError, ValueError) as exc:
            chk.problems.append(f"controller: {exc}")
    if chk.problems or controller is None:
        raise ParameterError(chk.problems)
    settings = NodeSettings(
        operator_topic=topics["operator_topic"], operator_stamped=flags["operator_stamped"],
        agent_topic=topics["agent_topic"], agent_stamped=flags["agent_stamped"], odom_topic=topics["odom_topic"],
        goal_topic=topics["goal_topic"], scan_topic=topics["scan_topic"], cmd_topic=topics["cmd_topic"],
        cmd_stamped=flags["cmd_stamped"], cmd_frame_id=topics["cmd_frame_id"], status_topic=topics["status_topic"],
        rate_hz=rate, odom_timeout_s=nums["odom_timeout_s"], scan_timeout_s=nums["scan_timeout_s"],
        require_scan=flags["require_scan"], max_latency_s=max_latency, scan_offset=offset,
        controller_params=ctrl_params)
    return settings, controller


def _controller_params(chk: _Checker) -> dict[str, Any]:
    kind = chk.text("controller", ("qp", "linear", "linear-angular"))
    preset = chk.text("robot/preset", ("jackal", "turtlebot2"))
    robot_over: dict[str, float] = {}
    robot_ns = chk.params.get("robot", {}) if isinstance(chk.params.get("robot"), dict) else {}
    for name in _ROBOT_FIELDS:
        if name in robot_ns:
            robot_over[name] = chk.number(f"robot/{name}", positive=True)
    law = chk.text("alpha/law", ("enes_book", "adaptive", "obstacle_distance", "constant"))
    alpha: dict[str, Any] = {"law": law}
    if law in ("enes_book", "adaptive"):
        alpha.update(d0=chk.number("alpha/d0", positive=True), delta0=chk.number("alpha/delta0", positive=True),
                     difference=chk.text("alpha/difference", ("yaw", "twist")),
                     literal_eq1=chk.flag("alpha/literal_eq1"))
    elif law == "obstacle_distance":
        alpha.update(d0=chk.number("alpha/d0", positive=True), c0=chk.number("alpha/c0", positive=True),
                     alpha_min=chk.number("alpha/alpha_min", nonneg=True))
    else:
        value = chk.number("alpha/value", nonneg=True)
        if value > 1.0:
            chk.bad("alpha/value", value, "must be in [0, 1]")
        alpha.update(value=value)
    barrier = {"enabled": chk.flag("barrier/enabled"),
               "safety_distance_m": chk.number("barrier/safety_distance_m", nonneg=True),
               "decay_rate_per_s": chk.number("barrier/decay_rate_per_s", nonneg=True),
               "max_points": chk.number("barrier/max_points", positive=True),
               "influence_m": chk.number("barrier/influence_m", positive=True)}
    if barrier["max_points"] != int(barrier["max_points"]):
        chk.bad("barrier/max_points", barrier["max_points"], "must be an integer")
    return {
        "controller": kind, "robot": preset, "robot_overrides": robot_over, "alpha": alpha,
        "priority": chk.text("priority", ("strict", "weighted")), "barrier": barrier,
        "deflection": chk.flag("deflection/enabled"),
        "backend": chk.text("backend"),
        "operator_timeout_s": chk.number("operator_timeout_s", positive=True),
        "autonomy_timeout_s": chk.number("autonomy_timeout_s", positive=True),
        "on_operator_loss": chk.text("on_operator_loss", ("autonomy", "brake")),
    }


def _alpha_law(spec: dict[str, Any]) -> AlphaLaw:
    if spec["law"] in ("enes_book", "adaptive"):
        base = EnesBookAlpha(d0=spec["d0"], delta0=spec["delta0"], difference=spec["difference"],
                             literal_eq1=spec["literal_eq1"])
        if spec["law"] == "adaptive":
            from ..authority import AdaptiveAlpha

            return AdaptiveAlpha(base)  # Eq. 2 inside trust, latency weighting and cancellation commitment
        return base
    if spec["law"] == "obstacle_distance":
        return ObstacleDistanceAlpha(d0=spec["d0"], c0=spec["c0"], alpha_min=spec["alpha_min"])
    return ConstantAlpha(spec["value"])


def build_controller(spec: dict[str, Any]) -> SharedController:
    """The controller a validated parameter set describes (``spec`` from :func:`load_settings`)."""
    robot: RobotModel
    if spec["robot"] == "turtlebot2":
        robot = DifferentialDrive.turtlebot2(**spec["robot_overrides"])
    else:
        robot = DifferentialDrive.jackal(**spec["robot_overrides"])
    common: dict[str, Any] = dict(operator_timeout_s=spec["operator_timeout_s"],
                                  autonomy_timeout_s=spec["autonomy_timeout_s"],
                                  on_operator_loss=spec["on_operator_loss"])
    alpha = _alpha_law(spec["alpha"])
    if spec["controller"] == "qp":
        b = spec["barrier"]
        barrier: ObstacleBarrier | None = None
        if b["enabled"]:
            barrier = ObstacleBarrier(safety_distance_m=b["safety_distance_m"],
                                      decay_rate_per_s=b["decay_rate_per_s"] or None,
                                      max_points=int(b["max_points"]), influence_m=b["influence_m"])
        deflection = None
        if spec.get("deflection"):
            from ..deflection import ObstacleDeflection

            deflection = ObstacleDeflection(margin_m=b["safety_distance_m"])
        return BlendedQPController(robot, alpha=alpha, priority=spec["priority"], obstacle_barrier=barrier,
                                   backend=spec["backend"], deflection=deflection, **common)
    if spec["controller"] == "linear-angular":
        return LinearBlendController(robot, alpha=alpha, variant="angular", **common)
    return LinearBlendController(robot, alpha=alpha, variant="task", **common)
