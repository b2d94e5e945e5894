"""Shared pieces of the navigation tests: the shipped scenario's sizes, a tumbling state."""

from __future__ import annotations

import numpy as np

from dynamics.rigid_body import RigidBodyParams
from guidance.navigation.consistency import nominal_state

#: Mean motion of a 400 km circular orbit [rad/s].
N_400KM = float(np.sqrt(3.986004418e14 / (6378137.0 + 400e3) ** 3))
CHASER = RigidBodyParams(200.0, np.diag([30.0, 35.0, 25.0]))
TARGET = RigidBodyParams(800.0, np.diag([600.0, 800.0, 500.0]))
#: The MHE tests' window (intervals) and attitude noise [rad] (the shipped 0.3 deg).
MHE_WINDOW = 40
MHE_SIGMA = 0.005


#: A nominal state: chaser 61 m out, target tumbling at 2.3 deg/s off its principal axes.
tumbling_state = nominal_state
