r"""The simulator's autonomous agent: a dynamic-window local planner (DWA).

The paper's agent is the ROS navigation stack with the dynamic window
approach (DWA; Fox, Burgard and Thrun, "The dynamic window approach to
collision avoidance", IEEE RAM 4(1), 1997) as its local planner. It has no
global map, plans "with respect to its surrounding obstacles only" and
navigates on the robot's (possibly drifting) odometry (paper, Sec. "Study 2").
:class:`DWAAgent` reproduces that on the scanner's local view, one plan per
control tick:

1. **Target** (:mod:`.route`): the goal, or with a route a carrot - the
   furthest waypoint ahead within ``lookahead_m`` in line of sight. When the
   straight line to it is blocked, the **local planner** (:mod:`.navfn`, the
   nav stack's planner on its rolling local costmap) gives a subgoal.
2. **Dynamic window** (:mod:`.window`): the (v, w) samples reachable in one
   control period within the speed and wheel-speed limits.
3. **Closed-form arcs** (:mod:`.rollout`) held for ``horizon_s``.
4. **Clearance** (:mod:`.clearance`): arcs that come within ``radius +
   margin_m`` of a scan point are rejected (exact up to round-off).
5. **Score** (:mod:`.planner`): the rest minimise a weighted sum of the heading
   error at the arc's end toward the target (plus the rotation that braking at
   the angular-acceleration limit would overshoot), the remaining distance to
   the target, a clearance cost, slowness, and a penalty for flipping the sign
   of ``w`` relative to the previous plan (anti-oscillation).

**Anti-stuck** (:mod:`.recovery`): when progress stalls, a decisive recovery
toward the freest direction, and the spot is remembered as a virtual obstacle.
Settings: :class:`DWAConfig` (:mod:`.config`).
"""

from .config import DWAConfig
from .planner import DWAAgent

__all__ = ["DWAConfig", "DWAAgent"]
