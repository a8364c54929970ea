r"""Simulated human operators: the stand-ins for the paper's volunteers.

The paper's studies had 12 (doorway, TurtleBot) and 14 (construction and lab,
Jackal) volunteers aged 18-24 driving by joystick/GUI (paper, Sec.
"Experiments"). :class:`SimulatedOperator` is a simple, human-like driver:

* **Route following by pure pursuit.** It follows map-frame waypoints
  (e.g. through a doorway) by steering toward a carrot ``lookahead_m`` ahead
  along the route: curvature :math:`\kappa = 2 y_c / \ell^2` for a carrot at
  :math:`(x_c, y_c)` in the robot frame, :math:`\ell = |(x_c, y_c)|`, so
  :math:`w = g\,v\,\kappa` with the over/under-steer gain :math:`g`. A carrot
  far off to the side or behind makes it turn on the spot first.
* **What it sees.** Its percept is the pose and the scan points as they were
  ``visual_delay_s`` ago (the runner supplies them).
* **Reaction time.** The command at time ``t`` is the intent it formed from
  the percept at ``t - reaction_time_s`` (an internal buffer keyed by ``t``);
  before it has reacted to anything it sends zero.
* **Obstacles.** Points ahead closer than ``slowdown_distance_m`` (clearance
  beyond the footprint) scale its speed down linearly, to zero at
  ``stop_distance_m``, and make it steer away from the side whose nearest
  point is more urgent (closer and more in front; walls alongside do not
  push, so a corridor centres the robot). When blocked it turns on the spot,
  toward the route if that lies to a side, else toward the freer side; closer
  than half the stop distance it backs off slowly.
* **Imperfect hands.** Yaw-rate noise (an Ornstein-Uhlenbeck process with
  standard deviation ``steering_noise_rad_per_s`` and correlation time
  ``noise_correlation_s``, drawn from the given generator), a joystick dead
  zone, saturation at a fraction of the robot's limits and optional
  quantisation into discrete steps (keyboard-like teleoperation).
* **Arriving.** It slows down over the last ``arrival_slowdown_m`` and stops
  within ``goal_tolerance_m`` of the final waypoint.
* **Adapting to latency.** Given the round-trip latency it perceives,
  :math:`L` = ``perceived_latency_s`` (input latency plus visual delay, a
  constructor argument; 0 = no adaptation, the behaviour above exactly), it
  drives the way teleoperators learn to under delay:

  - *internal forward model* (a Smith predictor of its own commands): it
    remembers what it sent and integrates those commands (``robot.integrate``,
    exact arcs) forward from the pose it sees over :math:`cL`,
    :math:`c` = ``latency_compensation`` in [0, 1]. With fixed delays and
    :math:`c = 1` that is the pose at which a command sent now takes effect
    (the commands sent during the last :math:`L` seconds are exactly those the
    robot executes between the seen instant and then). It steers from the
    predicted pose, with the scan points moved into the predicted robot frame;
  - *caution*: speed :math:`v / (1 + k_v L)` and steering gain / turn rate
    :math:`g / (1 + k_w L)`, ``caution_speed_per_s`` :math:`k_v`,
    ``caution_steer_per_s`` :math:`k_w` [1/s];
  - *model-mismatch check*: it compares what it sees with what it predicted
    for that view; when they disagree (the robot is blocked, or the agent
    overrules it) it trusts the model less and steers more from the view
    (``model_trust_tolerance_m``);
  - *move and wait*: while turning on the spot it stops and waits for the view
    to catch up once the rotation it has sent but not yet seen (the last
    :math:`L` seconds of its commands) exceeds ``wait_fraction`` of the heading
    error it sees (0 disables).

  Users in the paper completed every run under 0.5-2 s of delay, more slowly
  (time differed significantly for every delay, distance only at 2 s; paper,
  Study 1 results).

:func:`sample_operators` draws a seeded population with plausible spreads.
"""
from .driver import SimulatedOperator
from .params import OperatorParams, sample_operators

__all__ = ["OperatorParams", "sample_operators", "SimulatedOperator"]
