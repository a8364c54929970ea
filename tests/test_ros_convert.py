"""bsc_qp.ros without ROS: message conversions, node parameters and the node's tick logic."""

import math
from types import SimpleNamespace as NS

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from bsc_qp import BlendedQPController, DifferentialDrive, EnesBookAlpha, InvalidInput, Pose2D, Twist
from bsc_qp.ros.convert import (
    ScanOffset,
    goal_from_pose_stamped,
    points_from_scan,
    pose_from_odometry,
    quaternion_from_yaw,
    sec_to_stamp,
    stamp_to_sec,
    status_key_values,
    twist_from_msg,
    yaw_from_quaternion,
)
from bsc_qp.ros.loop import SharedControlLoop
from bsc_qp.ros.params import DEFAULTS, PARAMETER_DOCS, ParameterError, load_settings


def v3(x=0.0, y=0.0, z=0.0):
    return NS(x=x, y=y, z=z)


def twist(v, w, vy=0.0):
    return NS(linear=v3(v, vy), angular=v3(z=w))


def header(t, frame="", ros1=False):
    sec, ns = sec_to_stamp(t)
    stamp = NS(secs=sec, nsecs=ns) if ros1 else NS(sec=sec, nanosec=ns)
    return NS(stamp=stamp, frame_id=frame)


def odom(x, y, yaw, t=0.0):
    qx, qy, qz, qw = quaternion_from_yaw(yaw)
    return NS(header=header(t, "odom"), pose=NS(pose=NS(position=v3(x, y), orientation=NS(x=qx, y=qy, z=qz, w=qw))))


def scan(ranges, a0=-math.pi / 2, da=math.pi / 2, rmin=0.1, rmax=10.0, t=0.0):
    return NS(header=header(t, "laser"), angle_min=a0, angle_increment=da, range_min=rmin, range_max=rmax,
              ranges=list(ranges))


# -- conversions ----------------------------------------------------------------------------------------
def test_twist_plain_and_stamped_ros1_and_ros2():
    got = twist_from_msg(twist(0.4, -0.2, 0.1))
    assert got.value == Twist(0.4, -0.2, 0.1) and got.stamp_s is None
    for ros1 in (False, True):
        got = twist_from_msg(NS(header=header(12.25, "base_link", ros1), twist=twist(0.3, 0.5)))
        assert got.value == Twist(0.3, 0.5) and got.stamp_s == pytest.approx(12.25) and got.frame_id == "base_link"


@pytest.mark.parametrize("bad", [math.nan, math.inf, "fast", None])
def test_twist_malformed_names_the_field(bad):
    with pytest.raises(InvalidInput) as err:
        twist_from_msg(NS(header=header(1.0), twist=twist(bad, 0.0)))
    assert err.value.field == "twist.linear.x"
    with pytest.raises(InvalidInput) as err:
        twist_from_msg(NS(linear=v3(), angular=NS(x=0.0, y=0.0)))  # no angular.z
    assert err.value.field == "angular.z"


@given(st.floats(-math.pi + 1e-9, math.pi - 1e-9), st.floats(0.1, 10.0))
def test_yaw_quaternion_round_trip_any_norm(yaw, scale):
    q = [scale * c for c in quaternion_from_yaw(yaw)]
    assert yaw_from_quaternion(*q) == pytest.approx(yaw, abs=1e-9)


def test_odometry_and_goal():
    got = pose_from_odometry(odom(1.0, -2.0, 0.7, t=3.5))
    assert got.value.x == 1.0 and got.value.y == -2.0 and got.value.theta == pytest.approx(0.7)
    assert got.stamp_s == pytest.approx(3.5) and got.frame_id == "odom"
    bad = odom(0.0, 0.0, 0.0)
    bad.pose.pose.orientation = NS(x=0.0, y=0.0, z=0.0, w=0.0)
    with pytest.raises(InvalidInput, match="non-zero"):
        pose_from_odometry(bad)
    goal = goal_from_pose_stamped(NS(header=header(1.0, "map"), pose=NS(position=v3(4.0, 5.0))))
    assert goal.value == (4.0, 5.0) and goal.frame_id == "map"


