"""The shared-control node's settings from ROS parameters (or a YAML file), validated at start.

:func:`load_settings` takes the node's private parameters as one nested dict
(what ``rospy.get_param("~")`` returns, or a YAML file's content) and returns
:class:`NodeSettings` plus the built recipe (controller and pose filter, from
:func:`bsc_qp.recipes.build`, the factory every host uses: ``~recipe`` takes the
simulator's spec grammar, e.g. ``_recipe:=paper``, ``_recipe:=qp+estimator``,
``_recipe:=adaptive``); every bad parameter is reported at once in one
:class:`ParameterError` (one line per parameter, naming it, its value and what
it must be). No ROS import here: tested without ROS.

Defaults are the published code's topics (piraka9011/jackal_bsc,
``config/bsc_params.yaml``), so the node replaces its ``bsc_node``; that file's
own keys (``bsc_teleop_topic``, ``bsc_nav_topic``, ``bsc_topic``, ``odom_topic``,
``goal_topic``) are accepted as they are, so an existing parameter file loads.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from .. import recipes
from .._checks import Checker
from ..constraints import SpeedSeparationBarrier
from ..estimation import ODOMETRY_MODELS
from ..exceptions import BscQPError
from ..kinematics import DifferentialDrive, RobotModel
from ..tasks import ObstacleBarrier
from .convert import ScanOffset

__all__ = ["NodeSettings", "ParameterError", "load_settings", "build_recipe", "DEFAULTS", "PARAMETER_DOCS",
           "parameter_table"]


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
    "corrected_odom_topic": "/jackal_bsc/odometry/corrected",
    "cmd_stamped": False,
    "cmd_frame_id": "base_link",
    "status_topic": "/jackal_bsc/status",
    "rate_hz": 20.0,
    "odom_timeout_s": 0.5,
    "scan_timeout_s": 0.5,
    "require_scan": True,
    "max_latency_s": 0.0,
    "scan_offset": {"x": 0.0, "y": 0.0, "yaw": 0.0},
    "people_topic": "/people",
    "people_timeout_s": 0.5,
    "scan_velocity": "auto",
    "recipe": "paper",
    "robot": {"preset": "jackal"},
    "alpha": {"d0": 15.0, "delta0": 3.0, "difference": "yaw", "literal_eq1": False,
              "c0": 1.0, "alpha_min": 0.0, "value": 0.5},
    "priority": "strict",
    "barrier": {"enabled": True, "safety_distance_m": 0.05, "decay_rate_per_s": 0.0, "max_points": 16,
                "influence_m": 1.5},
    "estimator": {"odometry_model": "gyro-bias"},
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
    "corrected_odom_topic": "`nav_msgs/Odometry` out, only with an estimator in the recipe: the odometry with "
                            "the drift-corrected pose, for the navigation stack (the agent) to navigate on",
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
    "people_topic": "tracked people, `sensor_msgs/PointCloud` (centres; channels `vx`, `vy` [m/s], optional "
                    "`radius` [m]) in the base or odometry frame: scan points on a person move with them",
    "people_timeout_s": "tracked people older than this [s] (by arrival) are not used",
    "scan_velocity": "`estimate`: without fresh tracked people, point velocities from consecutive scans "
                     "(bsc_qp.scan_motion); `off`: every point static; `auto`: estimate with the `+ssm` barrier "
                     "(which never credits motion away, so a spurious receding estimate costs nothing), off with "
                     "the one-step barrier (which would credit it); the status's `point_velocities` says which "
                     "(`given`, `estimated`, `static`)",
    "recipe": "the controller, its alpha law and aids, in the simulator's spec grammar (bsc_qp.recipes): `paper` "
              "(= `qp`, the paper's law), `qp+estimator`, `adaptive` (= `qp:adaptive+deflection+estimator`), "
              "`adaptive+ssm` (the speed-and-separation barrier), `linear`, `linear-angular` (published code's "
              "yaw-only blend), `linear-stop`, `operator-cbf`, ...",
    "robot": "`{preset: jackal or turtlebot2, max_linear, max_angular, max_linear_accel, max_angular_accel, "
             "radius, wheel_radius, track_width, max_wheel_speed}` (SI units)",
    "alpha": "the recipe's alpha law's constants: `{d0, delta0, difference (yaw or twist), literal_eq1}` (Eq. 2, "
             "also inside `adaptive`), `{d0, c0, alpha_min}` (`obstacle-distance`), `{value}` (`constant`)",
    "priority": "`strict` (lexicographic) or `weighted`",
    "estimator": "`{odometry_model: gyro-bias or frame-rotation}`: how this robot's odometry carries a heading "
                 "error into its position (the recipe's `+estimator` undoes it)",
    "barrier": "`{enabled, safety_distance_m, decay_rate_per_s (0 = default), max_points, influence_m}`",
    "backend": "QP backend: `daqp`, `osqp`, `casadi`, `qpsolvers:<name>`",
    "operator_timeout_s": "operator command older than this [s] (by arrival) is absent",
    "autonomy_timeout_s": "agent command older than this [s] (by arrival) is absent",
    "on_operator_loss": "`autonomy` (agent alone) or `brake`",
}

#: Parameters of earlier versions that ``~recipe`` replaced -> what to write instead.
_REPLACED = {"controller": "~recipe (e.g. _recipe:=qp, _recipe:=linear-angular)",
             "deflection": "~recipe with +deflection (e.g. _recipe:=qp:adaptive+deflection)"}
def parameter_table() -> str:
    """The parameters as a Markdown table (``| parameter | default | meaning |``), from :data:`DEFAULTS` and
    :data:`PARAMETER_DOCS`: the documentation's table is this text, never retyped."""

    def show(v: Any) -> str:
        if isinstance(v, dict):
            return ", ".join(f"{k}: {show(x) if not isinstance(x, str) else chr(34) + x + chr(34)}"
                             for k, x in v.items())
        return str(v).lower() if isinstance(v, bool) else str(v)

    rows = ["| parameter | default | meaning |", "|---|---|---|"]
    rows += [f"| `~{k}` | `{show(v)}` | {PARAMETER_DOCS[k]} |" for k, v in DEFAULTS.items()]
    return "\n".join(rows)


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
    corrected_odom_topic: str
    cmd_stamped: bool
    cmd_frame_id: str
    status_topic: str
    rate_hz: float
    odom_timeout_s: float
    scan_timeout_s: float
    require_scan: bool
    max_latency_s: float
    scan_offset: ScanOffset
    recipe: str = "paper"
    people_topic: str = "/people"
    people_timeout_s: float = 0.5
    scan_velocity: str = "auto"
    controller_params: dict[str, Any] = field(repr=False, default_factory=dict)


