"""bsc_qp: blended human-robot shared control of mobile robots as a per-tick QP.

The core (everything outside :mod:`bsc_qp.sim` and :mod:`bsc_qp.study`) needs
only numpy and a QP backend; it imports no simulator, plotting or GUI.

Typical use in a robot loop::

    robot = DifferentialDrive.turtlebot2()
    ctrl = BlendedQPController(robot, alpha=EnesBookAlpha(d0=15.0, delta0=3.0))
    result = ctrl.step(pose=..., operator=Twist(v, w), autonomy=Twist(v, w),
                       goal=(x, y), obstacles=points_in_robot_frame, dt=0.05)
    send(result.command)
"""

from typing import TYPE_CHECKING

from ._lazy import lazy_exports

if TYPE_CHECKING:  # the public names; each is imported on first use (bsc_qp._lazy)
    from .arbitration import AlphaContext, AlphaLaw, ConstantAlpha, EnesBookAlpha, ObstacleDistanceAlpha
    from .authority import AdaptiveAlpha
    from .backends import available_backends
    from .baselines import CollisionMonitorBlend, MonitorConfig, OperatorCBFFilter
    from .blend_qp import BlendedQPController, QPProblem
    from .constraints import Constraint, FillReport, LinearConstraint
    from .context import TickContext
    from .controller import EMPTY_OBSTACLES, ControlResult, SharedController
    from .deflection import ObstacleDeflection
    from .drift_estimator import DriftEstimatorConfig, HeadingDriftEstimator
    from .exceptions import BscQPError, ConfigurationError, InvalidInput, SolverFailure, TickFailure, UnknownBackend
    from .inputs import SAFE_DT_S, TickInputs, check_inputs
    from .kinematics import DifferentialDrive, Omnidirectional, RobotModel, integrate_arc
    from .linear_blend import LinearBlendController
    from .tasks import (
        AccelerationLimits,
        BlendedPrimaryTask,
        HeadingTask,
        NonholonomicConstraint,
        ObstacleBarrier,
        OperatorFidelityTask,
        SmoothnessTask,
        Task,
        VelocityLimits,
    )
    from .types import Pose2D, Twist, wrap_angle


__version__ = "0.1.0"

__all__ = [
    "AdaptiveAlpha",
    "CollisionMonitorBlend",
    "MonitorConfig",
    "OperatorCBFFilter",
    "DriftEstimatorConfig",
    "HeadingDriftEstimator",
    "ObstacleDeflection",
    "AlphaContext",
    "AlphaLaw",
    "ConstantAlpha",
    "EnesBookAlpha",
    "ObstacleDistanceAlpha",
    "available_backends",
    "BlendedQPController",
    "QPProblem",
    "Constraint",
    "FillReport",
    "LinearConstraint",
    "SAFE_DT_S",
    "TickInputs",
    "check_inputs",
    "TickFailure",
    "EMPTY_OBSTACLES",
    "ControlResult",
    "SharedController",
    "BscQPError",
    "ConfigurationError",
    "InvalidInput",
    "SolverFailure",
    "UnknownBackend",
    "DifferentialDrive",
    "Omnidirectional",
    "RobotModel",
    "integrate_arc",
    "LinearBlendController",
    "AccelerationLimits",
    "BlendedPrimaryTask",
    "HeadingTask",
    "NonholonomicConstraint",
    "ObstacleBarrier",
    "OperatorFidelityTask",
    "SmoothnessTask",
    "Task",
    "TickContext",
    "VelocityLimits",
    "Pose2D",
    "Twist",
    "wrap_angle",
]

__getattr__, __dir__ = lazy_exports(__name__, __file__, globals())
