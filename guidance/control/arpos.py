"""Control laws of the ARPOS ground simulator (thesis ch. 4, eqs. 14-26; equations.md §6).

Attitude: make the supported body rotate like an orbiting spacecraft
--------------------------------------------------------------------
The spacecraft being mimicked obeys (thesis eq. 14)
``J_s Om_s' = (J_s Om_s) x Om_s + M_g + tau_c + tau_d``. The ARPOS body (``dynamics.arpos``)
obeys ``J_b w' = (J_b w) x w + m_b g rho x Gamma + tau_u [- m_b rho x R^T a_s]`` with
``w = Om_g + psi' Gamma`` its angular velocity w.r.t. the lab. With the rate error
``e = w - Om_s`` and ``V = 1/2 e^T J_b e`` (thesis eq. 18)::

    J_b e' = (J_b w) x w + m_b g rho x Gamma + tau_u [- m_b rho x R^T a_s] - J_b Om_s'

so the law (``ArposAttitudeLaw`` with ``attitude_gain = 0``)::

    tau_u = -L e - (J_b w) x w - m_b g rho x Gamma [+ m_b rho x R^T a_s] + J_b Om_s'

gives ``J_b e' = -L e`` **exactly**, for any ``L = L^T > 0``, any ``J_b`` (not only
``J_b = J_s``) and any heading motion ``psi(t)``. With ``J_b = J_s`` the feed-forward
``J_b Om_s'`` is ``(J_s Om_s) x Om_s + M_g + tau_c + tau_d`` and, for ``psi' = 0`` (thesis
eq. 16, ``w = Om_g``), the law is literally the one of equations.md §6 / Theorem 1.

*Heading rate.* The thesis restricts to ``psi' = 0`` (eq. 16) because its remainder (eq. 19)
has a ``psi''`` term. Here no restriction is needed: ``Pi_g = J_b w`` is the absolute angular
momentum, so ``psi''`` never appears in ``e'``. Written with ``Om_g`` instead of ``w``, the
only extra terms for ``psi' != 0`` are in the gyroscopic part::

    (J_b w) x w = (J_b Om_g) x Om_g + psi' [(J_b Gamma) x Om_g + (J_b Om_g) x Gamma]
                  + psi'^2 (J_b Gamma) x Gamma

(tested: the literal ``psi' = 0`` formula fails to give ``J_b e' = -L e`` when the base turns).

*Rate.* ``V' = -e^T L e <= -2 lam V`` with ``lam = lambda_min(L) / lambda_max(J_b)``
(``rate_bound``), hence ``V(t) <= V(0) exp(-2 lam t)`` and
``|e(t)| <= sqrt(kappa(J_b)) |e(0)| exp(-lam t)``. Since ``e' = -J_b^-1 L e`` is linear and
time-invariant, ``e(t) = expm(-J_b^-1 L t) e(0)`` and ``|e|`` decays asymptotically at
``min eig(J_b^-1 L) >= lam`` (``asymptotic_rate``).

*Attitude drift and the optional attitude term.* ``Om_s`` is a rate only: with ``e(0) != 0``
the attitude of the ARPOS body drifts by ``~ integral of e`` relative to the spacecraft's
(mapped into the lab by a constant ``R_off``: desired ``R_d = R_off R_s``, whose body rate is
``Om_s``). With ``attitude_gain = k_R > 0`` the law becomes a geometric tracking law
(Lee, Leok & McClamroch 2010, "Geometric tracking control of a quadrotor UAV on SE(3)")::

    Q = R_d^T R,  e_R = 1/2 vee(Q - Q^T),  e_W = w - Q^T Om_s
    tau_u = -L e_W - k_R e_R - (J_b w) x w - m_b g rho x Gamma [+ m_b rho x R^T a_s]
            - J_b (w x Q^T Om_s - Q^T Om_s')

so that ``J_b e_W' = -L e_W - k_R e_R``. What is proven: with
``V = 1/2 e_W^T J_b e_W + k_R Psi``, ``Psi = 1/2 tr(I - Q) = 1 - cos(angle)``, one has
``Psi' = e_R . e_W`` and ``V' = -e_W^T L e_W <= 0`` (derived here; tested). Convergence
``(e_R, e_W) -> 0`` and local exponential stability (for ``Psi(0) < 2``) are the cited
results of Lee et al. 2010, not re-proven here; the equilibria with ``angle = pi`` are
unstable. With ``attitude_gain = 0`` the rate-only Theorem-1 law above is used (note
``e_W = e`` only when ``Q = I``).

Translation (thesis eqs. 21-26)
-------------------------------
``f = M R_psi^T [ v0_g' - c (v_g - v0_g) - k (x_g - p) ]`` (eq. 24; ``M = diag(m_xy, m_xy, m_z)``
of ``dynamics.arpos``) with ``x_g = b_g - b0_g`` gives
``x_g'' + c x_g' + k (x_g - p) = 0`` exactly, for any heading. Special cases (eq. 25) omit
``v0_g'`` (exact only for a target at constant velocity; a target accelerating at constant
``a0`` leaves the steady offset ``x_g - p = -a0 / k``) and (eq. 26) also ``v0_g``
(``f = M R_psi^T [-c v_g - k (x_g - p)]``, exact for a stationary target).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from dynamics.arpos import ArposModel, heading_rotation
from dynamics.errors import DimensionError, ModelParameterError
from dynamics.hints import Arr, ParseableEnum
from dynamics.so3 import vee
from dynamics.validation import as_vector, check_nonnegative, check_positive


def check_gain_matrix(value: Any, name: str) -> Arr:
    """Validate a symmetric positive-definite 3x3 gain (3 entries are read as a diagonal).

    Raises:
        DimensionError: not 3x3 (or 3 entries).
        ModelParameterError: non-finite, not symmetric, or not positive definite.
    """
    arr = np.asarray(value, dtype=float)
    if arr.shape == (3,):
        arr = np.diag(arr)
    if arr.shape != (3, 3):
        raise DimensionError(
            f"{name}: expected a 3x3 matrix or 3 diagonal entries, got shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise ModelParameterError(f"{name} contains NaN or inf")
    scale = max(float(np.max(np.abs(arr))), 1e-300)
    if np.max(np.abs(arr - arr.T)) > 1e-12 * scale:
        raise ModelParameterError(
            f"{name} = {arr.tolist()} is not symmetric; the gain must be symmetric positive "
            "definite (use (L + L^T)/2 if the asymmetry is round-off)"
        )
    arr = 0.5 * (arr + arr.T)
    eig = np.linalg.eigvalsh(arr)
    if eig[0] <= 0.0:
        raise ModelParameterError(
            f"{name} is not positive definite (eigenvalues {eig.tolist()}); every eigenvalue "
            "must be > 0 for exponential convergence"
        )
    arr.setflags(write=False)
    return arr


def spacecraft_rate_derivative(
    inertia_kgm2: Any, Om_s: Any, M_g: Any, tau_c: Any, tau_d: Any = None
) -> Any:
    """``Om_s' = J_s^-1 [(J_s Om_s) x Om_s + M_g + tau_c + tau_d]`` [rad/s^2] (thesis eq. 14).

    Works on CasADi expressions and numbers (returns a CasADi type).
    """
    J = ca.DM(np.asarray(inertia_kgm2, dtype=float))
    rhs = ca.cross(ca.mtimes(J, Om_s), Om_s) + M_g + tau_c
    if tau_d is not None:
        rhs = rhs + tau_d
    return ca.solve(J, rhs)


def _base_acceleration_compensation(model: ArposModel, x: Any, f: Any) -> Any:
    if not model.base_acceleration_torque:
        return ca.DM.zeros(3, 1)
    if f is None:
        raise ModelParameterError(
            "the model includes the base-acceleration moment (base_acceleration_torque=True): "
            "pass the commanded base force f to the attitude law"
        )
    return -model.base_acceleration_moment(x, f)


@dataclass(frozen=True, eq=False)
class ArposAttitudeLaw:
    """Attitude law of the supported body (thesis Theorem 1, eq. 15; module docstring).

    Attributes:
        model: the ARPOS model the law acts on.
        gain_L: ``L`` [N m s], symmetric positive definite 3x3 (or its 3 diagonal entries).
        attitude_gain: ``k_R`` [N m] >= 0; 0 is the rate-only law ``J_b e' = -L e``, > 0 adds
            the geometric attitude term (tracks ``R_d``; module docstring).
    """

    model: ArposModel
    gain_L: Any
    attitude_gain: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.model, ArposModel):
            raise ModelParameterError(
                f"model must be an ArposModel, got {type(self.model).__name__}"
            )
        object.__setattr__(self, "gain_L", check_gain_matrix(self.gain_L, "gain_L"))
        object.__setattr__(
            self, "attitude_gain", check_nonnegative(self.attitude_gain, "attitude_gain", "N m")
        )

    # ------------------------------------------------------------------ rates
    @property
    def rate_bound(self) -> float:
        """``lam = lambda_min(L) / lambda_max(J_b)`` [1/s]: ``V(t) <= V(0) exp(-2 lam t)``."""
        J = np.asarray(self.model.params.inertia_support_kgm2)
        return float(np.linalg.eigvalsh(self.gain_L)[0] / np.linalg.eigvalsh(J)[-1])

    @property
    def asymptotic_rate(self) -> float:
        """``min eig(J_b^-1 L)`` [1/s] (real, >= ``rate_bound``): slowest exact mode of ``e``."""
        J = np.asarray(self.model.params.inertia_support_kgm2)
        return float(np.min(np.linalg.eigvals(np.linalg.solve(J, self.gain_L)).real))

    @property
    def condition_factor(self) -> float:
        """``sqrt(kappa(J_b))``: ``|e(t)| <= sqrt(kappa) |e(0)| exp(-rate_bound t)``."""
        ev = np.linalg.eigvalsh(np.asarray(self.model.params.inertia_support_kgm2))
        return math.sqrt(float(ev[-1] / ev[0]))

    # ------------------------------------------------------------------ expressions
    def rate_error(self, x: Any, Om_s: Any) -> Any:
        """``e = Om_g + psi' Gamma - Om_s`` [rad/s], body frame."""
        return self.model.total_rate(x) - Om_s

    def errors(self, x: Any, Om_s: Any, R_d: Any = None) -> tuple[Any, Any, Any]:
        """``(e_W, e_R, V)`` of the law: rate error, attitude error and Lyapunov function [J].

        Rate-only law: ``e_W = e``, ``e_R = 0``, ``V = 1/2 e^T J_b e``. With ``attitude_gain > 0``:
        ``e_W = w - Q^T Om_s``, ``e_R = 1/2 vee(Q - Q^T)``, ``V = 1/2 e_W^T J_b e_W + k_R Psi``.
        """
        J = ca.DM(np.asarray(self.model.params.inertia_support_kgm2))
        w = self.model.total_rate(x)
        if self.attitude_gain == 0.0:
            e = w - Om_s
            return e, ca.DM.zeros(3, 1), 0.5 * ca.mtimes([e.T, J, e])
        if R_d is None:
            raise ModelParameterError(
                "attitude_gain > 0 needs the desired lab attitude R_d (3x3, body -> lab)"
            )
        Q = ca.mtimes(R_d.T, self.model.attitude_lab(x))
        e_W = w - ca.mtimes(Q.T, Om_s)
        e_R = 0.5 * vee(Q - Q.T)
        Psi = 0.5 * (3.0 - ca.trace(Q))
        return e_W, e_R, 0.5 * ca.mtimes([e_W.T, J, e_W]) + self.attitude_gain * Psi

    def torque(self, x: Any, Om_s: Any, Om_s_dot: Any, R_d: Any = None, f: Any = None) -> Any:
        """``tau_u`` [N m], body frame (module docstring).

        Args:
            x: ARPOS state (``dynamics.arpos`` layout).
            Om_s, Om_s_dot: body rate [rad/s] of the mimicked spacecraft and its derivative
                [rad/s^2] (``spacecraft_rate_derivative``, thesis eq. 14).
            R_d: desired lab attitude (body -> lab), needed only when ``attitude_gain > 0``.
            f: commanded base force [N] (base frame), needed only when the model has
                ``base_acceleration_torque=True``.
        """
        m = self.model
        P = m.params
        J = ca.DM(np.asarray(P.inertia_support_kgm2))
        L = ca.DM(np.asarray(self.gain_L))
        w = m.total_rate(x)
        cancel = -ca.cross(ca.mtimes(J, w), w) - m.gravity_torque(x)
        cancel = cancel + _base_acceleration_compensation(m, x, f)
        e_W, e_R, _ = self.errors(x, Om_s, R_d)
        if self.attitude_gain == 0.0:
            return -ca.mtimes(L, e_W) + cancel + ca.mtimes(J, Om_s_dot)
        Q = ca.mtimes(R_d.T, m.attitude_lab(x))
        QtOm = ca.mtimes(Q.T, Om_s)
        ff = -ca.mtimes(J, ca.cross(w, QtOm) - ca.mtimes(Q.T, Om_s_dot))
        return -ca.mtimes(L, e_W) - self.attitude_gain * e_R + cancel + ff

    def function(self) -> ca.Function:
        """``arpos_attitude_law(x, Om_s, Om_s_dot, R_d, f) -> (tau_u, e_W, e_R, V)`` (SX).

        ``R_d`` is ignored when ``attitude_gain = 0``; ``f`` when the model has no
        base-acceleration moment.
        """
        x = ca.SX.sym("x", self.model.nx)
        Om_s = ca.SX.sym("Om_s", 3)
        Om_s_dot = ca.SX.sym("Om_s_dot", 3)
        R_d = ca.SX.sym("R_d", 3, 3)
        f = ca.SX.sym("f", 3)
        tau = self.torque(x, Om_s, Om_s_dot, R_d, f)
        e_W, e_R, V = self.errors(x, Om_s, R_d)
        return ca.Function(
            "arpos_attitude_law",
            [x, Om_s, Om_s_dot, R_d, f],
            [tau, e_W, e_R, V],
            ["x", "Om_s", "Om_s_dot", "R_d", "f"],
            ["tau_u", "e_W", "e_R", "V"],
        )


