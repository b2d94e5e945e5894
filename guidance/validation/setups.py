"""Shared physical setups of the validation cases (SI units)."""

from __future__ import annotations

import math

import numpy as np

from dynamics.gravity import EARTH
from dynamics.orbits import OrbitElements

__all__ = ["GG_INERTIA", "LEO", "TUMBLE_INERTIA", "fmt_mat", "fmt_vec"]

#: Asymmetric inertia with products of inertia [kg m^2] of the torque-free cases.
TUMBLE_INERTIA = np.array([[10.0, 0.5, -0.2], [0.5, 15.0, 0.3], [-0.2, 0.3, 20.0]])
#: Inertia of the gravity-gradient cases [kg m^2] (large differences: strong GG torque).
GG_INERTIA = np.array([[100.0, 5.0, 0.0], [5.0, 150.0, -2.0], [0.0, -2.0, 60.0]])
#: Orbit of the LEO cases: 500 km altitude, e = 0.01, ISS-like inclination [rad].
LEO = OrbitElements(
    a=EARTH.radius + 500e3, e=0.01, i=math.radians(51.6), raan=0.3, argp=0.5, nu=0.1
)


def fmt_vec(v: object, fmt: str = "{:.6g}") -> str:
    """``(a, b, c)`` with each entry formatted by ``fmt`` (for setup lines)."""
    return (
        "(" + ", ".join(fmt.format(float(a)) for a in np.asarray(v, dtype=float).reshape(-1)) + ")"
    )


def fmt_mat(M: object) -> str:
    """``[a b c; d e f; ...]`` of a matrix (for setup lines)."""
    rows = np.asarray(M, dtype=float)
    return "[" + "; ".join(" ".join(f"{float(a):g}" for a in row) for row in rows) + "]"