def test_scan_points_filtering_and_offset():
    # beams at -90, 0, +90, +180 deg; the 2nd is below range_min, the 4th is inf (no return)
    pts = points_from_scan(scan([1.0, 0.05, 2.0, math.inf])).value
    np.testing.assert_allclose(pts, [[0.0, -1.0], [0.0, 2.0]], atol=1e-12)
    pts = points_from_scan(scan([1.0, math.nan, 20.0]), ScanOffset(x=0.5, y=0.0, yaw=math.pi)).value
    np.testing.assert_allclose(pts, [[0.5, 1.0]], atol=1e-12)  # laser mounted backwards at x = 0.5
    assert points_from_scan(scan([])).value.shape == (0, 2)
    with pytest.raises(InvalidInput) as err:
        points_from_scan(scan([1.0, 1.0], da=0.0))
    assert err.value.field == "angle_increment"
    with pytest.raises(InvalidInput) as err:
        points_from_scan(scan([1.0], rmin=5.0, rmax=1.0))
    assert err.value.field == "range_max"
    with pytest.raises(InvalidInput) as err:
        points_from_scan(scan([1.0], a0=math.nan))
    assert err.value.field == "angle_min"


def test_stamps():
    assert sec_to_stamp(1.5) == (1, 500_000_000)
    assert stamp_to_sec(NS(secs=2, nsecs=250_000_000)) == pytest.approx(2.25)
    with pytest.raises(InvalidInput):
        sec_to_stamp(-1.0)
    with pytest.raises(InvalidInput):
        stamp_to_sec(3.0)


def test_status_levels():
    assert status_key_values({"fallback": False, "status": "optimal", "reason": ""})[:2] == (0, "optimal")
    level, msg, kv = status_key_values({"fallback": True, "status": "solver_failed", "reason": "x",
                                        "active": ("a", "b"), "alpha": 0.25})
    assert level == 1 and msg == "solver_failed: x" and ("active", "a,b") in kv and ("alpha", "0.25") in kv
    assert status_key_values({"error": True, "fallback": True})[0] == 2


# -- parameters -------------------------------------------------------------------------------------------
def test_defaults_are_the_published_codes_topics_and_documented():
    s, built = load_settings({})
    ctrl = built.controller
    assert (s.operator_topic, s.agent_topic, s.odom_topic, s.goal_topic, s.cmd_topic) == (
        "/jackal_bsc/key_vel_stamped", "/jackal_bsc/nav_vel_stamped", "/odometry/filtered",
        "/move_base_simple/goal", "/jackal_bsc/bsc_vel")
    assert s.rate_hz == 20.0 and isinstance(ctrl, BlendedQPController)
    assert set(PARAMETER_DOCS) == set(DEFAULTS)


def test_published_code_parameter_file_loads():
    published = {"nav_topic": "/jackal_bsc/nav_vel", "teleop_topic": "/ps4_cmd_vel",
                 "bsc_nav_topic": "/a/nav", "bsc_teleop_topic": "/a/key", "bsc_topic": "/a/out",
                 "odom_topic": "/odometry/filtered", "goal_topic": "/move_base_simple/goal"}
    s, _ = load_settings(published)
    assert (s.operator_topic, s.agent_topic, s.cmd_topic) == ("/a/key", "/a/nav", "/a/out")


