"""Inner gimbal-rate / rotor-acceleration servo by computed torque on the full VSCMG dynamics.

The plant is the model's Euler–Poincaré system ``M(α) v' = rhs(x, u, p)`` with
``v = (Om, α', γ')`` (equations.md §7, thesis eqs. 63–69, built by ``dynamics.lagrange``).
Its right-hand side is affine in the unit torques, ``rhs = rhs(x, 0, p) + E u`` with
``E = ∂rhs/∂u`` (the shape rows, friction stays in ``rhs(x, 0, p)``). Given the shape
accelerations the servo wants,

    α''_des = α''_ff + k (α'_cmd − α'),      γ''_des = γ''_cmd (+ wheel compensation),

it solves the ``3 + n_u`` linear equations ``M [Om'; s''_des] = rhs(x, 0, p) + E u`` for the
unknown hub acceleration ``Om'`` and the torques ``u`` — exact feedback linearisation of the
shape coordinates, so with a continuous update the gimbal-rate error ``e = α'_cmd − α'``
obeys ``e' = −k e + (α''_cmd − α''_ff)``: a first-order loop of bandwidth ``k`` [rad/s]
(time constant ``1/k``), and the rotor acceleration is exactly ``γ''_cmd``. With
sample-and-hold at period ``Δt`` the torques are exact at the sampling instants and the
error contracts per step by about ``1 − k Δt`` (no overshoot for ``k Δt <= 1``, unstable
beyond 2).

Wheel compensation (optional, ``VscmgMode.VSCMG``). By (★) of ``vscmg_steering`` the units
exert ``L = −(C α' + D γ'' + G α'')``; the steering law commanded ``L_r = −(C α'_cmd +
D γ''_cmd)``. Choosing ``γ''_des = γ''_cmd + D⁺ (C e − G α''_des)`` makes ``L = L_r`` at
the update instant despite the gimbal lag ``e`` and the gimbal-acceleration torque ``G α''``
when ``D`` has full row rank; ``D⁺`` is a damped least-squares inverse, so where the spin
axes are coplanar (``D`` of rank 2) the component normal to their plane is left as it is.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from dynamics.errors import ModelParameterError
from dynamics.validation import as_vector, check_positive
from dynamics.vscmg import VscmgMode, VscmgSpacecraft
from guidance.control.steering.vscmg_steering import default_parameters, torque_jacobians

__all__ = ["GimbalRateServo", "ServoCommand"]

#: Relative damping ``ε`` of the wheel-compensation pseudo-inverse
#: ``D⁺ = Dᵀ (D Dᵀ + ε tr(D Dᵀ)/3 · 1)⁻¹`` (bounded where the spin axes lose rank, e.g. the
#: pyramid at ``α = 0`` whose four spin axes are coplanar).
_PINV_DAMPING = 1e-6
_TINY = 1e-30


@dataclass(frozen=True)
class ServoCommand:
    """Output of the servo at one instant.

    Attributes:
        u: unit torques in the model's control layout (``tau_gimbal``, ``tau_rotor``) [N m].
        omega_dot: hub angular acceleration ``Om'`` the torques produce (3) [rad/s^2].
        alpha_ddot: gimbal accelerations imposed (n) [rad/s^2] (zero with locked gimbals).
        gamma_ddot: rotor accelerations imposed (n) [rad/s^2] (zero with held rotor speed).
    """

    u: NDArray[np.float64]
    omega_dot: NDArray[np.float64]
    alpha_ddot: NDArray[np.float64]
    gamma_ddot: NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class GimbalRateServo:
    """Computed-torque gimbal-rate and rotor-acceleration servo (module docstring).

    Attributes:
        model: the spacecraft whose full dynamics are inverted.
        bandwidth_rad_s: gimbal-rate loop gain ``k`` [rad/s], > 0: the closed rate loop is
            first order with this bandwidth (time constant ``1/k``).
        wheel_compensation: let the rotors absorb the gimbal lag and gimbal-acceleration
            torques (``VscmgMode.VSCMG`` only).
    """

    model: VscmgSpacecraft
    bandwidth_rad_s: float = 50.0
    wheel_compensation: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.model, VscmgSpacecraft):
            raise ModelParameterError(
                f"GimbalRateServo.model is a {type(self.model).__name__}; pass a "
                "dynamics.vscmg.VscmgSpacecraft"
            )
        object.__setattr__(
            self,
            "bandwidth_rad_s",
            check_positive(self.bandwidth_rad_s, "GimbalRateServo.bandwidth_rad_s", "rad/s"),
        )
        if self.wheel_compensation and self.model.mode is not VscmgMode.VSCMG:
            raise ModelParameterError(
                "GimbalRateServo.wheel_compensation needs free gimbals and rotors "
                f"(VscmgMode.VSCMG), the model is in mode {self.model.mode.value}"
            )

    @property
    def time_constant_s(self) -> float:
        """Time constant ``1/k`` of the continuous gimbal-rate loop [s]."""
        return 1.0 / self.bandwidth_rad_s

    @cached_property
    def function(self) -> ca.Function:
        """SX Function ``(x, p, alpha_dot_cmd, gamma_ddot_cmd, alpha_ddot_ff) -> (u,
        omega_dot, alpha_ddot, gamma_ddot)``; entries for coordinates the mode removes are
        ignored (inputs) or zero (outputs)."""
        m = self.model
        sysm = m.system
        n = m.n
        x = ca.SX.sym("x", m.nx)
        p = ca.SX.sym("p", m.np)
        ad_cmd = ca.SX.sym("alpha_dot_cmd", n)
        gdd_cmd = ca.SX.sym("gamma_ddot_cmd", n)
        add_ff = ca.SX.sym("alpha_ddot_ff", n)
        layout = dict(m.state_layout)
        gimbals = "alpha" in layout
        rotors = "gamma_dot" in layout
        zeros = ca.SX.zeros(n)

        if gimbals:
            add = add_ff + self.bandwidth_rad_s * (ad_cmd - x[m.state_slice("alpha_dot")])
        else:
            add = zeros
        gdd = gdd_cmd if rotors else zeros
        if self.wheel_compensation:
            _, C, D, G = torque_jacobians(m)(x, p)
            err = ad_cmd - x[m.state_slice("alpha_dot")]
            DDt = ca.mtimes(D, D.T)
            eps = _PINV_DAMPING * ca.fmax(ca.trace(DDt) / 3.0, _TINY)
            rhs = ca.mtimes(C, err) - ca.mtimes(G, add)
            gdd = gdd + ca.mtimes(D.T, ca.solve(DDt + eps * ca.SX.eye(3), rhs))

        # shape coordinates of the Euler–Poincaré system: kept ones from x, cyclic ones
        # (rotor angles) do not enter M or rhs.
        k = sysm.n_shape
        shape = ca.SX.zeros(k)
        kept = x[sysm.state_slice("shape")]
        for j, i in enumerate(sysm.kept):
            shape[i] = kept[j]
        sdd = ca.vertcat(*([add] if gimbals else []), *([gdd] if rotors else []))
        M = sysm.mass_matrix(shape, p)
        r0 = sysm.rhs(x, ca.SX.zeros(m.nu), p)
        us = ca.SX.sym("u", m.nu)
        E = ca.jacobian(sysm.rhs(x, us, p), us)  # constant: rhs is affine in u
        # unknowns z = (Om', u):  [M_ΩΩ, −E_Ω; M_sΩ, −E_s] z = r0 − M[:, s] s''_des
        A = ca.horzcat(M[:, :3], -E)
        b = r0 - ca.mtimes(M[:, 3:], sdd)
        z = ca.solve(A, b)
        return ca.Function(
            "gimbal_servo",
            [x, p, ad_cmd, gdd_cmd, add_ff],
            [z[3:], z[:3], add, gdd],
            ["x", "p", "alpha_dot_cmd", "gamma_ddot_cmd", "alpha_ddot_ff"],
            ["u", "omega_dot", "alpha_ddot", "gamma_ddot"],
        )

    def command(
        self,
        x: ArrayLike,
        gimbal_rate: ArrayLike,
        rotor_acceleration: ArrayLike,
        p: ArrayLike | None = None,
        gimbal_acceleration_ff: ArrayLike | None = None,
    ) -> ServoCommand:
        """Torques realising ``α'_cmd`` (n) [rad/s] and ``γ''_cmd`` (n) [rad/s^2] at ``x``.

        ``gimbal_acceleration_ff`` is ``α''_ff`` (n) [rad/s^2], zero by default.

        Raises:
            DimensionError: an input of the wrong size.
            StateError: non-finite entries.
        """
        m = self.model
        n = m.n
        xv = as_vector(x, m.nx, "x")
        ad = as_vector(gimbal_rate, n, "gimbal_rate")
        gdd = as_vector(rotor_acceleration, n, "rotor_acceleration")
        ff = (
            np.zeros(n)
            if gimbal_acceleration_ff is None
            else as_vector(gimbal_acceleration_ff, n, "gimbal_acceleration_ff")
        )
        pv = default_parameters(m, p)
        u, wd, add, gdd_out = (
            np.asarray(v, dtype=float).reshape(-1) for v in self.function(xv, pv, ad, gdd, ff)
        )
        return ServoCommand(u=u, omega_dot=wd, alpha_ddot=add, gamma_ddot=gdd_out)
