"""Gravity models: point mass, J2, full-body (second-order) potential, n-body point masses.

All functions are symbolic-first: they accept CasADi ``SX``/``MX`` expressions and also
numeric ``DM``/numpy inputs (CasADi converts them; numeric inputs return ``DM``). Vectors
are 3x1 columns in the Earth-centred inertial frame unless a name says ``_body``.
Equations: equations.md §3 (thesis eqs. 3-6 and 49; lecture eq. 20).

Sign convention: ``V`` is the gravitational *potential energy* (negative near the body);
forces are ``F = -dV/db``.

The full-body force and gravity-gradient moment are obtained by automatic differentiation
of the potential ``V(b, R)`` (``full_body_force_moment``); the closed forms are provided
for cross-checking and for users who want them (``gravity_gradient_moment_closed_form``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import casadi as ca
import numpy as np

from dynamics.errors import DimensionError, ModelParameterError
from dynamics.hints import ParseableEnum
from dynamics.so3 import vee
from dynamics.validation import check_inertia, check_nonnegative, check_positive

#: Newtonian constant of gravitation [m^3 kg^-1 s^-2] (CODATA 2018).
GRAVITATIONAL_CONSTANT = 6.67430e-11

#: Anything CasADi accepts as a 3x1 column or 3x3 matrix: SX, MX, DM, numpy, sequences.
Expr = Any


@dataclass(frozen=True)
class CentralBody:
    """A central attracting body (point mass with a J2 zonal term).

    Attributes:
        mu: gravitational parameter ``G M`` [m^3/s^2], > 0.
        radius: equatorial reference radius ``Re`` of the J2 term [m], > 0.
        j2: second zonal harmonic ``J2`` (unnormalised) [-], >= 0.
        name: human-readable name.
    """

    mu: float
    radius: float
    j2: float = 0.0
    name: str = "central body"

    def __post_init__(self) -> None:
        object.__setattr__(self, "mu", check_positive(self.mu, "CentralBody.mu", "m^3/s^2"))
        object.__setattr__(self, "radius", check_positive(self.radius, "CentralBody.radius", "m"))
        object.__setattr__(self, "j2", check_nonnegative(self.j2, "CentralBody.j2"))

    def mean_motion(self, semi_major_axis_m: float) -> float:
        """Keplerian mean motion ``n = sqrt(mu / a^3)`` [rad/s] for ``a`` [m]."""
        a = check_positive(semi_major_axis_m, "semi_major_axis_m", "m")
        return math.sqrt(self.mu / a**3)


#: Earth, WGS-84/EGM values (equations.md §3).
EARTH = CentralBody(mu=3.986004418e14, radius=6378137.0, j2=1.08262668e-3, name="Earth")


class GravityModel(
    ParseableEnum, error=ModelParameterError, label="gravity",
    invalid="{label} = {value!r} is not a gravity model",
):
    """Which gravity acts on a rigid body (equations.md §3).

    - ``NONE``: no gravity (free rigid body).
    - ``POINT_MASS``: ``F = -mu m b / r^3`` on the centre of mass, no moment.
    - ``J2``: point mass plus the J2 zonal acceleration on the centre of mass, no moment.
    - ``FULL_BODY``: second-order (MacCullagh) potential: attitude-dependent force and the
      gravity-gradient moment, both by automatic differentiation of ``V(b, R)``.
    - ``FULL_BODY_J2``: ``FULL_BODY`` plus the J2 acceleration on the centre of mass
      (the J2 contribution to the moment is neglected).
    """

    NONE = "none"
    POINT_MASS = "point_mass"
    J2 = "j2"
    FULL_BODY = "full_body"
    FULL_BODY_J2 = "full_body_j2"

    @property
    def has_moment(self) -> bool:
        """True when the model produces a gravity-gradient moment."""
        return self in (GravityModel.FULL_BODY, GravityModel.FULL_BODY_J2)

    @property
    def has_j2(self) -> bool:
        """True when the J2 zonal acceleration is included."""
        return self in (GravityModel.J2, GravityModel.FULL_BODY_J2)


def _col3(v: Expr, name: str) -> Expr:
    """Return ``v`` as a 3x1 CasADi column (numpy/sequences become DM)."""
    if isinstance(v, (ca.SX, ca.MX, ca.DM)):
        out = v
    else:
        out = ca.DM(np.asarray(v, dtype=float).reshape(-1))
    if out.numel() != 3:
        raise DimensionError(f"{name}: expected 3 entries, got shape {out.shape}")
    return ca.reshape(out, 3, 1)


def _mat3(M: Expr, name: str) -> Expr:
    if isinstance(M, (ca.SX, ca.MX, ca.DM)):
        out = M
    else:
        out = ca.DM(np.asarray(M, dtype=float))
    if out.shape != (3, 3):
        raise DimensionError(f"{name}: expected shape (3, 3), got {out.shape}")
    return out


# --------------------------------------------------------------------------- point mass


def point_mass_potential(b: Expr, mu: Expr, m: Expr = 1.0) -> Expr:
    """Point-mass potential energy ``V = -mu m / r`` [J] (per unit mass if ``m = 1``).

    Args:
        b: position of the attracted point relative to the body centre [m], inertial.
        mu: gravitational parameter [m^3/s^2].
        m: mass of the attracted body [kg].
    """
    bb = _col3(b, "b")
    return -mu * m / ca.norm_2(bb)


def point_mass_acceleration(b: Expr, mu: Expr) -> Expr:
    """Point-mass acceleration ``a = -mu b / r^3`` [m/s^2], inertial (equations.md §3)."""
    bb = _col3(b, "b")
    r = ca.norm_2(bb)
    return -mu * bb / r**3


# --------------------------------------------------------------------------- J2


def j2_potential(b: Expr, body: CentralBody = EARTH, m: Expr = 1.0) -> Expr:
    """J2 perturbation of the potential energy [J] (per unit mass if ``m = 1``).

    ``V_J2 = (mu J2 Re^2 / (2 r^3)) (3 z^2 / r^2 - 1) m`` in an Earth-centred inertial frame
    with ``z`` on the spin axis; the full zonal potential is ``point_mass_potential + V_J2``.
    Its negative gradient is ``j2_acceleration`` (equations.md §3).
    """
    bb = _col3(b, "b")
    r2 = ca.dot(bb, bb)
    r = ca.sqrt(r2)
    z = bb[2]
    return m * body.mu * body.j2 * body.radius**2 / (2.0 * r**3) * (3.0 * z**2 / r2 - 1.0)


def j2_acceleration(b: Expr, body: CentralBody = EARTH) -> Expr:
    """J2 perturbing acceleration [m/s^2], inertial, closed form of equations.md §3.

    ``a_J2 = -(3/2) J2 mu Re^2 / r^5 [x(1 - 5z^2/r^2), y(1 - 5z^2/r^2), z(3 - 5z^2/r^2)]``.
    Does not include the point-mass term (add ``point_mass_acceleration``).
    """
    bb = _col3(b, "b")
    r2 = ca.dot(bb, bb)
    r = ca.sqrt(r2)
    x, y, z = bb[0], bb[1], bb[2]
    k = -1.5 * body.j2 * body.mu * body.radius**2 / r**5
    s = 5.0 * z**2 / r2
    return k * ca.vertcat(x * (1.0 - s), y * (1.0 - s), z * (3.0 - s))


# --------------------------------------------------------------------------- full body


def full_body_potential(b: Expr, R: Expr, m: Expr, J: Expr, mu: Expr) -> Expr:
    """Second-order (MacCullagh) potential energy of a rigid body [J] (equations.md §3).

    ``V(b, R) = -mu m / r - (mu / (2 r^3)) (tr J - 3 e_b^T J e_b)``, ``e_b = R^T b / r``.

    Args:
        b: centre-of-mass position [m], inertial, relative to the attracting centre.
        R: attitude, rotation body -> inertial (3x3).
        m: mass [kg].
        J: inertia about the centre of mass [kg m^2], body frame (3x3).
        mu: gravitational parameter [m^3/s^2].
    """
    bb = _col3(b, "b")
    RR = _mat3(R, "R")
    JJ = _mat3(J, "J")
    r = ca.norm_2(bb)
    e_b = ca.mtimes(RR.T, bb) / r
    quad = ca.mtimes([e_b.T, JJ, e_b])
    return -mu * m / r - mu / (2.0 * r**3) * (ca.trace(JJ) - 3.0 * quad)


def _split_potential(b: Expr, c: Expr, m: Expr, J: Expr, mu: Expr) -> Expr:
    """``V~(b, c) = -mu m/|b| - mu/(2|b|^3) (tr J - 3 c^T J c/|b|^2)``; ``V = V~(b, R^T b)``."""
    r = ca.norm_2(b)
    quad = ca.mtimes([c.T, J, c])
    return -mu * m / r - mu / (2.0 * r**3) * (ca.trace(J) - 3.0 * quad / r**2)


@lru_cache(maxsize=1)
def _full_body_partials() -> ca.Function:
    """SX Function (b, c, m, J, mu) -> (dV~/db, dV~/dc, V~) of ``_split_potential`` (AD)."""
    b = ca.SX.sym("b", 3)
    c = ca.SX.sym("c", 3)
    m = ca.SX.sym("m")
    J = ca.SX.sym("J", 3, 3)
    mu = ca.SX.sym("mu")
    V = _split_potential(b, c, m, J, mu)
    return ca.Function(
        "full_body_gravity_partials",
        [b, c, m, J, mu],
        [ca.gradient(V, b), ca.gradient(V, c), V],
        ["b", "c", "m", "J", "mu"],
        ["dV_db", "dV_dc", "V"],
    )


def full_body_gravity_body_frame(
    b: Expr, R: Expr, m: Expr, J: Expr, mu: Expr
) -> tuple[Expr, Expr, Expr]:
    """``(F_body [N], M_body [N m], V [J])`` of the full-body potential, by AD.

    Differentiates ``V(b, R) = V~(b, c)``, ``c = R^T b`` (``V~`` holds the attitude-free
    ``r = |b|`` and the body-frame position ``c`` apart), with the chain rule applied exactly:

    - ``dV/db = dV~/db + R dV~/dc``, so ``F_body = -R^T dV/db = -(R^T dV~/db + dV~/dc)``;
    - ``[dV/dR]_ij = b_i [dV~/dc]_j``, i.e. ``dV/dR = b (dV~/dc)^T``, so thesis eq. 49,
      ``M = vee((dV/dR)^T R - R^T dV/dR) = vee(g c^T - c g^T)``, is ``M = c x g`` with
      ``g = dV~/dc`` (because ``(c x g)^ = g c^T - c g^T``).

    Only ``dV~/db`` and ``dV~/dc`` come from AD; this is the same derivative as the literal
    ``full_body_force_moment_eq49`` (tested equal) but cheaper: in the quaternion 6-DOF
    ODE 326 instead of 451 SX instructions, its Jacobian 1640 instead of 2927. (Do not
    fold ``r = |c|`` into ``V~``: ``c x dV~/dc`` would then cancel the point-mass gradient,
    ~1e3 N times 7e6 m, down to a ~1e-6 N m moment and lose all digits.) Works on
    SX/MX/numeric inputs; ``m``, ``J``, ``mu`` may be symbolic.
    """
    bb = _col3(b, "b")
    RR = _mat3(R, "R")
    c = ca.mtimes(RR.T, bb)
    dVdb, g, V = _full_body_partials()(bb, c, m, _mat3(J, "J"), mu)
    return -(ca.mtimes(RR.T, dVdb) + g), ca.cross(c, g), V


def full_body_force_moment(b: Expr, R: Expr, m: Expr, J: Expr, mu: Expr) -> tuple[Expr, Expr, Expr]:
    """Force, gravity-gradient moment and potential of the full-body potential, by AD.

    Returns ``(F_inertial [N], M_body [N m], V [J])`` where ``F = -dV/db`` is in the
    inertial frame (rotate with ``R^T`` for the body frame) and ``M`` is the moment about
    the centre of mass in the body frame (thesis eq. 49, equations.md §3); computed as in
    ``full_body_gravity_body_frame``. Accepts symbolic (SX/MX) or numeric inputs; ``m``,
    ``J`` and ``mu`` may be symbolic too.
    """
    bb = _col3(b, "b")
    RR = _mat3(R, "R")
    c = ca.mtimes(RR.T, bb)
    dVdb, g, V = _full_body_partials()(bb, c, m, _mat3(J, "J"), mu)
    return -(dVdb + ca.mtimes(RR, g)), ca.cross(c, g), V


@lru_cache(maxsize=1)
def _full_body_eq49() -> ca.Function:
    """SX Function (b, R, m, J, mu) -> (F_inertial, M_body, V), literal thesis eq. 49.

    ``F = -dV/db``; ``M = vee((dV/dR)^T R - R^T dV/dR)`` with ``[dV/dR]_ij = dV/dR_ij``
    (thesis eq. 49 with the sign of equations.md §3: for ``R -> R exp(eta^)`` the first
    variation is ``dV = tr((dV/dR)^T R eta^) = -vee((dV/dR)^T R - R^T dV/dR) . eta``, and
    the moment is the ``M`` with ``dV = -M . eta``).
    """
    b = ca.SX.sym("b", 3)
    R = ca.SX.sym("R", 3, 3)
    m = ca.SX.sym("m")
    J = ca.SX.sym("J", 3, 3)
    mu = ca.SX.sym("mu")
    V = full_body_potential(b, R, m, J, mu)
    F = -ca.gradient(V, b)
    dVdR = ca.reshape(ca.gradient(V, ca.vec(R)), 3, 3)  # vec/reshape are both column-major
    M = vee(ca.mtimes(dVdR.T, R) - ca.mtimes(R.T, dVdR))
    return ca.Function(
        "full_body_gravity_eq49",
        [b, R, m, J, mu],
        [F, M, V],
        ["b", "R", "m", "J", "mu"],
        ["F_inertial", "M_body", "V"],
    )


def full_body_force_moment_eq49(
    b: Expr, R: Expr, m: Expr, J: Expr, mu: Expr
) -> tuple[Expr, Expr, Expr]:
    """``(F_inertial, M_body, V)`` by AD of ``V(b, R)`` in all 12 entries of ``(b, R)``.

    The literal form of thesis eq. 49 (``M = vee((dV/dR)^T R - R^T dV/dR)``, sign of
    equations.md §3); kept as the reference for ``full_body_force_moment``, which computes
    the same derivative more cheaply. Prefer that one inside models.
    """
    out = _full_body_eq49()(_col3(b, "b"), _mat3(R, "R"), m, _mat3(J, "J"), mu)
    return out[0], out[1], out[2]


def gravity_gradient_moment_closed_form(b: Expr, R: Expr, J: Expr, mu: Expr) -> Expr:
    """Gravity-gradient moment ``M_g = (3 mu / r^3) e_b x (J e_b)`` [N m], body frame.

    ``e_b = R^T b / r`` is the unit vector to the body's centre of mass from the attracting
    centre, in body axes (equations.md §3). Equal to the moment of
    ``full_body_force_moment`` (tested).
    """
    bb = _col3(b, "b")
    RR = _mat3(R, "R")
    JJ = _mat3(J, "J")
    r = ca.norm_2(bb)
    e_b = ca.mtimes(RR.T, bb) / r
    return 3.0 * mu / r**3 * ca.cross(e_b, ca.mtimes(JJ, e_b))


def full_body_gravity_function(body: CentralBody, m: float, J: Any) -> ca.Function:
    """CasADi Function of the full-body gravity of a rigid body of mass ``m``, inertia ``J``.

    ``gravity(b[3], R[3x3]) -> (F_inertial[3] N, F_body[3] N, M_body[3] N m, V J)``:
    force ``-dV/db`` in the inertial and the body frame, gravity-gradient moment about the
    centre of mass in the body frame, and the potential energy (equations.md §3, by AD).
    ``R`` maps body -> inertial. Built from SX.
    """
    mass = check_positive(m, "m", "kg")
    JJ = check_inertia(J, "J")
    b = ca.SX.sym("b", 3)
    R = ca.SX.sym("R", 3, 3)
    F, M, V = full_body_force_moment(b, R, mass, ca.DM(JJ), body.mu)
    return ca.Function(
        "gravity",
        [b, R],
        [F, ca.mtimes(R.T, F), M, V],
        ["b", "R"],
        ["F_inertial", "F_body", "M_body", "V"],
    )


def point_mass_gravity_function(
    body: CentralBody, m: float, include_j2: bool = False
) -> ca.Function:
    """CasADi Function ``gravity(b[3], R[3x3]) -> (F_inertial, F_body, M_body, V)``.

    Point-mass (optionally plus J2) gravity on the centre of mass of a body of mass ``m``
    [kg]: same signature as ``full_body_gravity_function`` with ``M_body = 0``.
    """
    mass = check_positive(m, "m", "kg")
    b = ca.SX.sym("b", 3)
    R = ca.SX.sym("R", 3, 3)
    a = point_mass_acceleration(b, body.mu)
    V = point_mass_potential(b, body.mu, mass)
    if include_j2:
        a = a + j2_acceleration(b, body)
        V = V + j2_potential(b, body, mass)
    F = mass * a
    return ca.Function(
        "gravity",
        [b, R],
        [F, ca.mtimes(R.T, F), ca.SX.zeros(3), V],
        ["b", "R"],
        ["F_inertial", "F_body", "M_body", "V"],
    )


# --------------------------------------------------------------------------- n-body


def _attractors(positions: Expr, gms: Any) -> tuple[Expr, list[Expr]]:
    if isinstance(positions, (ca.SX, ca.MX, ca.DM)):
        P = positions
    else:
        P = ca.DM(np.asarray(positions, dtype=float).reshape(-1, 3).T)
    if P.size1() != 3:
        raise DimensionError(f"positions: expected 3 rows (one column per body), got {P.shape}")
    if isinstance(gms, (ca.SX, ca.MX, ca.DM)):
        gm_list = [gms[i] for i in range(gms.numel())]
    else:
        gm_list = list(np.atleast_1d(np.asarray(gms, dtype=float)))
    if len(gm_list) != P.size2():
        raise DimensionError(
            f"gms: expected {P.size2()} gravitational parameters (one per position), "
            f"got {len(gm_list)}"
        )
    return P, gm_list


def n_body_acceleration(r: Expr, positions: Expr, gms: Any) -> Expr:
    """Point-mass acceleration of ``n`` attracting bodies [m/s^2] (lecture eq. 20).

    ``a = sum_i G m_i (r_i - r) / |r_i - r|^3``.

    Args:
        r: position of the attracted point [m], inertial.
        positions: positions ``r_i`` of the attractors [m], inertial: a 3xn matrix (one
            column per body, symbolic allowed) or a sequence of n 3-vectors.
        gms: the n gravitational parameters ``G m_i`` [m^3/s^2] (numbers or symbols).
    """
    rr = _col3(r, "r")
    P, gm_list = _attractors(positions, gms)
    acc: Expr = ca.DM.zeros(3, 1)
    for i, gm in enumerate(gm_list):
        d = P[:, i] - rr
        acc = acc + gm * d / ca.norm_2(d) ** 3
    return acc


def n_body_potential(r: Expr, positions: Expr, gms: Any, m: Expr = 1.0) -> Expr:
    """Potential energy ``V = -sum_i G m_i m / |r_i - r|`` [J] of ``n_body_acceleration``."""
    rr = _col3(r, "r")
    P, gm_list = _attractors(positions, gms)
    V: Expr = 0.0
    for i, gm in enumerate(gm_list):
        V = V - gm * m / ca.norm_2(P[:, i] - rr)
    return V
