r"""Fair baselines: what a user would otherwise put on a robot instead of bsc_qp's QP arbitration.

Each has the same ``step`` call and returns the same
:class:`~bsc_qp.controller.ControlResult` as the core controllers:

* :class:`CollisionMonitorBlend` (``linear-stop`` in the simulator): the paper's
  linear blend behind a collision-monitor safety layer as ROS users run it
  (Nav2's ``collision_monitor``: the footprint projected along the command
  over a time horizon, slow-down and stop zones on the scan).
* :class:`OperatorCBFFilter` (``operator-cbf``): minimal intervention, the
  operator's command alone through the same control-barrier rows and limits as
  the QP (what CBF teleoperation safety filters do); the agent is ignored.

**What the default QP is, in these terms.** With a full-rank primary task
(weights :math:`W = \mathrm{diag}(w_x, w_y, w_\theta) \succ 0`, the default)
the secondary stage is skipped and the QP of one tick is

.. math::
    \min_{\xi, s}\ \tfrac12 (\xi - \xi_{ref})^T W (\xi - \xi_{ref}) + \rho(s)
    \quad \text{s.t.}\quad A(\theta)\xi = 0,\ G\xi - g s \le h,

with :math:`\xi_{ref} = (1-\alpha) J u_{op} + \alpha J u_{ag} = J u_{lin}`,
:math:`u_{lin} = (1-\alpha) u_{op} + \alpha u_{ag}` the linear blend (J is
linear in u at fixed heading). On the nonholonomic manifold
:math:`\xi = J(\theta) u`, so the cost is
:math:`\tfrac12 (u - u_{lin})^T J^T W J (u - u_{lin})` with
:math:`J^T W J = \mathrm{diag}(w_x \cos^2\theta + w_y \sin^2\theta,\ w_\theta)`
(= :math:`\mathrm{diag}(w_{xy}, w_\theta)` for the default :math:`w_x = w_y`).
That is exactly a CBF safety filter of the linear blend in the actuator metric
:math:`\mathrm{diag}(w_{xy}, w_\theta)`: the default ``qp`` *is* "linear blend +
CBF filter". :class:`OperatorCBFFilter` is the same filter applied to
:math:`u_{op}` alone, so comparing the three separates what the arbitration
(the blend) adds from what the barrier adds.
"""

from .collision_monitor import CollisionMonitorBlend, MonitorConfig
from .operator_cbf import OperatorCBFFilter

__all__ = ["CollisionMonitorBlend", "MonitorConfig", "OperatorCBFFilter"]
