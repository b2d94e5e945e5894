"""Convergence rates and disturbance bounds of the geometric SE(3) tracker's error dynamics.

With exact cancellation (``guidance.control.se3_tracker``) the closed-loop errors obey

    x'' + k_v x' + k_x x = Q phi_d / m                    (translation, exact, linear)
    Q' = Q omega^,  omega' = -k_R e_R - k_omega omega + J^-1 tau_d       (attitude)

with ``e_R = 1/2 vee(Q - Q^T)`` and ``Psi = 1/2 tr(I - Q) = 1 - cos(theta)``. This module
gives the rates and bounds of these two systems:

- :func:`second_order_rate`: ``lambda = min(-Re s)`` over the roots of ``s^2 + d s + k``;
  exact for the translation (a linear time-invariant system, valid globally) and the local
  rate of the attitude loop (its linearisation at ``Q = I`` is ``theta'' + k_omega theta' +
  k_R theta = 0``). For distinct roots ``|z(t)| <= M e^{-lambda t} |z(0)|`` holds with the
  eigenvector condition number ``M``; at critical damping (double root) it holds for every
  ``lambda' < lambda`` only (Jordan block).
- :func:`attitude_certificate`: a Lyapunov certificate of the nonlinear attitude loop in
  the sublevel region ``Psi < psi_max < 2`` (Lee, Leok & McClamroch, "Geometric tracking
  control of a quadrotor UAV on SE(3)", CDC 2010, Prop. 1, here with inertia-scaled gains):
  ``V = 1/2 |omega|^2 + k_R Psi + c e_R . omega``.
- :func:`impulse_l1_norms`: ``||h||_1`` and ``||h'||_1`` of ``1 / (s^2 + d s + k)``, which
  give the ultimate bounds of the translational errors under a bounded disturbance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize_scalar

from dynamics.errors import ModelParameterError
from dynamics.validation import check_positive

__all__ = [
    "AttitudeCertificate",
    "attitude_certificate",
    "impulse_l1_norms",
    "second_order_poles",
    "second_order_rate",
]


def second_order_poles(k: float, d: float) -> tuple[complex, complex]:
    """Roots of ``s^2 + d s + k = 0`` (``k`` stiffness [1/s^2], ``d`` damping [1/s], > 0)."""
    k = check_positive(k, "stiffness k", "1/s^2")
    d = check_positive(d, "damping d", "1/s")
    disc = complex(d * d - 4.0 * k)
    r = disc**0.5
    return (-d + r) / 2.0, (-d - r) / 2.0


def second_order_rate(k: float, d: float) -> float:
    """Exponential rate ``lambda = min(-Re s)`` [1/s] of ``z'' + d z' + k z = 0``.

    ``(d - sqrt(d^2 - 4k)) / 2`` when overdamped, ``d / 2`` otherwise.
    """
    p1, p2 = second_order_poles(k, d)
    return float(min(-p1.real, -p2.real))


def impulse_l1_norms(k: float, d: float) -> tuple[float, float]:
    """``(||h||_1, ||h'||_1)`` [s^2, s] of the impulse response ``h`` of ``1/(s^2 + d s + k)``.

    For ``z'' + d z' + k z = w(t)`` with ``|w(t)| <= w_max`` (any direction: the gains are
    isotropic), ``limsup |z| <= ||h||_1 w_max`` and ``limsup |z'| <= ||h'||_1 w_max``
    (Young's inequality). ``||h||_1 = 1/k`` when ``d^2 >= 4k`` (``h >= 0``) and
    ``coth(a pi / (2 b)) / k`` when underdamped (``s = -a +- i b``); ``||h'||_1`` by
    quadrature of the closed-form ``h'``.
    """
    p1, p2 = second_order_poles(k, d)
    lam = min(-p1.real, -p2.real)
    t = np.linspace(0.0, 40.0 / lam, 400_001)
    if abs(p1 - p2) < 1e-9 * abs(p1):  # double root: h = t e^{pt}
        hd = (1.0 + p1.real * t) * np.exp(p1.real * t)
    else:  # h = (e^{p1 t} - e^{p2 t}) / (p1 - p2)
        hd = ((p1 * np.exp(p1 * t) - p2 * np.exp(p2 * t)) / (p1 - p2)).real
    l1_hd = float(np.trapezoid(np.abs(hd), t))
    if d * d >= 4.0 * k:
        l1_h = 1.0 / k
    else:
        a, b = -p1.real, abs(p1.imag)
        l1_h = 1.0 / (k * math.tanh(a * math.pi / (2.0 * b)))
    return l1_h, l1_hd


@dataclass(frozen=True)
class AttitudeCertificate:
    """Lyapunov certificate of the attitude error loop (module docstring).

    With ``z = (|e_R|, |omega|)`` and ``V = 1/2 |omega|^2 + k_R Psi + c e_R . omega``:

        z^T M1 z <= V <= z^T M2 z,   V' <= -z^T W z            while Psi <= psi_max
        M1 = 1/2 [[k_R, -c], [-c, 1]],  M2 = [[k_R/(2 - psi_max), c/2], [c/2, 1/2]]
        W  = [[c k_R, -c k_omega/2], [-c k_omega/2, k_omega - c]]

    using ``|e_R|^2 / 2 <= Psi <= |e_R|^2 / (2 - psi_max)`` (``|e_R|^2 = Psi (2 - Psi)``),
    ``Psi' = e_R . omega``, ``e_R' = E omega`` with ``|E| <= 1``. Hence, from any initial
    condition with ``Psi(0) < psi_max`` and ``V(0) < level_max`` (which keeps ``Psi < psi_max``
    for all ``t``), ``|z(t)| <= overshoot e^{-rate t} |z(0)|``.

    Attributes:
        k_R: attitude stiffness [1/s^2]. k_omega: rate damping [1/s].
        psi_max: bound of the region, ``0 < psi_max < 2`` (``psi_max = 1``: errors < 90 deg).
        c: cross-term weight of ``V`` (chosen to maximise ``rate``).
        rate: certified exponential rate [1/s] of ``|z|`` (half that of ``V``).
        overshoot: ``M = sqrt(lambda_max(M2) / lambda_min(M1))``.
        level_max: ``V`` level below which the region is invariant,
            ``k_R psi_max - c^2 psi_max (2 - psi_max) / 2``.
        w_gain: ``sqrt(1 + c^2) / lambda_min(W)`` [s]: a disturbance ``|J^-1 tau_d| <= w``
            makes ``V`` decrease wherever ``|z| > w_gain w`` (see :meth:`ultimate_bound`).
        m2_max: ``lambda_max(M2)``.

    ``V >= level_max`` wherever ``Psi >= psi_max`` (``k_R Psi - c^2 Psi (2 - Psi) / 2`` is
    increasing in ``Psi`` for ``c^2 < k_R``), so ``{V < level_max}`` lies inside the region.
    """

    k_R: float
    k_omega: float
    psi_max: float
    c: float
    rate: float
    overshoot: float
    level_max: float
    w_gain: float
    m2_max: float

    def lyapunov(self, Q: Any, omega: Any) -> float:
        """``V(Q, omega)`` (``Q`` attitude error 3x3, ``omega`` rate error [rad/s])."""
        Qm = np.asarray(Q, dtype=float)
        w = np.asarray(omega, dtype=float).reshape(3)
        e_R = _e_R(Qm)
        psi = 0.5 * (3.0 - float(np.trace(Qm)))
        return float(0.5 * w @ w + self.k_R * psi + self.c * e_R @ w)

    def contains(self, Q: Any, omega: Any) -> bool:
        """True when ``(Q, omega)`` lies in the certified region (``Psi < psi_max``,
        ``V < level_max``)."""
        psi = 0.5 * (3.0 - float(np.trace(np.asarray(Q, dtype=float))))
        return psi < self.psi_max and self.lyapunov(Q, omega) < self.level_max

    def ultimate_bound(self, w_max: float) -> float:
        """Ultimate bound of ``|z| = |(e_R, omega)|`` under ``|J^-1 tau_d(t)| <= w_max``
        [rad/s^2]: ``overshoot * w_gain * w_max``.

        ``V' <= -lambda_min(W) |z|^2 + sqrt(1 + c^2) |z| w_max`` (the disturbance enters as
        ``(omega + c e_R) . w``), so ``V`` decreases outside ``|z| <= w_gain w_max`` and the
        sublevel set ``V <= lambda_max(M2) (w_gain w_max)^2`` is ultimately reached. Valid
        when that level is below ``level_max`` (else ``ModelParameterError``).
        """
        r = self.w_gain * check_positive(w_max, "w_max", "rad/s^2")
        if self.m2_max * r * r >= self.level_max:
            raise ModelParameterError(
                f"w_max = {w_max:g} rad/s^2 is too large for the certificate (psi_max = "
                f"{self.psi_max:g}): the ultimate set leaves the region Psi < psi_max; "
                "raise k_R or reduce the disturbance"
            )
        return self.overshoot * r


def _e_R(Q: NDArray[np.float64]) -> NDArray[np.float64]:
    S = 0.5 * (Q - Q.T)
    return np.array([S[2, 1], S[0, 2], S[1, 0]])


def _certificate_for(k_R: float, k_w: float, psi_max: float, c: float) -> tuple[float, ...]:
    M1 = 0.5 * np.array([[k_R, -c], [-c, 1.0]])
    M2 = np.array([[k_R / (2.0 - psi_max), 0.5 * c], [0.5 * c, 0.5]])
    W = np.array([[c * k_R, -0.5 * c * k_w], [-0.5 * c * k_w, k_w - c]])
    m1 = float(np.linalg.eigvalsh(M1)[0])
    m2 = float(np.linalg.eigvalsh(M2)[-1])
    w = float(np.linalg.eigvalsh(W)[0])
    return 0.5 * w / m2, math.sqrt(m2 / m1), w, m2


def attitude_certificate(k_R: float, k_omega: float, psi_max: float = 1.0) -> AttitudeCertificate:
    """Best certificate (:class:`AttitudeCertificate`) over the cross-term weight ``c``.

    ``c`` must satisfy ``c^2 < k_R`` (``M1 > 0``) and ``c < 4 k_R k_omega / (k_omega^2 +
    4 k_R)`` (``W > 0``); the certified rate ``lambda_min(W) / (2 lambda_max(M2))`` is
    maximised over that interval by a bounded scalar search.
    """
    k_R = check_positive(k_R, "k_R", "1/s^2")
    k_w = check_positive(k_omega, "k_omega", "1/s")
    psi = float(psi_max)
    if not (0.0 < psi < 2.0):
        raise ModelParameterError(
            f"psi_max = {psi_max!r} is invalid: the certificate needs 0 < psi_max < 2 "
            "(Psi = 1 - cos(theta); psi_max = 1 is 90 deg, 2 would include 180 deg)"
        )
    c_max = min(math.sqrt(k_R), 4.0 * k_R * k_w / (k_w * k_w + 4.0 * k_R)) * (1.0 - 1e-9)
    res = minimize_scalar(
        lambda c: -_certificate_for(k_R, k_w, psi, c)[0],
        bounds=(1e-12 * c_max, c_max),
        method="bounded",
        options={"xatol": 1e-10 * c_max},
    )
    c = float(res.x)
    rate, overshoot, w_min, m2 = _certificate_for(k_R, k_w, psi, c)
    level = k_R * psi - 0.5 * c * c * psi * (2.0 - psi)
    return AttitudeCertificate(
        k_R=k_R,
        k_omega=k_w,
        psi_max=psi,
        c=c,
        rate=rate,
        overshoot=overshoot,
        level_max=level,
        w_gain=math.sqrt(1.0 + c * c) / w_min,
        m2_max=m2,
    )
