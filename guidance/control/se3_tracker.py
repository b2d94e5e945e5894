"""Geometric tracking controller on SE(3) for the chaser (thesis Table 3 / eq. 9).

Errors (thesis Table 3, ``dynamics.tracking_errors``): ``x = R_r^T (b - b_r)``,
``Q = R_r^T R``, ``upsilon = nu - Q^T (nu_r + Om_r x x)``, ``omega = Om - Q^T Om_r``, with
the error kinematics ``x' = Q upsilon``, ``Q' = Q omega^`` (eq. 9). Attitude error
``e_R = 1/2 vee(Q - Q^T)`` and ``Psi = 1/2 tr(I - Q)`` (Lee, Leok & McClamroch, CDC 2010),
no Euler angles anywhere.

**Translation.** Differentiating ``x`` twice along the plant (thesis eq. 3,
``b'' = R F_tot / m``) gives

    x'' = Q F_tot/m - (nu_r' + Om_r x nu_r) - Om_r' x x - 2 Om_r x x' - Om_r x (Om_r x x)

so the body-frame force

    phi_c = m Q^T (A + nu_r' + Om_r x nu_r) - F_g^(b, R),
    A = -k_x x - k_v x' + Om_r' x x + 2 Om_r x x' + Om_r x (Om_r x x),   x' = Q upsilon

makes the error exactly linear and time invariant, for any attitude error:
``x'' + k_v x' + k_x x = Q phi_d / m`` (``F_g^`` = the model's gravity, cancelled exactly
when the plant has that gravity). ``|x'| = |upsilon|``. This is
``TranslationErrorFrame.REFERENCE_BODY`` (default): the error behaves linearly *in the
reference's frame* (e.g. a docking port's approach corridor), at the price of an inertial
effort ``~ |Om_r|^2 |x| + |Om_r| |x'|`` when the reference tumbles and the error is large.
``TranslationErrorFrame.INERTIAL`` uses instead

    A = -k_x x - k_v (x' + Om_r x x)                       (= R_r^T (-k_x a - k_v a'))

so the inertial error ``a = b - b_r = R_r x`` obeys ``a'' + k_v a' + k_x a = R phi_d / m``
(Lee et al.'s inertial position loop); ``|x| = |a|`` has the same rate, and
``|upsilon| <= |a'| + |Om_r| |x|``. It needs no inertial effort to follow the frame's
rotation, so it is the robust choice far from a tumbling reference or under saturation.

**Attitude.** With ``omega' = Om' + omega x Q^T Om_r - Q^T Om_r'`` and thesis eq. 4:

    tau_c = -(J Om) x Om - M_g^(b, R) + J (Q^T Om_r' - omega x Q^T Om_r)
            - J (k_R e_R + k_omega omega)

gives ``omega' = -k_R e_R - k_omega omega + J^-1 tau_d`` (inertia-scaled gains, so the loop
is the same on every axis). On the reference (``x = 0``, ``Q = I``, errors zero) the law is
the feed-forward ``(m (nu_r' + Om_r x nu_r) - F_g, J Om_r' - (J Om_r) x Om_r - M_g)``, i.e.
thesis eqs. 3-4 solved for the control.

**Rates** (``guidance.control.se3_analysis``): translation ``lambda_t = min(-Re s)`` over
``s^2 + k_v s + k_x = 0``, exact and global; attitude ``lambda_a`` from ``s^2 + k_omega s +
k_R = 0``, the rate of the linearisation at ``Q = I``, reached asymptotically from almost
every initial attitude: the only other equilibria are ``omega = 0`` with ``Q`` any 180 deg
rotation (``e_R = 0``, ``Psi = 2``, its maximum), a set whose linearisation has one unstable
direction (``theta'' + k_omega theta' - k_R theta = 0`` along the axis), so the states that
reach it form a set of measure zero; a certified rate from ``t = 0`` in ``Psi < psi_max`` by
:meth:`SE3Tracker.attitude_certificate`. :meth:`SE3Tracker.convergence_rate` returns
``min(lambda_t, lambda_a)``, the rate of lecture eq. 40 near the reference.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cached_property
from typing import Any, NamedTuple

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from dynamics.errors import ModelParameterError, StateError
from dynamics.gravity import GravityModel
from dynamics.hints import Arr, ParseableEnum
from dynamics.rigid_body import Attitude, RigidBody6DOF
from dynamics.so3 import vee
from dynamics.tracking_errors import tracking_errors
from dynamics.validation import as_vector, check_positive
from guidance.control.se3_analysis import (
    AttitudeCertificate,
    attitude_certificate,
    impulse_l1_norms,
    second_order_rate,
)
from guidance.reference.protocol import ReferenceSample, ReferenceSource, validate_sample

__all__ = [
    "LAW_INPUTS",
    "ActuatorLimits",
    "ConvergenceRates",
    "DisturbanceBounds",
    "SE3Tracker",
    "SE3TrackerGains",
    "TranslationErrorFrame",
]

#: Input names of :attr:`SE3Tracker.law_function` (plant state, then the reference).
LAW_INPUTS = ("x", "R_r", "b_r", "Om_r", "nu_r", "Om_r_dot", "nu_r_dot")
_ERROR_OUTPUTS = ("x_err", "Q", "upsilon", "omega", "e_R", "Psi")



class TranslationErrorFrame(ParseableEnum, error=ModelParameterError, label="translation_frame"):
    """Frame in which the translational error obeys the linear law (module docstring)."""

    REFERENCE_BODY = "reference_body"
    """``x'' + k_v x' + k_x x = 0`` for ``x = R_r^T (b - b_r)`` (thesis Table 3)."""
    INERTIAL = "inertial"
    """``a'' + k_v a' + k_x a = 0`` for ``a = b - b_r`` (inertial)."""


