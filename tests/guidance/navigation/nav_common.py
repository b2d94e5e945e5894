"""Shared pieces of the navigation tests: the shipped scenario's sizes, a tumbling state."""

from __future__ import annotations

import numpy as np

from dynamics.rigid_body import RigidBodyParams
from guidance.navigation.models import X

#: Mean motion of a 400 km circular orbit [rad/s].
N_400KM = float(np.sqrt(3.986004418e14 / (6378137.0 + 400e3) ** 3))
CHASER = RigidBodyParams(200.0, np.diag([30.0, 35.0, 25.0]))
TARGET = RigidBodyParams(800.0, np.diag([600.0, 800.0, 500.0]))


def tumbling_state() -> np.ndarray:
    """A nominal state: chaser 61 m out, target tumbling at 2.3 deg/s off its principal axes,
    chaser slightly rotated, a gyro bias of 1e-4 rad/s."""
    x = np.zeros(20)
    x[X["rho"]] = [10.0, -60.0, 5.0]
    x[X["v"]] = [0.01, 0.05, -0.002]
    q_t = np.array([0.98006658, 0.11920160, 0.0, 0.15893546])
    x[X["q_t"]] = q_t / np.linalg.norm(q_t)
    axis = np.array([0.5, 2.0, 1.0])
    x[X["Om_t"]] = np.radians(2.3) * axis / np.linalg.norm(axis)
    q_c = np.array([0.99, 0.05, -0.1, 0.02])
    x[X["q_c"]] = q_c / np.linalg.norm(q_c)
    x[X["b_g"]] = [1e-4, -1e-4, 5e-5]
    return x
