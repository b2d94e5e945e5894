"""Conversions between Basilisk's state conventions and the project's (equations.md §0).

Basilisk (AVS Lab, ``bsk``) writes a spacecraft hub state as

- ``sigma_BN``: modified Rodrigues parameters (MRPs) of the body frame B relative to the
  inertial frame N, i.e. of the direction-cosine matrix ``[BN]`` that maps N components to
  B components (``v_B = [BN] v_N``); Basilisk switches to the shadow set so ``|sigma| <= 1``;
- ``omega_BN_B``: angular velocity of B relative to N, in B components [rad/s];
- ``r_BN_N``, ``v_BN_N``: position [m] and velocity [m/s] of the body point B relative to
  the inertial origin N, in N components (B is the centre of mass here: ``r_BcB_B = 0``).

The project uses ``q_wxyz`` with ``R(q)`` mapping body -> inertial, so ``R = [NB] = [BN]^T``,
body rate ``Om`` (same as ``omega_BN_B``), position ``b`` (same as ``r_BN_N``) and the
*body-frame* velocity ``nu = R^T v_BN_N``. The MRPs ``sigma = e tan(theta/4)`` of a rotation
by ``theta`` about ``e`` and the quaternion ``(cos(theta/2), e sin(theta/2))`` describe the
same rotation, so ``q = mrp_to_quat(sigma_BN)`` (``dynamics.quaternion``) with no transpose:
Basilisk's Euler parameters ``beta_BN = MRP2EP(sigma_BN)`` are the project's ``q`` up to sign.

Everything here is numpy only (no Basilisk import); ``CONVERSIONS`` is the table written into
the validation report.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from dynamics.errors import DimensionError
from dynamics.hints import Arr
from dynamics.quaternion import mrp_to_quat, quat_to_mrp, quat_to_rot

__all__ = [
    "CONVERSIONS",
    "Conversion",
    "attitude_error_angle",
    "basilisk_to_ours",
    "ours_to_basilisk",
    "quat_from_sigma_bn",
    "rotations",
    "sigma_bn_from_quat",
]


@dataclass(frozen=True)
class Conversion:
    """One row of the conventions table: a Basilisk quantity and its project counterpart."""

    basilisk: str
    """Basilisk name and meaning."""
    ours: str
    """Project name and meaning."""
    mapping: str
    """Formula from Basilisk to the project."""


#: Every conversion used by the validation cases (written into ``validation.md``).
CONVERSIONS: tuple[Conversion, ...] = (
    Conversion(
        "`sigma_BN` (MRP of B w.r.t. N; DCM `[BN]` maps N to B components; shadow set, "
        "`|sigma| <= 1`)",
        "`q_wxyz` (scalar first, Hamilton, `R(q)` body -> inertial)",
        "`q = mrp_to_quat(sigma_BN) = (1 - |s|^2, 2 s) / (1 + |s|^2)`; "
        "`sigma_BN = quat_to_mrp(q)` (shadow set picked by `w >= 0`)",
    ),
    Conversion(
        "`[BN] = MRP2C(sigma_BN)` (N -> B)",
        "`R = quat_to_rot(q)` (body -> inertial)",
        "`R = [BN]^T = [NB]`",
    ),
    Conversion(
        "`beta_BN = MRP2EP(sigma_BN)` (Euler parameters, scalar first)",
        "`q_wxyz`",
        "`q = +-beta_BN` (same four numbers up to sign; `EP2C(beta) = R(q)^T`)",
    ),
    Conversion(
        "`omega_BN_B` [rad/s] (B w.r.t. N, B components)",
        "`Om` [rad/s] (body w.r.t. inertial, body components)",
        "`Om = omega_BN_B` (identity)",
    ),
    Conversion(
        "`r_BN_N` [m] (hub point B = centre of mass, `r_BcB_B = 0`)",
        "`b` [m] (inertial)",
        "`b = r_BN_N` (identity)",
    ),
    Conversion(
        "`v_BN_N` [m/s] (inertial components)",
        "`nu` [m/s] (body components)",
        "`nu = R^T v_BN_N = [BN] v_BN_N`; `v_BN_N = R nu`",
    ),
    Conversion(
        "`IHubPntBc_B` [kg m^2], `mHub` [kg]",
        "`RigidBodyParams.inertia_kgm2`, `mass_kg`",
        "identity (body frame, about the centre of mass)",
    ),
    Conversion(
        "`gravityGradientTorque_B` [N m] (GravityGradientEffector)",
        "`M_g` (body frame, equations.md §3)",
        "identity: both are `3 mu / r^5 r_B x (J r_B)`, `r_B = [BN] r_BN_N = R^T b`",
    ),
    Conversion(
        "`SphericalHarmonicsGravityModel` `cBar[2][0]` (fully normalised `C20`), "
        "`muBody`, `radEquator`; planet frame = N (no ephemeris message)",
        "`CentralBody(mu, radius, j2)` (unnormalised `J2`)",
        "`cBar[2][0] = -J2 / sqrt(5)`, `muBody = mu`, `radEquator = radius`, `maxDeg = 2`",
    ),
    Conversion(
        "simulation time [ns] (`macros.sec2nano`), recorder `times()`",
        "time [s]",
        "`t = times() * 1e-9`",
    ),
    # Reaction wheels (reactionWheelStateEffector, BalancedWheels) - cases_actuators.
    Conversion(
        "RW `gsHat_B`, `Js`, `Jt = Jg`, `Omega` [rad/s] (wheel relative to the body)",
        "`VscmgUnit.spin_axis0` (locked gimbal, `alpha = 0`), `I_s`, `I_t`, `gamma_dot`",
        "`gsHat_B = beta0`, `Js = I_s`, `Jt = Jg = I_t`, `Omega = gamma_dot`",
    ),
    Conversion(
        "RW `IHubPntBc_B`, `mHub` (balanced wheels carry no mass properties: the hub "
        "inertia is the total one)",
        "`hub_inertia` J_b, gimbal `J_g^G`, rotor `I_s, I_t`, masses `m_g + m_r` at `rho_g`",
        "`IHubPntBc_B = J_b + sum_i [R_gim(0) J_g^G R_gim(0)^T + I_t 1 + (I_s - I_t) b0 b0^T "
        "+ (m_g + m_r)(|rho_g|^2 1 - rho_g rho_g^T)]`, `mHub = total_mass`",
    ),
    Conversion(
        "`ArrayMotorTorqueMsg.motorTorque` [N m] (written at `t_k`, held over `[t_k, t_k+1]`)",
        "`u = tau_rotor` (REACTION_WHEEL mode)",
        "identity (motor torque on the wheel about `gsHat_B`)",
    ),
    # VSCMGs (vscmgStateEffector, vscmgBalancedWheels) - cases_actuators.
    Conversion(
        "VSCMG frame `{gsHat, gtHat, ggHat}` = (spin, transverse, gimbal); "
        "`gs(gamma) = cos(gamma) gs0 + sin(gamma) gt0`",
        "gimbal frame `[g, beta, g x beta]`, `beta(alpha) = cos(alpha) beta0 + sin(alpha) "
        "(g x beta0)`",
        "`gsHat0_B = beta0`, `gtHat0_B = g x beta0`, `ggHat_B = g`; then `gsHat = beta`, "
        "`gtHat = g x beta` at `gamma = alpha`",
    ),
    Conversion(
        "VSCMG `gamma`, `gammaDot` (gimbal angle, rate), `Omega` (wheel relative to gimbal)",
        "`alpha`, `alpha_dot`, `gamma_dot` [rad, rad/s]",
        "identity: `gamma = alpha`, `gammaDot = alpha_dot`, `Omega = gamma_dot`",
    ),
    Conversion(
        "VSCMG `IG1, IG2, IG3` (gimbal, about gs, gt, gg), `IW1, IW2, IW3`, `massG`, "
        "`massW` at `rGB_B` (balanced: W, G, Wc, Gc coincide)",
        "`gimbal_inertia` J_g^G = diag(J_gg, J_bb, J_tt) in `[g, beta, g x beta]`, "
        "`I_s`, `I_t`, `m_g`, `m_r`, `rho_g`, rotor offset `l = 0`",
        "`IG1 = J_bb`, `IG2 = J_tt`, `IG3 = J_gg`, `IW1 = I_s`, `IW2 = IW3 = I_t`, "
        "`massG = m_g`, `massW = m_r`, `rGB_B = rho_g`; hub `IHubPntBc_B = J_b` (no lumping)",
    ),
    Conversion(
        "`VSCMGArrayTorqueMsg.gimbalTorque`, `.wheelTorque` [N m]",
        "`u = [tau_gimbal, tau_rotor]` (VSCMG mode)",
        "identity (gimbal torque about `ggHat`, wheel torque about `gsHat`)",
    ),
    Conversion(
        "spacecraft `totRotEnergy` [J], `totRotAngMomPntC_N` [N m s] (about the system "
        "centre of mass = hub's when `sum m rho_g = 0`)",
        "`VscmgSpacecraft.kinetic_energy` `T`, `momenta` `Pi_inertial = R Pi`",
        "identity",
    ),
)


def _rows(a: ArrayLike, n: int, name: str) -> Arr:
    arr = np.asarray(a, dtype=float)
    if arr.ndim == 1:
        arr = arr.reshape(1, -1)
    if arr.ndim != 2 or arr.shape[1] != n:
        raise DimensionError(f"{name}: expected shape (N, {n}) or ({n},), got {arr.shape}")
    return arr


def rotations(q_wxyz: ArrayLike) -> Arr:
    """Rotation matrices ``R(q)`` (body -> inertial) of (N, 4) quaternions: (N, 3, 3)."""
    q = _rows(q_wxyz, 4, "q_wxyz")
    return np.array([np.asarray(quat_to_rot(qi), dtype=float) for qi in q])


def quat_from_sigma_bn(sigma_bn: ArrayLike) -> Arr:
    """Project quaternions ``q_wxyz`` (body -> inertial) of Basilisk MRPs ``sigma_BN``.

    ``sigma_bn``: shape (3,) or (N, 3); returns (4,) or (N, 4) with ``w >= 0`` when
    ``|sigma| <= 1`` (Basilisk's shadow-set switching keeps it so).
    """
    s = _rows(sigma_bn, 3, "sigma_BN")
    out = np.array([np.asarray(mrp_to_quat(si), dtype=float).reshape(4) for si in s])
    return out[0] if np.ndim(sigma_bn) == 1 else out


def sigma_bn_from_quat(q_wxyz: ArrayLike) -> Arr:
    """Basilisk MRPs ``sigma_BN`` (shadow set, ``|sigma| <= 1``) of project quaternions."""
    q = _rows(q_wxyz, 4, "q_wxyz")
    out = np.array([np.asarray(quat_to_mrp(qi), dtype=float).reshape(3) for qi in q])
    return out[0] if np.ndim(q_wxyz) == 1 else out


def basilisk_to_ours(
    sigma_bn: ArrayLike, omega_bn_b: ArrayLike, r_bn_n: ArrayLike, v_bn_n: ArrayLike
) -> Arr:
    """Stack Basilisk hub states into project quaternion-layout states ``[b, q, nu, Om]``.

    Inputs are (N, 3) arrays (or 3-vectors) of ``sigma_BN``, ``omega_BN_B`` [rad/s],
    ``r_BN_N`` [m], ``v_BN_N`` [m/s]; returns (N, 13) (or (13,)) in the layout of
    ``RigidBody6DOF(attitude='quaternion')``: ``b = r_BN_N``, ``q = mrp_to_quat(sigma_BN)``,
    ``nu = R(q)^T v_BN_N``, ``Om = omega_BN_B``.
    """
    single = np.ndim(sigma_bn) == 1
    s = _rows(sigma_bn, 3, "sigma_BN")
    w = _rows(omega_bn_b, 3, "omega_BN_B")
    r = _rows(r_bn_n, 3, "r_BN_N")
    v = _rows(v_bn_n, 3, "v_BN_N")
    if not (len(s) == len(w) == len(r) == len(v)):
        raise DimensionError(
            f"basilisk_to_ours: row counts differ (sigma {len(s)}, omega {len(w)}, "
            f"r {len(r)}, v {len(v)})"
        )
    q = _rows(quat_from_sigma_bn(s), 4, "q")
    nu = np.einsum("nji,nj->ni", rotations(q), v)
    X = np.hstack([r, q, nu, w])
    return X[0] if single else X


def ours_to_basilisk(X: ArrayLike) -> tuple[Arr, Arr, Arr, Arr]:
    """Inverse of :func:`basilisk_to_ours`: ``(sigma_BN, omega_BN_B, r_BN_N, v_BN_N)``.

    ``X``: (13,) or (N, 13) quaternion-layout states ``[b, q, nu, Om]``.
    """
    single = np.ndim(X) == 1
    x = _rows(X, 13, "X")
    q = x[:, 3:7]
    sigma = _rows(sigma_bn_from_quat(q), 3, "sigma")
    v = np.einsum("nij,nj->ni", rotations(q), x[:, 7:10])
    out = (sigma, x[:, 10:13].copy(), x[:, 0:3].copy(), v)
    if single:
        return out[0][0], out[1][0], out[2][0], out[3][0]
    return out


def attitude_error_angle(q_a: ArrayLike, q_b: ArrayLike) -> Arr:
    """Rotation angle [rad] of ``R(q_a)^T R(q_b)``, per row (sign of either ``q`` ignored).

    ``theta = 2 atan2(|v|, |w|)`` of ``q_a* (x) q_b``: frame-independent, in [0, pi], and
    accurate near 0 (unlike ``acos`` of a trace).
    """
    a = _rows(q_a, 4, "q_a")
    b = _rows(q_b, 4, "q_b")
    if len(a) != len(b):
        raise DimensionError(f"attitude_error_angle: {len(a)} vs {len(b)} quaternions")
    a = a / np.linalg.norm(a, axis=1, keepdims=True)
    b = b / np.linalg.norm(b, axis=1, keepdims=True)
    # q_a* (x) q_b: scalar part a.b, vector part a_w b_v - b_w a_v - a_v x b_v.
    w = np.sum(a * b, axis=1)
    v = a[:, :1] * b[:, 1:] - b[:, :1] * a[:, 1:] - np.cross(a[:, 1:], b[:, 1:])
    ang = 2.0 * np.arctan2(np.linalg.norm(v, axis=1), np.abs(w))
    return ang[0] if np.ndim(q_a) == 1 and np.ndim(q_b) == 1 else ang
