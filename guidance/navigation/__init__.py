"""Relative navigation: sensors on the truth, a multiplicative EKF, the estimate fed to the
controller.

* :mod:`~guidance.navigation.config`: validated sensor and estimator settings
  (``[navigation]`` of a scenario);
* :mod:`~guidance.navigation.models`: the filter's process and measurement models as
  CasADi SX Functions with their Jacobians by automatic differentiation;
* :mod:`~guidance.navigation.sensors`: relative pose (or range and bearing), gyro, star
  tracker;
* :mod:`~guidance.navigation.ekf`: the multiplicative (error-state) EKF with chi-square
  gating;
* :mod:`~guidance.navigation.estimator`: all of it in the closed loop (latency, dropouts,
  the log against the truth: NEES, NIS).
"""

from guidance.navigation.config import (
    EstimatorSettings,
    GyroModel,
    NavigationConfig,
    NavigationMode,
    PoseKind,
    PoseSensorModel,
    StarTrackerModel,
)
from guidance.navigation.ekf import MultiplicativeEkf, UpdateOutcome, chi2_gate
from guidance.navigation.estimator import COLUMNS, ERROR_NAMES, NavigationEstimator
from guidance.navigation.models import NavigationModel, boxminus, boxplus
from guidance.navigation.sensors import NavigationSensors

__all__ = [
    "COLUMNS",
    "ERROR_NAMES",
    "EstimatorSettings",
    "GyroModel",
    "MultiplicativeEkf",
    "NavigationConfig",
    "NavigationEstimator",
    "NavigationMode",
    "NavigationModel",
    "NavigationSensors",
    "PoseKind",
    "PoseSensorModel",
    "StarTrackerModel",
    "UpdateOutcome",
    "boxminus",
    "boxplus",
    "chi2_gate",
]