@dataclass(frozen=True)
class SE3TrackerGains:
    """Gains of the SE(3) tracker, per unit mass / inertia (all > 0).

    The feedback force is ``-m (k_x x + k_v x')`` and moment ``-J (k_R e_R + k_omega
    omega)``; in force units the thesis-style gains are ``K_x = m k_x`` [N/m] etc.

    Attributes:
        k_x: position stiffness [1/s^2] (natural frequency squared).
        k_v: velocity damping [1/s].
        k_R: attitude stiffness [1/s^2].
        k_omega: angular-rate damping [1/s].
    """

    k_x: float
    k_v: float
    k_R: float
    k_omega: float

    def __post_init__(self) -> None:
        for name, unit in (("k_x", "1/s^2"), ("k_v", "1/s"), ("k_R", "1/s^2"),
                           ("k_omega", "1/s")):
            value = getattr(self, name)
            try:
                v = check_positive(value, f"SE3TrackerGains.{name}", unit)
            except (TypeError, ValueError):
                raise ModelParameterError(
                    f"SE3TrackerGains.{name} = {value!r} {unit} is invalid: gains must be "
                    "finite numbers > 0 (a zero or negative gain destroys the convergence)"
                ) from None
            object.__setattr__(self, name, v)

    @classmethod
    def from_natural_frequencies(
        cls,
        omega_translation: float,
        zeta_translation: float,
        omega_attitude: float,
        zeta_attitude: float,
    ) -> SE3TrackerGains:
        """Gains from natural frequencies [rad/s] and damping ratios (> 0):
        ``k_x = w_t^2``, ``k_v = 2 zeta_t w_t``, ``k_R = w_a^2``, ``k_omega = 2 zeta_a w_a``."""
        w_t = check_positive(omega_translation, "omega_translation", "rad/s")
        z_t = check_positive(zeta_translation, "zeta_translation")
        w_a = check_positive(omega_attitude, "omega_attitude", "rad/s")
        z_a = check_positive(zeta_attitude, "zeta_attitude")
        return cls(w_t * w_t, 2.0 * z_t * w_t, w_a * w_a, 2.0 * z_a * w_a)