def test_every_bad_parameter_is_reported_once():
    bad = {"rate_hz": -5, "odom_timeout_s": "soon", "operator_stamped": "yes", "recipe": "pid",
           "robot": {"preset": "roomba", "max_linear": -1.0}, "alpha": {"d0": 0.0}, "priority": "lexi",
           "barrier": {"max_points": 2.5}, "frobnicate": 1, "scan_offset": {"yaw": math.nan}}
    with pytest.raises(ParameterError) as err:
        load_settings(bad)
    lines = err.value.problems
    for name in ("~rate_hz=", "~odom_timeout_s=", "~operator_stamped=", "~recipe=", "~robot/preset=",
                 "~robot/max_linear=", "~alpha/d0=", "~priority=", "~barrier/max_points=", "~frobnicate=",
                 "~scan_offset/yaw="):
        assert sum(line.startswith(name) for line in lines) == 1, (name, lines)
    assert len(lines) == 11


def test_parameter_messages_are_the_one_checkers():
    """ros/params words each problem as bsc_qp._checks does everywhere (``~name=value: requirement``)."""
    with pytest.raises(ParameterError) as err:
        load_settings({"rate_hz": 5000, "priority": "lexi", "alpha": {"value": 2}, "odom_timeout_s": "soon",
                       "barrier": {"max_points": 0}})
    assert err.value.problems == ["~rate_hz=5000: must be <= 1000 [Hz]", "~odom_timeout_s='soon': must be a finite "
                                  "number, not a str", "~alpha/value=2: must be <= 1", "~barrier/max_points=0: must be "
                                  "> 0", "~priority='lexi': choose from ['strict', 'weighted']"]


def test_core_rejections_become_parameter_errors():
    with pytest.raises(ParameterError, match="backend"):
        load_settings({"backend": "no-such-solver"})


def test_robot_alpha_and_recipe_choices():
    s, built = load_settings({"recipe": "linear-angular:constant", "robot": {"preset": "turtlebot2",
                              "max_linear": 0.5}, "alpha": {"value": 0.3}})
    ctrl = built.controller
    assert type(ctrl).__name__ == "LinearBlendController" and ctrl.robot.max_linear == 0.5
    assert ctrl.variant == "angular" and ctrl.alpha_law.value == 0.3 and built.pose_filter is None
    s, built = load_settings({"recipe": "adaptive", "estimator": {"odometry_model": "frame-rotation"}})
    assert s.recipe == "adaptive" and built.pose_filter.estimator.config.odometry_model == "frame-rotation"


def test_parameters_that_the_recipe_replaced_say_what_to_write():
    with pytest.raises(ParameterError) as err:
        load_settings({"controller": "linear", "alpha": {"law": "adaptive"}})
    text = str(err.value)
    assert "~controller='linear': replaced by ~recipe" in text and "~alpha/law='adaptive': replaced by" in text


# -- tick logic ------------------------------------------------------------------------------------------
@pytest.fixture
def loop():
    s, built = load_settings({"robot": {"preset": "turtlebot2"}})
    return SharedControlLoop(s, built)


def feed_all(lp, t, op=(0.4, 0.3), ag=(0.4, -0.1), ranges=(5.0, 5.0, 5.0)):
    lp.on_odometry(odom(0.0, 0.0, 0.0, t), t)
    lp.on_scan(scan(ranges), t)
    if op is not None:
        lp.on_operator(NS(header=header(t), twist=twist(*op)), t)
    if ag is not None:
        lp.on_agent(NS(header=header(t), twist=twist(*ag)), t)


def test_no_odometry_publishes_zero(loop):
    out = loop.tick(1.0)
    assert out.command == Twist(0.0, 0.0) and out.status["status"] == "odometry_lost"
    assert out.status["fallback"] and "never received" in out.status["reason"]