class TargetMotion(ParseableEnum, error=ModelParameterError, label="target_motion"):
    """Which form of the translational law (thesis eqs. 24-26)."""

    ACCELERATING = "accelerating"  # eq. 24, uses v0_g and v0_g'
    CONSTANT_VELOCITY = "constant_velocity"  # eq. 25, assumes v0_g' = 0
    STATIONARY = "stationary"  # eq. 26, assumes v0_g' = v0_g = 0


@dataclass(frozen=True, eq=False)
class ArposTranslationLaw:
    """Relative-position hold of the chaser simulator (thesis eqs. 21-26; module docstring).

    Attributes:
        model: the chaser ARPOS model.
        damping_c: ``c`` [1/s] > 0.
        stiffness_k: ``k`` [1/s^2] > 0.
        offset_p_m: ``p`` [m], lab frame: relative position ``b_g - b0_g`` to hold.
        target_motion: eq. 24 (default), 25 or 26 form (a ``TargetMotion`` or its value).
    """

    model: ArposModel
    damping_c: float
    stiffness_k: float
    offset_p_m: Any = (0.0, 0.0, 0.0)
    target_motion: TargetMotion | str = TargetMotion.ACCELERATING

    def __post_init__(self) -> None:
        if not isinstance(self.model, ArposModel):
            raise ModelParameterError(
                f"model must be an ArposModel, got {type(self.model).__name__}"
            )
        object.__setattr__(self, "damping_c", check_positive(self.damping_c, "damping_c", "1/s"))
        object.__setattr__(
            self, "stiffness_k", check_positive(self.stiffness_k, "stiffness_k", "1/s^2")
        )
        p = as_vector(self.offset_p_m, 3, "offset_p_m").copy()
        p.setflags(write=False)
        object.__setattr__(self, "offset_p_m", p)
        object.__setattr__(self, "target_motion", TargetMotion.parse(self.target_motion))

    @property
    def natural_frequency(self) -> float:
        """``omega_n = sqrt(k)`` [rad/s] of ``x'' + c x' + k x = 0``."""
        return math.sqrt(self.stiffness_k)

    @property
    def damping_ratio(self) -> float:
        """``zeta = c / (2 sqrt(k))``."""
        return self.damping_c / (2.0 * math.sqrt(self.stiffness_k))

    @property
    def decay_rate(self) -> float:
        """Slowest exponential rate [1/s]: ``c/2`` if underdamped, else
        ``(c - sqrt(c^2 - 4k))/2``."""
        c, k = self.damping_c, self.stiffness_k
        disc = c * c - 4.0 * k
        return c / 2.0 if disc < 0.0 else (c - math.sqrt(disc)) / 2.0

    def force(self, x: Any, b0_g: Any, v0_g: Any, a0_g: Any) -> Any:
        """Base-frame force ``f`` [N] (eqs. 24-26) from the target simulator's lab position
        ``b0_g`` [m], velocity ``v0_g`` [m/s] and acceleration ``a0_g`` [m/s^2]."""
        m = self.model
        sl = m.state_slices
        M = ca.DM(m.params.translational_mass_kg)
        v_g = m.lab_velocity(x)
        pos_err = x[sl["b_g"]] - b0_g - ca.DM(np.asarray(self.offset_p_m))
        c, k = self.damping_c, self.stiffness_k
        if self.target_motion is TargetMotion.ACCELERATING:
            acc = a0_g - c * (v_g - v0_g) - k * pos_err
        elif self.target_motion is TargetMotion.CONSTANT_VELOCITY:
            acc = -c * (v_g - v0_g) - k * pos_err
        else:
            acc = -c * v_g - k * pos_err
        return M * ca.mtimes(heading_rotation(x[sl["psi"]]).T, acc)

    def function(self) -> ca.Function:
        """``arpos_translation_law(x, b0_g, v0_g, a0_g) -> (f, x_err)`` (SX);
        ``x_err = b_g - b0_g - p`` [m], lab frame."""
        x = ca.SX.sym("x", self.model.nx)
        b0, v0, a0 = ca.SX.sym("b0_g", 3), ca.SX.sym("v0_g", 3), ca.SX.sym("a0_g", 3)
        err = x[self.model.state_slices["b_g"]] - b0 - ca.DM(np.asarray(self.offset_p_m))
        return ca.Function(
            "arpos_translation_law",
            [x, b0, v0, a0],
            [self.force(x, b0, v0, a0), err],
            ["x", "b0_g", "v0_g", "a0_g"],
            ["f", "x_err"],
        )


