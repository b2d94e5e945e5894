"""The target's LVLH (Hill) orbital frame and inertial <-> LVLH relative states.

Convention (equations.md §0): with the target's inertial position ``r`` and velocity ``v``,

    x_hat = r / |r|                 radial, outward
    z_hat = (r x v) / |r x v|       orbit normal (angular momentum)
    y_hat = z_hat x x_hat           along-track (completes the right-handed triad)

``C = [x_hat, y_hat, z_hat]`` (columns) maps LVLH components to inertial ones. The frame
rotates with angular velocity (LVLH components)

    omega = [ |r| (a . z_hat) / |h|,  0,  |h| / |r|^2 ]

where ``a`` is the target's inertial acceleration: for Keplerian (or any purely radial or
in-plane) acceleration only the ``z`` component ``theta' = |h| / r^2`` survives.
Relative velocities are *as seen in the rotating frame* (transport theorem):
``rho' = C^T (v_c - v_t) - omega x rho``.

Numeric functions take numpy arrays; :func:`inertial_to_lvlh_function` and
:func:`lvlh_to_inertial_function` build the same maps as CasADi Functions.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from dynamics.errors import StateError
from dynamics.validation import as_vector

__all__ = [
    "inertial_to_lvlh",
    "inertial_to_lvlh_function",
    "lvlh_angular_velocity",
    "lvlh_rotation",
    "lvlh_to_inertial",
    "lvlh_to_inertial_function",
]

Vec = NDArray[np.float64]


def _target(r: Any, v: Any) -> tuple[Vec, Vec, Vec, float, float]:
    r = as_vector(r, 3, "r (target position)")
    v = as_vector(v, 3, "v (target velocity)")
    rn = float(np.linalg.norm(r))
    h = np.cross(r, v)
    hn = float(np.linalg.norm(h))
    if rn == 0.0 or hn <= 1e-12 * rn * max(float(np.linalg.norm(v)), 1e-300):
        raise StateError(
            "the LVLH frame is undefined: the target's r and v are zero or parallel "
            "(r x v = 0); give a state with nonzero angular momentum"
        )
    return r, v, h, rn, hn


def lvlh_rotation(r: Any, v: Any) -> Vec:
    """LVLH -> inertial rotation matrix of a target at ``(r [m], v [m/s])`` (inertial).

    Columns are the LVLH axes (radial, along-track, normal) in inertial components, so
    ``w_inertial = C @ w_lvlh``.
    """
    r, _, h, rn, hn = _target(r, v)
    x_hat = r / rn
    z_hat = h / hn
    y_hat = np.cross(z_hat, x_hat)
    return np.column_stack((x_hat, y_hat, z_hat))


def lvlh_angular_velocity(r: Any, v: Any, a: Any = None) -> Vec:
    """Angular velocity [rad/s] of the LVLH frame w.r.t. inertial, in LVLH components.

    ``a`` is the target's inertial acceleration [m/s^2]; ``None`` means Keplerian
    (central) acceleration, for which ``omega = [0, 0, |h| / r^2]``. A non-central
    acceleration with an out-of-plane component tilts the orbit plane and adds
    ``omega_x = r (a . z_hat) / |h|`` (the ``y`` component is always 0).
    """
    r, _, h, rn, hn = _target(r, v)
    wz = hn / rn**2
    wx = 0.0
    if a is not None:
        a = as_vector(a, 3, "a (target acceleration)")
        wx = rn * float(a @ (h / hn)) / hn
    return np.array([wx, 0.0, wz])


def inertial_to_lvlh(
    r_t: Any, v_t: Any, r_c: Any, v_c: Any, a_t: Any = None
) -> tuple[Vec, Vec]:
    """Chaser state relative to the target, in the target's LVLH frame.

    Inputs are inertial positions [m] and velocities [m/s] of the target ``(r_t, v_t)`` and
    chaser ``(r_c, v_c)``; ``a_t`` is the target's inertial acceleration (``None`` =
    Keplerian, see :func:`lvlh_angular_velocity`). Returns ``(rho, rho_dot)``: relative
    position [m] and the relative velocity seen in the rotating frame [m/s],
    ``rho_dot = C^T (v_c - v_t) - omega x rho``.
    """
    C = lvlh_rotation(r_t, v_t)
    w = lvlh_angular_velocity(r_t, v_t, a_t)
    rho = C.T @ (as_vector(r_c, 3, "r_c") - np.asarray(r_t, dtype=float).reshape(3))
    rho_dot = C.T @ (as_vector(v_c, 3, "v_c") - np.asarray(v_t, dtype=float).reshape(3))
    return rho, rho_dot - np.cross(w, rho)


def lvlh_to_inertial(
    r_t: Any, v_t: Any, rho: Any, rho_dot: Any, a_t: Any = None
) -> tuple[Vec, Vec]:
    """Inverse of :func:`inertial_to_lvlh`: chaser inertial ``(r_c [m], v_c [m/s])``."""
    C = lvlh_rotation(r_t, v_t)
    w = lvlh_angular_velocity(r_t, v_t, a_t)
    rho = as_vector(rho, 3, "rho")
    rho_dot = as_vector(rho_dot, 3, "rho_dot")
    r_t = np.asarray(r_t, dtype=float).reshape(3)
    v_t = np.asarray(v_t, dtype=float).reshape(3)
    return r_t + C @ rho, v_t + C @ (rho_dot + np.cross(w, rho))


def _sym_frame(r: ca.SX, v: ca.SX) -> tuple[ca.SX, ca.SX]:
    h = ca.cross(r, v)
    rn = ca.norm_2(r)
    hn = ca.norm_2(h)
    x_hat = r / rn
    z_hat = h / hn
    C = ca.horzcat(x_hat, ca.cross(z_hat, x_hat), z_hat)
    w = ca.vertcat(0, 0, hn / rn**2)
    return C, w


def inertial_to_lvlh_function() -> ca.Function:
    """CasADi Function ``lvlh(r_t, v_t, r_c, v_c) -> (rho, rho_dot, C)`` (Keplerian frame).

    Same map as :func:`inertial_to_lvlh` with ``a_t = None``; ``C`` is the LVLH -> inertial
    rotation. Built from SX; call it with numbers, SX or MX.
    """
    r_t, v_t, r_c, v_c = (ca.SX.sym(n, 3) for n in ("r_t", "v_t", "r_c", "v_c"))
    C, w = _sym_frame(r_t, v_t)
    rho = C.T @ (r_c - r_t)
    rho_dot = C.T @ (v_c - v_t) - ca.cross(w, rho)
    return ca.Function(
        "inertial_to_lvlh",
        [r_t, v_t, r_c, v_c],
        [rho, rho_dot, C],
        ["r_t", "v_t", "r_c", "v_c"],
        ["rho", "rho_dot", "C"],
    )


def lvlh_to_inertial_function() -> ca.Function:
    """CasADi Function ``inertial(r_t, v_t, rho, rho_dot) -> (r_c, v_c)`` (Keplerian frame)."""
    r_t, v_t, rho, rho_dot = (ca.SX.sym(n, 3) for n in ("r_t", "v_t", "rho", "rho_dot"))
    C, w = _sym_frame(r_t, v_t)
    r_c = r_t + C @ rho
    v_c = v_t + C @ (rho_dot + ca.cross(w, rho))
    return ca.Function(
        "lvlh_to_inertial",
        [r_t, v_t, rho, rho_dot],
        [r_c, v_c],
        ["r_t", "v_t", "rho", "rho_dot"],
        ["r_c", "v_c"],
    )