def _problem(name: str, value: Any, requirement: str) -> str:
    """One line of :class:`ParameterError`: ``~name=value: requirement``."""
    return f"~{name}={value!r}: {requirement}"


class _Params:
    """The node's parameters read by ``a/b`` name (a missing one takes :data:`DEFAULTS`) and checked by the one
    checker, :class:`bsc_qp._checks.Checker`, in ``collect`` mode: every bad value is kept as one line."""

    def __init__(self) -> None:
        self.params: dict[str, Any] = {}
        self.check = Checker(_problem, collect=True)
        self.problems: list[str] = self.check.problems

    def raw(self, name: str) -> Any:
        node: Any = self.params
        default: Any = DEFAULTS
        for part in name.split("/"):
            node = node.get(part, None) if isinstance(node, dict) else None
            default = default.get(part) if isinstance(default, dict) else None
        return default if node is None else node

    def text(self, name: str, choices: tuple[str, ...] | None = None) -> str:
        return self.check.text(name, self.raw(name), choices=choices, default=str(DEFAULTS.get(name, "")))

    def flag(self, name: str) -> bool:
        return self.check.flag(name, self.raw(name))

    def number(self, name: str, **bounds: Any) -> float:
        """A finite number within ``bounds`` (:meth:`Checker.number`'s); 1.0 stands in for a bad one."""
        return self.check.number(name, self.raw(name), default=1.0, **bounds)

    def positive(self, name: str) -> float:
        return self.number(name, minimum=0.0, strict=True)

    def nonnegative(self, name: str, maximum: float | None = None) -> float:
        return self.number(name, minimum=0.0, maximum=maximum)


