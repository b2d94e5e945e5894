"""The target's Keplerian orbit on a reference's time axis: where its LVLH frame is, how it
moves (unperturbed two-body motion, :func:`dynamics.orbits.kepler_propagate`)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from dynamics.errors import ModelParameterError
from dynamics.frames import lvlh_angular_velocity, lvlh_rotation
from dynamics.gravity import EARTH
from dynamics.hints import Arr
from dynamics.orbits import OrbitElements, elements_to_cartesian, kepler_propagate
from dynamics.validation import check_positive

__all__ = ["TargetOrbit"]


@dataclass(frozen=True)
class TargetOrbit:
    """Keplerian orbit of the target, enough to place its LVLH frame at any time.

    The elements hold at time ``t_elements_s`` on the reference's time axis (seconds after
    :attr:`ReferenceMetadata.epoch_utc`); other times follow by
    :func:`dynamics.orbits.kepler_propagate` (unperturbed two-body motion).
    """

    elements: OrbitElements
    """Target's classical elements at ``t = t_elements_s`` (Earth-centred inertial)."""
    t_elements_s: float = 0.0
    """Reference time [s] at which ``elements`` hold (the epoch offset)."""
    mu: float = EARTH.mu
    """Gravitational parameter of the central body [m^3/s^2]."""

    def __post_init__(self) -> None:
        if not isinstance(self.elements, OrbitElements):
            raise ModelParameterError(
                f"TargetOrbit.elements must be a dynamics.orbits.OrbitElements, got "
                f"{type(self.elements).__name__}"
            )
        t0 = float(self.t_elements_s)
        if not math.isfinite(t0):
            raise ModelParameterError(f"TargetOrbit.t_elements_s = {t0!r} s must be finite")
        object.__setattr__(self, "t_elements_s", t0)
        object.__setattr__(self, "mu", check_positive(self.mu, "TargetOrbit.mu", "m^3/s^2"))

    def kinematics(self, t: ArrayLike) -> tuple[Arr, Arr, Arr, Arr, Arr, Arr]:
        """Target and LVLH-frame kinematics at reference times ``t`` [s] (1-D, N values).

        Returns ``(r, v, a, C, w, w_dot)``: inertial position [m], velocity [m/s] and
        Keplerian acceleration ``-mu r / |r|^3`` [m/s^2] (each ``(N, 3)``); the LVLH ->
        inertial rotation ``C`` ``(N, 3, 3)`` (:func:`dynamics.frames.lvlh_rotation`); the
        frame's angular velocity ``w = [0, 0, |h| / r^2]`` [rad/s] and its derivative
        ``w_dot = [0, 0, -2 |h| (r . v) / r^4]`` [rad/s^2], LVLH components.
        """
        ts = np.atleast_1d(np.asarray(t, dtype=float))
        n = ts.size
        r = np.empty((n, 3))
        v = np.empty((n, 3))
        C = np.empty((n, 3, 3))
        w = np.empty((n, 3))
        for k, tk in enumerate(ts):
            el = kepler_propagate(self.elements, float(tk) - self.t_elements_s, self.mu)
            r[k], v[k] = elements_to_cartesian(el, self.mu)
            C[k] = lvlh_rotation(r[k], v[k])
            w[k] = lvlh_angular_velocity(r[k], v[k])
        rn = np.linalg.norm(r, axis=1)
        a = -self.mu * r / rn[:, None] ** 3
        hn = np.linalg.norm(np.cross(r, v), axis=1)
        w_dot = np.zeros((n, 3))
        w_dot[:, 2] = -2.0 * hn * np.einsum("ij,ij->i", r, v) / rn**4
        return r, v, a, C, w, w_dot
