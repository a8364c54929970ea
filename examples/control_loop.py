"""A complete control loop with nothing but the core: numpy and a QP backend.

A TurtleBot 2 drives toward a goal 4 m ahead with a post in the way. The
"operator" pushes straight at the goal (through the post) with a slight yaw
bias; the "agent" is a proportional go-to-goal law. The QP blends them with
the paper's alpha law and keeps the footprint off the post, while the agent
(which knows a way around the post) steers the robot past it. The loop
prints what the controller did every half second.

    python examples/control_loop.py [--ticks 200]
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from bsc_qp import BlendedQPController, DifferentialDrive, EnesBookAlpha, Pose2D, Twist, wrap_angle

POST_CENTRE, POST_RADIUS = np.array([2.0, 0.05]), 0.15


def post_points_in_robot(pose: Pose2D, n: int = 24) -> np.ndarray:
    """Points on the post's rim as a laser would see them, in the robot frame [m]."""
    a = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    rim = POST_CENTRE + POST_RADIUS * np.column_stack((np.cos(a), np.sin(a)))
    return pose.to_local(rim)


def agent_command(pose: Pose2D, route: list[tuple[float, float]]) -> Twist:
    """Go-to-waypoint: head for the first waypoint not yet passed, slow down when facing away."""
    target = next((p for p in route if p[0] > pose.x + 0.3), route[-1])
    err = wrap_angle(math.atan2(target[1] - pose.y, target[0] - pose.x) - pose.theta)
    return Twist(v=0.5 * max(0.0, math.cos(err)), w=1.5 * err)


def main(ticks: int = 200) -> int:
    robot = DifferentialDrive.turtlebot2()
    ctrl = BlendedQPController(robot, alpha=EnesBookAlpha(d0=15.0, delta0=3.0))
    goal, dt = (4.0, 0.0), 0.05  # 20 Hz, as the paper's ROS navigation stack
    route = [(1.2, 0.35), (2.0, 0.6), (2.8, 0.35), goal]  # the agent's way around the post
    pose = Pose2D(0.0, 0.0, 0.0)
    min_gap = math.inf
    print(f"{'t [s]':>6} {'x':>6} {'y':>6} {'alpha':>6} {'v':>6} {'w':>6}  active constraints")
    for k in range(ticks):
        operator = Twist(v=0.6, w=0.05)  # pushes straight on, slight drift to the left
        res = ctrl.step(
            pose=pose,
            operator=operator,
            autonomy=agent_command(pose, route),
            goal=goal,
            obstacles=post_points_in_robot(pose),
            dt=dt,
        )
        if k % 10 == 0:
            active = ", ".join(res.active) or "-"
            print(
                f"{k * dt:6.2f} {pose.x:6.2f} {pose.y:6.2f} {res.alpha:6.2f} "
                f"{res.command.v:6.2f} {res.command.w:6.2f}  {active}"
            )
        pose = robot.integrate(pose, res.command, dt)
        gap = float(np.hypot(*(np.array([pose.x, pose.y]) - POST_CENTRE))) - POST_RADIUS - robot.radius
        min_gap = min(min_gap, gap)
        if math.hypot(goal[0] - pose.x, goal[1] - pose.y) < 0.2:
            print(f"goal reached after {(k + 1) * dt:.2f} s; closest approach to the post {min_gap:.3f} m")
            return 0
    print(f"goal not reached in {ticks * dt:.1f} s; closest approach to the post {min_gap:.3f} m")
    return 0 if min_gap > 0 else 1


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=400)
    raise SystemExit(main(ap.parse_args().ticks))