def _normalise(params: dict[str, Any], chk: _Params) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, val in params.items():
        if key in _IGNORED:
            continue
        name = _ALIASES.get(key, key)
        if name in _REPLACED:
            chk.check.fail(key, val, f"replaced by {_REPLACED[name]}")
            continue
        if name == "alpha" and isinstance(val, dict) and "law" in val:
            chk.check.fail("alpha/law", val["law"], "replaced by ~recipe's :ALPHA (e.g. _recipe:=qp:adaptive, "
                    "_recipe:=qp:obstacle-distance)")
            val = {k: v for k, v in val.items() if k != "law"}
        if name not in DEFAULTS:
            chk.check.fail(key, val, f"unknown parameter (known: {', '.join(sorted(DEFAULTS))})")
            continue
        if isinstance(DEFAULTS[name], dict):
            if not isinstance(val, dict):
                chk.check.fail(key, val, "must be a namespace (a mapping)")
                continue
            for sub in val:
                if sub not in DEFAULTS[name] and not (name == "robot" and sub in _ROBOT_FIELDS):
                    chk.check.fail(f"{name}/{sub}", val[sub], f"unknown parameter (known: {', '.join(DEFAULTS[name])})")
        out[name] = val
    return out


def load_settings(params: dict[str, Any] | None) -> tuple[NodeSettings, recipes.Built]:
    """Validate the node's parameters and build the recipe (controller and pose filter).

    Args:
        params: The node's private parameters (nested dict; missing keys take :data:`DEFAULTS`).

    Raises:
        ParameterError: Listing every bad parameter, one per line.
    """
    if params is None:
        params = {}
    if not isinstance(params, dict):
        raise ParameterError([f"~={params!r}: the parameters must be a mapping"])
    chk = _Params()
    chk.params = _normalise(params, chk)
    topics = {n: chk.text(n) for n in ("operator_topic", "agent_topic", "odom_topic", "goal_topic", "scan_topic",
                                       "cmd_topic", "corrected_odom_topic", "status_topic", "cmd_frame_id",
                                       "people_topic")}
    scan_velocity = chk.text("scan_velocity", ("auto", "estimate", "off"))
    flags = {n: chk.flag(n) for n in ("operator_stamped", "agent_stamped", "cmd_stamped", "require_scan")}
    rate = chk.number("rate_hz", minimum=0.0, strict=True, maximum=1000.0, unit="Hz")
    nums = {n: chk.positive(n) for n in ("odom_timeout_s", "scan_timeout_s", "people_timeout_s")}
    max_latency = chk.nonnegative("max_latency_s")
    offset = ScanOffset(chk.number("scan_offset/x"), chk.number("scan_offset/y"), chk.number("scan_offset/yaw"))
    ctrl_params = _controller_params(chk)
    built: recipes.Built | None = None
    if not chk.problems:
        try:
            built = build_recipe(ctrl_params)
        except BscQPError as exc:  # a value the core's own checks reject (e.g. an unknown backend)
            chk.check.fail("recipe", ctrl_params["recipe"], str(exc))
        except (TypeError, ValueError) as exc:
            chk.check.fail("recipe", ctrl_params["recipe"], str(exc))
    if chk.problems or built is None:
        raise ParameterError(chk.problems)
    settings = NodeSettings(
        operator_topic=topics["operator_topic"], operator_stamped=flags["operator_stamped"],
        agent_topic=topics["agent_topic"], agent_stamped=flags["agent_stamped"], odom_topic=topics["odom_topic"],
        goal_topic=topics["goal_topic"], scan_topic=topics["scan_topic"], cmd_topic=topics["cmd_topic"],
        corrected_odom_topic=topics["corrected_odom_topic"],
        cmd_stamped=flags["cmd_stamped"], cmd_frame_id=topics["cmd_frame_id"], status_topic=topics["status_topic"],
        rate_hz=rate, odom_timeout_s=nums["odom_timeout_s"], scan_timeout_s=nums["scan_timeout_s"],
        require_scan=flags["require_scan"], max_latency_s=max_latency, scan_offset=offset,
        recipe=ctrl_params["recipe"], controller_params=ctrl_params, people_topic=topics["people_topic"],
        people_timeout_s=nums["people_timeout_s"],
        scan_velocity=(scan_velocity if scan_velocity != "auto" else
                       "estimate" if "ssm" in recipes.parse(ctrl_params["recipe"]).aids else "off"))
    return settings, built


