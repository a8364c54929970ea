r"""The simulator's autonomous agent: a dynamic-window local planner (DWA).

The paper's agent is the ROS navigation stack with the dynamic window
approach (DWA; Fox, Burgard and Thrun, "The dynamic window approach to
collision avoidance", IEEE RAM 4(1), 1997) as its local planner. It has no
global map, plans "with respect to its surrounding obstacles only" and
navigates on the robot's (possibly drifting) odometry (paper, Sec. "Study 2").
:class:`DWAAgent` reproduces that on the scanner's local view:

1. **Dynamic window.** Velocities reachable within one control period ``dt``
   from the current command, :math:`[v_0 \pm \dot v_{max} dt] \times [w_0 \pm
   \dot w_{max} dt]`, intersected with the speed limits, sampled on a
   ``samples_v x samples_w`` grid (``w = 0`` included when inside); samples
   violating the wheel-speed rows are dropped.
2. **Closed-form arcs.** Each sample is held for ``horizon_s``; robot-frame
   positions :math:`x = v \sin(wt)/w,\; y = 2 v \sin^2(wt/2)/w` (no
   cancellation at small ``w``) for all samples and steps at once.
3. **Clearance.** Only scan points inside the arcs' bounding box grown by
   the clearance band matter. When few remain, the exact vectorised minimum
   distance (steps x points) is taken; otherwise they are rasterised into a
   grid over that box and ``scipy.ndimage.distance_transform_edt`` gives a
   distance field. A grid lookup is within ``sqrt(2) * resolution_m`` of the
   truth, so steps it cannot decide are re-checked exactly: the collision test
   is exact up to round-off either way (``clearance_method`` forces one path;
   ``benchmarks/bench_dwa.py`` measures them).
4. **Score.** Arcs that come within ``radius + margin_m`` of a point are
   rejected; the rest minimise a weighted sum of the heading error at the
   arc's end toward the target (plus the rotation that braking at the
   angular-acceleration limit would overshoot), the remaining distance to the
   target, a clearance cost, slowness, and a penalty for flipping the sign of
   ``w`` relative to the previous plan (anti-oscillation).

**Target.** The goal, or with a ``route`` (global-plan waypoints ending at the
goal) a carrot: the furthest waypoint ahead within ``lookahead_m`` that is in
line of sight; reached or passed waypoints are left behind for good. When the
straight line to the target is blocked, a small **local planner** (the nav
stack's planner on its rolling local costmap) runs Dijkstra
(``scipy.sparse.csgraph``) over a ``planner_window_m`` square grid around the
robot, scan points inflated by the footprint: to the target's cell if it is
inside and reachable, else to the window-edge cell minimising path length
plus straight-line rest (unknown space counts as free). The subgoal is the
furthest visible path point within ``lookahead_m``; it is kept in the
odometry frame and re-planned every ``replan_period_s`` or as soon as it is
reached or hidden.

**Anti-stuck.** When progress along the route stalls for ``stuck_time_s``,
or the agent's own commanded speed has stayed below ``idle_speed_fraction *
max_linear`` that long away from the goal, the agent runs a recovery of at
most ``recovery_time_s``: it heads for an escape point in the freest direction
of its scan. The recovery is decisive rather than a re-weighted DWA step: it
turns in place at ``recovery_turn_fraction * max_angular`` until the escape
point is within ``recovery_heading_tol_rad``, then drives at
``recovery_speed_fraction * max_linear`` (only turning while that arc is
blocked, backing up slowly when already inside the margin), ramped from its
**own** previous command rather than from the executed one. Under blended
control the executed command is the blend with the operator's; a window
centred on it let an operator pulling the other way (e.g. a delayed operator
flipping his yaw rate by the doorway's bucket) pin the agent's proposals near
zero, so both cancelled out for a minute or more. The spot where it
got stuck is remembered (odometry frame, until :meth:`DWAAgent.reset`) as a
virtual obstacle of radius ``stuck_spot_radius_m`` for the line-of-sight
tests and the local planner, so it does not drive back into the same dead end.
"""
from .config import DWAConfig
from .planner import DWAAgent

__all__ = ["DWAConfig", "DWAAgent"]