def _limit_vector(value: Any, name: str, unit: str) -> Arr:
    arr = np.broadcast_to(np.asarray(value, dtype=float), (3,)).copy() if np.ndim(value) == 0 \
        else as_vector(value, 3, name)
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0.0):
        raise ModelParameterError(
            f"{name} = {value!r} {unit} is invalid: per-axis limits must be finite and > 0"
        )
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class ActuatorLimits:
    """Per-axis actuator limits in the chaser body frame (saturation ``|u_i| <= max_i``).

    Attributes:
        force_max_N: 3 per-axis force limits [N] (> 0; a scalar applies to all axes).
        moment_max_Nm: 3 per-axis moment limits [N m] (> 0; a scalar applies to all axes).
    """

    force_max_N: Any
    moment_max_Nm: Any

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "force_max_N", _limit_vector(self.force_max_N, "force_max_N", "N")
        )
        object.__setattr__(
            self, "moment_max_Nm", _limit_vector(self.moment_max_Nm, "moment_max_Nm", "N m")
        )

    @property
    def u_max(self) -> Arr:
        """``[force_max_N, moment_max_Nm]`` (6), the bound of ``|u_i|``."""
        return np.concatenate([self.force_max_N, self.moment_max_Nm])


class ConvergenceRates(NamedTuple):
    """Exponential rates [1/s] of the tracker (module docstring)."""

    translational: float
    """Exact, global: ``min(-Re s)`` of ``s^2 + k_v s + k_x``."""
    attitude_local: float
    """Linearisation at ``Q = I``: ``min(-Re s)`` of ``s^2 + k_omega s + k_R``."""
    overall: float
    """``min`` of the two: the rate of the full error near the reference."""


class DisturbanceBounds(NamedTuple):
    """Ultimate bounds of the tracking errors under bounded disturbances."""

    position_m: float
    """``limsup |x|`` [m] (exact linear loop: ``||h||_1 phi_max / m``)."""
    velocity_mps: float
    """``||h'||_1 phi_max / m`` [m/s]: ``limsup |upsilon|`` (``= |x'|``) for the
    reference-body loop, ``limsup |a'|`` (inertial velocity error ``|R nu - R_r nu_r|``) for
    the inertial loop."""
    attitude: float
    """``limsup sqrt(|e_R|^2 + |omega|^2)`` (Lyapunov certificate, see
    ``AttitudeCertificate.ultimate_bound``)."""