def test_tick_matches_the_controller_on_the_same_inputs(loop):
    ref = BlendedQPController(DifferentialDrive.turtlebot2(), alpha=EnesBookAlpha())
    loop.on_goal(NS(header=header(0.0), pose=NS(position=v3(6.0, 0.0))), 0.0)
    obstacles = points_from_scan(scan((5.0, 5.0, 5.0))).value
    for k in range(10):
        t = 1.0 + 0.05 * k
        feed_all(loop, t)
        out = loop.tick(t + 0.01)
        want = ref.step(pose=Pose2D(0.0, 0.0, 0.0), operator=Twist(0.4, 0.3), autonomy=Twist(0.4, -0.1),
                        goal=(6.0, 0.0), obstacles=obstacles, dt=0.05, operator_age_s=0.01, autonomy_age_s=0.01)
        assert out.command == want.command and out.status["alpha"] == want.alpha
    # latency is "time since sent, at the tick" (bsc_qp.loop), as in the simulator: stamped at t, ticked at t + 0.01
    assert out.status["operator_latency_s"] == pytest.approx(0.01)
    assert out.status["operator_age_s"] == pytest.approx(0.01)


def test_watchdog_stale_operator_gives_agent_alone_and_malformed_is_absent(loop):
    feed_all(loop, 1.0)
    loop.on_odometry(odom(0.0, 0.0, 0.0), 1.8)
    loop.on_scan(scan((5.0, 5.0, 5.0)), 1.8)
    loop.on_agent(twist(0.3, 0.0), 1.8)
    out = loop.tick(1.8)  # operator 0.8 s old > 0.5 s timeout
    assert out.status["alpha"] == 1.0 and not out.status["fallback"]
    problem = loop.on_operator(NS(header=header(1.8), twist=twist(math.nan, 0.0)), 1.8)
    assert "twist.linear.x" in problem and loop.rejected["operator"] == 1
    out = loop.tick(1.85)
    assert out.status["alpha"] == 1.0 and "twist.linear.x" in out.status["last_rejection"]
    assert all(math.isfinite(c) for c in (out.command.v, out.command.w))


def test_lost_odometry_and_lost_scan_publish_zero(loop):
    feed_all(loop, 1.0)
    assert loop.tick(1.05).command != Twist(0.0, 0.0)
    out = loop.tick(1.6)  # odometry 0.6 s old
    assert out.command == Twist(0.0, 0.0) and out.status["status"] == "odometry_lost"
    loop.on_odometry(odom(0.0, 0.0, 0.0), 1.6)
    out = loop.tick(1.65)  # scan 0.65 s old
    assert out.command == Twist(0.0, 0.0) and out.status["status"] == "scan_lost"


def test_max_latency_drops_late_stamped_commands():
    s, built = load_settings({"max_latency_s": 0.2})
    lp = SharedControlLoop(s, built)
    assert lp.on_operator(NS(header=header(1.0), twist=twist(0.2, 0.0)), 1.5) is not None
    assert lp.on_operator(NS(header=header(1.4), twist=twist(0.2, 0.0)), 1.5) is None


def test_docs_list_every_parameter():
    """The robot page's parameter table (docs/robot.md, moved there from the README) names every parameter."""
    from pathlib import Path

    page = (Path(__file__).resolve().parents[1] / "docs" / "robot.md").read_text()
    for name in DEFAULTS:
        assert f"| `~{name}` |" in page, name


def test_goal_in_another_frame_is_flagged(loop):
    feed_all(loop, 1.0)
    loop.on_goal(NS(header=header(1.0, "odom"), pose=NS(position=v3(6.0, 0.0))), 1.0)
    assert loop.tick(1.01).status["warning"] == ""
    loop.on_goal(NS(header=header(1.0, "map"), pose=NS(position=v3(6.0, 0.0))), 1.0)
    assert "'map' differs from odometry frame 'odom'" in loop.tick(1.02).status["warning"]


def test_ros1_command_without_rospy_says_how_to_get_it(capsys):
    try:
        import rospy  # noqa: F401
    except ImportError:
        pass
    else:
        pytest.skip("rospy is importable here")
    from bsc_qp.cli import main

    assert main(["ros1"]) == 2
    assert "python3-rospy" in capsys.readouterr().err
