"""bsc_qp: blended human-robot shared control as a per-tick QP."""

from .exceptions import BscQPError, ConfigurationError, InvalidInput, SolverFailure, UnknownBackend
from .kinematics import DifferentialDrive, Omnidirectional, RobotModel
from .types import Pose2D, Twist

__all__ = [
    "BscQPError",
    "ConfigurationError",
    "InvalidInput",
    "SolverFailure",
    "UnknownBackend",
    "DifferentialDrive",
    "Omnidirectional",
    "RobotModel",
    "Pose2D",
    "Twist",
]