@dataclass(frozen=True, eq=False)
class SE3Tracker:
    """Geometric SE(3) tracking controller (module docstring for the law and its rates).

    Call it as ``u = tracker(t, x)`` (numpy; needs ``reference``), or use
    :attr:`law_function` (a ``casadi.Function`` of the state and the reference sample) to
    build a continuous-time closed loop (``guidance.sim.continuous``).

    Attributes:
        model: the controller's model of the chaser: mass, inertia, state layout
            (quaternion or rotation matrix) and the gravity it cancels.
        gains: :class:`SE3TrackerGains`.
        reference: where ``tracker(t, x)`` samples the reference (``sample_at(t)``).
        compensate_gravity: cancel the model's gravity force and moment (no effect when
            ``model.gravity`` is none).
        limits: :class:`ActuatorLimits` (required when ``safe_output``).
        safe_output: saturate each control component to ``limits`` (the convergence
            statements then hold only while no component saturates).
        translation_frame: :class:`TranslationErrorFrame` of the linear translational
            loop (strings accepted).
    """

    model: RigidBody6DOF
    gains: SE3TrackerGains
    reference: ReferenceSource | None = None
    compensate_gravity: bool = True
    limits: ActuatorLimits | None = None
    safe_output: bool = False
    translation_frame: TranslationErrorFrame = TranslationErrorFrame.REFERENCE_BODY

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "translation_frame", TranslationErrorFrame.parse(self.translation_frame)
        )
        if not isinstance(self.model, RigidBody6DOF):
            raise ModelParameterError(
                f"SE3Tracker: model must be a RigidBody6DOF, got {type(self.model).__name__}"
            )
        if not isinstance(self.gains, SE3TrackerGains):
            raise ModelParameterError(
                f"SE3Tracker: gains must be SE3TrackerGains, got {type(self.gains).__name__}"
            )
        if self.reference is not None and not hasattr(self.reference, "sample_at"):
            raise ModelParameterError(
                "SE3Tracker: reference must provide sample_at(t) -> ReferenceSample "
                f"(ReferenceSource protocol), got {type(self.reference).__name__}"
            )
        if self.limits is not None and not isinstance(self.limits, ActuatorLimits):
            raise ModelParameterError(
                f"SE3Tracker: limits must be ActuatorLimits, got {type(self.limits).__name__}"
            )
        if self.safe_output and self.limits is None:
            raise ModelParameterError(
                "SE3Tracker: safe_output=True needs actuator limits; pass "
                "limits=ActuatorLimits(force_max_N=..., moment_max_Nm=...)"
            )

    def with_reference(self, reference: ReferenceSource) -> SE3Tracker:
        """A copy following ``reference``."""
        return replace(self, reference=reference)

    # ------------------------------------------------------------------ symbolic law
    def _pose_and_twist(self, x: Any) -> tuple[Any, Any, Any, Any]:
        sl = self.model.state_slices
        if self.model.attitude is Attitude.QUATERNION:
            q = x[sl["q_wxyz"]]
            x = ca.vertcat(x[sl["b"]], q / ca.norm_2(q), x[sl["nu"]], x[sl["Om"]])
        return x[sl["b"]], self.model.rotation(x), x[sl["nu"]], x[sl["Om"]]

    def _errors(self, x: Any, R_r: Any, b_r: Any, Om_r: Any, nu_r: Any) -> tuple[Any, ...]:
        b, R, nu, Om = self._pose_and_twist(x)
        xe, Q, ups, om = tracking_errors(b, R, nu, Om, b_r, R_r, nu_r, Om_r)
        e_R = vee(0.5 * (Q - Q.T))
        psi = 0.5 * (3.0 - ca.trace(Q))
        return xe, Q, ups, om, e_R, psi

    def law(self, x: Any, R_r: Any, b_r: Any, Om_r: Any, nu_r: Any, Om_r_dot: Any,
            nu_r_dot: Any) -> Any:
        """The control ``u = [phi_c, tau_c]`` (body frame, N and N m) as an SX expression
        of the plant state ``x`` (layout of ``model``) and the reference (module docstring).
        Saturated to ``limits`` when ``safe_output``."""
        g = self.gains
        m = self.model.params.mass_kg
        J = ca.DM(self.model.params.inertia_kgm2)
        b, R, nu, Om = self._pose_and_twist(x)
        xe, Q, ups, om, e_R, _ = self._errors(x, R_r, b_r, Om_r, nu_r)
        xe_dot = Q @ ups
        if self.translation_frame is TranslationErrorFrame.INERTIAL:
            A = -g.k_x * xe - g.k_v * (xe_dot + ca.cross(Om_r, xe))
        else:
            A = (-g.k_x * xe - g.k_v * xe_dot + ca.cross(Om_r_dot, xe)
                 + 2.0 * ca.cross(Om_r, xe_dot) + ca.cross(Om_r, ca.cross(Om_r, xe)))
        if self.compensate_gravity and self.model.gravity is not GravityModel.NONE:
            F_g, M_g, _ = self.model.gravity_terms(b, R)
        else:
            F_g, M_g = ca.DM.zeros(3, 1), ca.DM.zeros(3, 1)
        phi = m * Q.T @ (A + nu_r_dot + ca.cross(Om_r, nu_r)) - F_g
        Om_r_b = Q.T @ Om_r
        tau = (-ca.cross(J @ Om, Om) - M_g + J @ (Q.T @ Om_r_dot - ca.cross(om, Om_r_b))
               - J @ (g.k_R * e_R + g.k_omega * om))
        u = ca.vertcat(phi, tau)
        if self.safe_output and self.limits is not None:
            u_max = ca.DM(self.limits.u_max)
            u = ca.fmin(ca.fmax(u, -u_max), u_max)
        return u

    def _symbols(self) -> list[Any]:
        return [ca.SX.sym("x", self.model.nx)] + [
            ca.SX.sym(n, 3, 3) if n == "R_r" else ca.SX.sym(n, 3) for n in LAW_INPUTS[1:]
        ]

    @cached_property
    def law_function(self) -> ca.Function:
        """``tracker_law(x, R_r, b_r, Om_r, nu_r, Om_r_dot, nu_r_dot) -> u`` (SX, built on
        first use; callable with numbers, SX or MX)."""
        syms = self._symbols()
        return ca.Function("se3_tracker_law", syms, [self.law(*syms)], list(LAW_INPUTS), ["u"])

    @cached_property
    def error_function(self) -> ca.Function:
        """``tracking_error(x, R_r, b_r, Om_r, nu_r) -> (x_err, Q, upsilon, omega, e_R,
        Psi)`` (thesis Table 3 plus ``e_R`` and ``Psi``)."""
        syms = self._symbols()[:5]
        outs = list(self._errors(*syms))
        return ca.Function("se3_tracking_error", syms, outs, list(LAW_INPUTS[:5]),
                           list(_ERROR_OUTPUTS))

    # ------------------------------------------------------------------ numeric use
    def _check_state(self, x: ArrayLike) -> Arr:
        xv = as_vector(x, self.model.nx, "SE3Tracker: measured state x")
        if self.model.attitude is Attitude.QUATERNION:
            n = float(np.linalg.norm(xv[self.model.state_slices["q_wxyz"]]))
            if abs(n - 1.0) > 1e-3:
                raise StateError(
                    f"SE3Tracker: measured quaternion has norm {n:.6g}; expected a unit "
                    "quaternion (|norm - 1| <= 1e-3), check the state layout (b, q_wxyz, "
                    "nu, Om)"
                )
        return xv

    def control(self, x: ArrayLike, sample: ReferenceSample) -> Arr:
        """Numeric control ``u = [phi_c, tau_c]`` (6,) for state ``x`` and a reference sample.

        Raises:
            StateError: NaN/inf in ``x`` or the sample, a non-unit quaternion or a
                non-rotation ``R_r``, or (never expected) a non-finite control.
            DimensionError: wrong sizes.
        """
        xv = self._check_state(x)
        s = validate_sample(sample)
        u = np.asarray(
            self.law_function(xv, s.R_r, s.b_r, s.Om_r, s.nu_r, s.Om_r_dot, s.nu_r_dot),
            dtype=float,
        ).reshape(6)
        if not np.all(np.isfinite(u)):
            raise StateError(f"SE3Tracker: the control is not finite ({u}) for x = {xv}")
        return u

    def __call__(self, t: float, x: ArrayLike) -> Arr:
        """``u = tracker(t, x)``: control (6,) [N, N m] at time ``t`` [s], plant state ``x``
        (the ``propagate`` feedback signature)."""
        if self.reference is None:
            raise ModelParameterError(
                "SE3Tracker has no reference: build it with reference=... or use "
                "tracker.with_reference(ref), or call tracker.control(x, sample)"
            )
        tf = float(t)
        if not np.isfinite(tf):
            raise StateError(f"SE3Tracker: time t = {t!r} is not finite")
        return self.control(x, self.reference.sample_at(tf))

    def errors(self, x: ArrayLike, sample: ReferenceSample) -> dict[str, Any]:
        """Numeric errors ``{x_err, Q, upsilon, omega, e_R, Psi}`` of state ``x``."""
        xv = self._check_state(x)
        s = validate_sample(sample)
        out = self.error_function(xv, s.R_r, s.b_r, s.Om_r, s.nu_r)
        arrs = [np.asarray(o, dtype=float) for o in out]
        return {
            n: (a if n == "Q" else (float(a.item()) if n == "Psi" else a.reshape(3)))
            for n, a in zip(_ERROR_OUTPUTS, arrs, strict=True)
        }

    def reference_state(self, sample: ReferenceSample) -> Arr:
        """The state of ``model`` exactly on the reference (``b_r, R_r, nu_r, Om_r``)."""
        s = validate_sample(sample)
        return self.model.state_from(s.b_r, R=s.R_r, nu=s.nu_r, Om=s.Om_r)

    def feedforward(self, sample: ReferenceSample) -> Arr:
        """The law on the reference (zero error): the model's feed-forward wrench (6,),
        ``[m (nu_r' + Om_r x nu_r) - F_g, J Om_r' - (J Om_r) x Om_r - M_g]`` (thesis eqs.
        3-4); compare with a reference's own ``force_ff``, ``moment_ff``."""
        return self.control(self.reference_state(sample), sample)

    # ------------------------------------------------------------------ guarantees
    def rates(self) -> ConvergenceRates:
        """Exponential rates [1/s] (module docstring, lecture eq. 40)."""
        g = self.gains
        lt = second_order_rate(g.k_x, g.k_v)
        la = second_order_rate(g.k_R, g.k_omega)
        return ConvergenceRates(lt, la, min(lt, la))

    def convergence_rate(self) -> float:
        """``lambda`` [1/s] of ``|e(t)| <= M e^{-lambda t} |e(0)|`` (lecture eq. 40),
        ``e = (x, upsilon, e_R, omega)``.

        ``min(lambda_t, lambda_a)``: exact and global for the translational errors
        (whatever the attitude error); for the attitude, the rate of the linearisation at
        ``Q = I``, which is the asymptotic rate from almost every initial attitude and holds
        from ``t = 0`` near the reference. For a bound from ``t = 0`` in a stated region use
        :meth:`attitude_certificate`. At critical damping (``k_v^2 = 4 k_x`` or
        ``k_omega^2 = 4 k_R``) the bound holds for every rate below ``lambda`` only.
        Assumes no saturation and exact cancellation (model = plant, gravity included).
        """
        return self.rates().overall

    def attitude_certificate(self, psi_max: float = 1.0) -> AttitudeCertificate:
        """Certified attitude rate and overshoot in ``Psi < psi_max`` (``psi_max = 1``:
        errors below 90 deg) from ``t = 0`` (``guidance.control.se3_analysis``)."""
        return attitude_certificate(self.gains.k_R, self.gains.k_omega, psi_max)

    def steady_state_errors(self, phi_d: ArrayLike, tau_d: ArrayLike) -> tuple[float, float]:
        """``(|x|, |e_R|)`` at the equilibrium under constant body-frame disturbances.

        Exact: ``omega' = 0`` with ``omega = 0`` needs ``k_R e_R = J^-1 tau_d``, and the
        linear translation settles at ``x = Q phi_d / (m k_x)``. Requires
        ``|J^-1 tau_d| < k_R`` (else there is no equilibrium near ``Q = I``) and the
        reference-body translational loop (with the inertial loop the forcing ``R phi_d``
        rotates with the chaser: use :meth:`disturbance_bounds`).
        """
        if self.translation_frame is not TranslationErrorFrame.REFERENCE_BODY:
            raise ModelParameterError(
                "steady_state_errors holds for translation_frame='reference_body' only; "
                "with the inertial loop use disturbance_bounds"
            )
        f = as_vector(phi_d, 3, "phi_d")
        tq = as_vector(tau_d, 3, "tau_d")
        e = float(np.linalg.norm(self.model.params.inertia_inv @ tq)) / self.gains.k_R
        if e >= 1.0:
            raise ModelParameterError(
                f"|J^-1 tau_d| / k_R = {e:.3g} >= 1: the moment disturbance exceeds what "
                "the attitude loop can hold (|e_R| <= 1); raise k_R"
            )
        x = float(np.linalg.norm(f)) / (self.model.params.mass_kg * self.gains.k_x)
        return x, e

    def disturbance_bounds(
        self, force_max_N: float, moment_max_Nm: float, psi_max: float = 1.0
    ) -> DisturbanceBounds:
        """Ultimate bounds for ``|phi_d(t)| <= force_max_N``, ``|tau_d(t)| <= moment_max_Nm``
        (Euclidean norms, body frame) (:class:`DisturbanceBounds`)."""
        fmax = check_positive(force_max_N, "force_max_N", "N")
        tmax = check_positive(moment_max_Nm, "moment_max_Nm", "N m")
        m = self.model.params.mass_kg
        l1_h, l1_hd = impulse_l1_norms(self.gains.k_x, self.gains.k_v)
        w_max = tmax / float(np.linalg.eigvalsh(self.model.params.inertia_kgm2)[0])
        att = self.attitude_certificate(psi_max).ultimate_bound(w_max)
        return DisturbanceBounds(l1_h * fmax / m, l1_hd * fmax / m, att)
