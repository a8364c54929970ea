"""Estimation of odometry heading drift from the robot's own scans, and the pose filter that uses it.

* :mod:`~bsc_qp.estimation.scan_matcher` - :class:`ScanMatcher`, a small point-to-line ICP;
* :mod:`~bsc_qp.estimation.heading_drift` - :class:`HeadingDriftEstimator`, a Kalman filter on the
  heading error and the gyro bias, fed by scan matches;
* :mod:`~bsc_qp.estimation.odometry` - the odometry models (:data:`ODOMETRY_MODELS`) and undoing each;
* :mod:`~bsc_qp.estimation.compensation` - :class:`PoseFilter` (the tick loop's pose filter shape) and
  :class:`DriftCompensation`, the recipe aid ``+estimator``.
"""

from typing import TYPE_CHECKING

from .._lazy import lazy_exports

if TYPE_CHECKING:  # the public names; each is imported on first use (bsc_qp._lazy), so the simulator's drift
    # models (bsc_qp.sim.disturbances: odometry's names only) do not import the matcher and the filter
    from .compensation import DriftCompensation, PoseFilter
    from .heading_drift import DriftEstimatorConfig, DriftUpdate, HeadingDriftEstimator
    from .odometry import ODOMETRY_MODELS, correct_pose
    from .scan_matcher import MatcherConfig, PreparedScan, ScanMatch, ScanMatcher, clean_points

__all__ = [
    "DriftCompensation",
    "DriftEstimatorConfig",
    "DriftUpdate",
    "HeadingDriftEstimator",
    "MatcherConfig",
    "ODOMETRY_MODELS",
    "PoseFilter",
    "PreparedScan",
    "ScanMatch",
    "ScanMatcher",
    "clean_points",
    "correct_pose",
]

__getattr__, __dir__ = lazy_exports(__name__, __file__, globals())