def _controller_params(chk: _Params) -> dict[str, Any]:
    spec = chk.text("recipe")
    try:
        recipe = recipes.parse(spec)
    except BscQPError as exc:
        chk.check.fail("recipe", spec, str(exc))
        recipe = recipes.parse("paper")
    preset = chk.text("robot/preset", ("jackal", "turtlebot2"))
    robot_over: dict[str, float] = {}
    robot_ns = chk.params.get("robot", {}) if isinstance(chk.params.get("robot"), dict) else {}
    for name in _ROBOT_FIELDS:
        if name in robot_ns:
            robot_over[name] = chk.positive(f"robot/{name}")
    alpha = {"d0": chk.positive("alpha/d0"), "delta0": chk.positive("alpha/delta0"),
             "difference": chk.text("alpha/difference", ("yaw", "twist")),
             "literal_eq1": chk.flag("alpha/literal_eq1"), "c0": chk.positive("alpha/c0"),
             "alpha_min": chk.nonnegative("alpha/alpha_min", maximum=1.0),
             "value": chk.nonnegative("alpha/value", maximum=1.0)}
    barrier = {"enabled": chk.flag("barrier/enabled"),
               "safety_distance_m": chk.nonnegative("barrier/safety_distance_m"),
               "decay_rate_per_s": chk.nonnegative("barrier/decay_rate_per_s"),
               "max_points": chk.positive("barrier/max_points"),
               "influence_m": chk.positive("barrier/influence_m")}
    if barrier["max_points"] != int(barrier["max_points"]):
        chk.check.fail("barrier/max_points", barrier["max_points"], "must be an integer")
    return {
        "recipe": recipe.spec, "robot": preset, "robot_overrides": robot_over, "alpha": alpha,
        "priority": chk.text("priority", ("strict", "weighted")), "barrier": barrier,
        "odometry_model": chk.text("estimator/odometry_model", ODOMETRY_MODELS),
        "backend": chk.text("backend"),
        "operator_timeout_s": chk.positive("operator_timeout_s"),
        "autonomy_timeout_s": chk.positive("autonomy_timeout_s"),
        "on_operator_loss": chk.text("on_operator_loss", ("autonomy", "brake")),
    }


def build_recipe(spec: dict[str, Any]) -> recipes.Built:
    """The controller and pose filter a validated parameter set describes (``spec`` from :func:`load_settings`),
    through :func:`bsc_qp.recipes.build`."""
    robot: RobotModel
    if spec["robot"] == "turtlebot2":
        robot = DifferentialDrive.turtlebot2(**spec["robot_overrides"])
    else:
        robot = DifferentialDrive.jackal(**spec["robot_overrides"])
    b, a = spec["barrier"], spec["alpha"]
    barrier: ObstacleBarrier | None = None
    if b["enabled"]:  # the ssm aid's barrier (SpeedSeparationBarrier) or the one-step one, with these settings
        kind = SpeedSeparationBarrier if "ssm" in recipes.parse(spec["recipe"]).aids else ObstacleBarrier
        barrier = kind(safety_distance_m=b["safety_distance_m"], decay_rate_per_s=b["decay_rate_per_s"] or None,
                       max_points=int(b["max_points"]), influence_m=b["influence_m"])
    options = recipes.RecipeOptions(
        d0=a["d0"], delta0=a["delta0"], difference=a["difference"], literal_eq1=a["literal_eq1"], c0=a["c0"],
        alpha_min=a["alpha_min"], alpha_value=a["value"], priority=spec["priority"], barrier=barrier,
        backend=spec["backend"], operator_timeout_s=spec["operator_timeout_s"],
        autonomy_timeout_s=spec["autonomy_timeout_s"], on_operator_loss=spec["on_operator_loss"],
        deflection_margin_m=b["safety_distance_m"], odometry_model=spec["odometry_model"])
    return recipes.build(spec["recipe"], robot, options)