@dataclass(frozen=True, eq=False)
class ArposHeadingLaw:
    """Heading-rate tracking of the base: ``tau_psi = I_psi [psi_r'' - k (psi' - psi_r')]``,
    so ``(psi' - psi_r')' = -k (psi' - psi_r')``. With ``psi_r' = 0`` it realises the
    thesis' eq. 16 (``psi' = 0``) asymptotically.

    Attributes:
        model: the ARPOS model.
        gain_k: ``k`` [1/s] > 0.
    """

    model: ArposModel
    gain_k: float = 1.0

    def __post_init__(self) -> None:
        if not isinstance(self.model, ArposModel):
            raise ModelParameterError(
                f"model must be an ArposModel, got {type(self.model).__name__}"
            )
        object.__setattr__(self, "gain_k", check_positive(self.gain_k, "gain_k", "1/s"))

    def torque(self, x: Any, psi_dot_ref: Any = 0.0, psi_ddot_ref: Any = 0.0) -> Any:
        """``tau_psi`` [N m] for the reference heading rate / acceleration [rad/s, rad/s^2]."""
        psi_dot = x[self.model.state_slices["psi_dot"]]
        I_psi = self.model.params.base_yaw_inertia_kgm2
        return I_psi * (psi_ddot_ref - self.gain_k * (psi_dot - psi_dot_ref))
