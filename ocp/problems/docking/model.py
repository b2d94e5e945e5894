"""Symbolic 6-DOF model of a chaser docking to an uncontrolled, tumbling target.

Frames (equations.md §0): everything is expressed in the target's LVLH frame ``L``
(``x`` radial outward, ``y`` along-track, ``z`` orbit normal), whose origin is the target's
centre of mass and which rotates w.r.t. inertial space at ``w_L = [0, 0, theta']``
(``theta'`` = ``n`` on a circular orbit, the true-anomaly rate on an eccentric one).

State (``STATE_LAYOUT``; ``nu`` only for an eccentric orbit):

=========  ====  ====================================================================
``rho``     3    chaser centre of mass relative to the target's, LVLH [m]
``v``       3    ``rho'`` as seen in the rotating LVLH frame, LVLH [m/s]
``q_c``     4    chaser attitude, chaser body -> LVLH, scalar first
``Om_c``    3    chaser angular velocity w.r.t. INERTIAL space, chaser body [rad/s]
``q_t``     4    target attitude, target body -> LVLH
``Om_t``    3    target angular velocity w.r.t. inertial space, target body [rad/s]
``nu``      1    target true anomaly [rad] (eccentric orbit only)
=========  ====  ====================================================================

Attitudes are relative to LVLH but rates are inertial, so the Euler equations keep their
inertial form (equations.md §2, thesis eq. 4): with ``R = R(q)`` (body -> LVLH) and the
inertial attitude ``C(t) R`` (``C`` LVLH -> inertial, ``C' = C w_L^``),
``(C R)' = C R Om^`` gives

    R' = R (Om - R^T w_L)^        i.e.  q' = 1/2 q (x) (0, Om - R^T w_L)
    J Om' = (J Om) x Om + tau + M_gg

for both bodies (the target has ``tau = 0``: torque-free tumble, optionally with the
gravity-gradient moment ``M_gg = 3 mu / r^3 e x (J e)``, ``e`` the body-frame unit vector
from the Earth's centre, equations.md §3). Translation is the exact two-body relative motion
(:mod:`dynamics.relative_nonlinear`, default) or Clohessy-Wiltshire (:mod:`dynamics.cw`),
driven by the BODY-FIXED thrust ``F`` (chaser body axes [N]):

    rho'' = a_rel(rho, rho', orbit) + R_c F / m_c          (attitude and translation coupled)

Control ``u = [F (3) N, tau (3) N m]``, both in chaser body axes.

Docking geometry (the convention of ``guidance.plant.ports``): a port is fixed in its body
at ``r`` [m] from the centre of mass, with unit outward axis ``a`` and unit roll reference
``e ⟂ a``. Docked means, with port positions ``P_c = rho + R_c r_c``, ``P_t = R_t r_t``:

    P_c = P_t,  P_c' = P_t',  R_c a_c = -R_t a_t,  R_c e_c = R_t e_t,  R_c Om_c = R_t Om_t

The two attitude conditions together fix ``R_t^T R_c = R*`` with
``R* = [-a_t, e_t, -a_t x e_t] [a_c, e_c, a_c x e_c]^T``; the NLP uses the three
components of the vector part of ``q*^-1 (x) q_t^-1 (x) q_c`` (zero iff docked; no
redundant equations).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from dynamics.cw import ClohessyWiltshire
from dynamics.gravity import gravity_gradient_moment_closed_form
from dynamics.hints import Arr, ParseableEnum
from dynamics.quaternion import quat_conj, quat_kinematics, quat_mul, quat_to_rot, rot_to_quat
from dynamics.relative_nonlinear import EllipticRelativeMotion, relative_acceleration
from dynamics.rigid_body import RigidBodyParams
from dynamics.validation import check_inertia, check_positive
from ocp.errors import OcpDefinitionError

#: (name, size) of the state blocks of a circular-orbit model (module docstring).
STATE_LAYOUT: tuple[tuple[str, int], ...] = (
    ("rho", 3), ("v", 3), ("q_c", 4), ("Om_c", 3), ("q_t", 4), ("Om_t", 3),
)  # fmt: skip

#: Control names: body-fixed thrust [N] and torque [N m].
CONTROL_NAMES: tuple[str, ...] = ("Fx", "Fy", "Fz", "tau_x", "tau_y", "tau_z")


class RatesFrame(ParseableEnum, error=OcpDefinitionError, label="rates_frame"):
    """What a body rate given at ``t = 0`` is relative to (its components: body axes)."""

    INERTIAL = "inertial"  #: w.r.t. inertial space (the state's own rates)
    LVLH = "lvlh"  #: w.r.t. the rotating LVLH frame of the target


@dataclass(frozen=True, eq=False)
class PrescribedTarget:
    """A target whose motion is prescribed (uncontrolled, propagated torque-free): only its
    inertia enters the OCP; its mass is optional (the closed loop's truth plant needs it).

    Attributes:
        inertia_kgm2: inertia about the centre of mass, body axes [kg m^2] (3 principal
            moments or a 3x3 matrix).
        mass_kg: mass [kg], or ``None``.
        name: used in messages.
    """

    inertia_kgm2: Any
    mass_kg: float | None = None
    name: str = "target"

    def __post_init__(self) -> None:
        J = check_inertia(self.inertia_kgm2, f"{self.name}: inertia_kgm2").copy()
        J.setflags(write=False)
        object.__setattr__(self, "inertia_kgm2", J)
        if self.mass_kg is not None:
            object.__setattr__(self, "mass_kg",
                               check_positive(self.mass_kg, f"{self.name}: mass_kg", "kg"))

    @property
    def inertia_inv(self) -> Arr:
        """Inverse of the inertia matrix [1/(kg m^2)]."""
        return np.asarray(np.linalg.inv(self.inertia_kgm2), dtype=float)


class RelativeMotionModel(ParseableEnum, error=OcpDefinitionError, label="DockingSpec.model"):
    """Translational model of the chaser relative to the target."""

    NONLINEAR = "nonlinear"  #: exact two-body relative motion (circular or eccentric)
    CW = "cw"  #: Clohessy-Wiltshire (circular orbit only)


def docked_relative_rotation(a_c: Arr, e_c: Arr, a_t: Arr, e_t: Arr) -> Arr:
    """``R* = R_t^T R_c`` when docked: ``R* a_c = -a_t``, ``R* e_c = e_t`` (module docstring)."""
    Bt = np.column_stack([-a_t, e_t, np.cross(-a_t, e_t)])
    Bc = np.column_stack([a_c, e_c, np.cross(a_c, e_c)])
    return Bt @ Bc.T


@dataclass(frozen=True, eq=False)
class DockingModel:
    """The symbolic chaser/target model (module docstring). All values SI.

    Attributes:
        semi_major_axis_m: target orbit semi-major axis (= radius when circular) [m].
        eccentricity: target orbit eccentricity in [0, 1).
        mu: gravitational parameter [m^3/s^2].
        chaser, target: mass properties (body frames).
        chaser_port, target_port: ``(position [m], axis, roll_reference)`` in body axes.
        translation: relative-motion model.
        target_gravity_gradient, chaser_gravity_gradient: include ``M_gg`` on that body.
        attitude_frame_rotation: ``True`` (exact): body rates are inertial and the attitude
            kinematics subtract the LVLH rotation ``w_L``. ``False``: both attitudes move
            as if LVLH were inertial (``q' = q (x) (0, Om) / 2``, body rates relative to
            LVLH), the approximation of Michael, Chudej, Gerdts & Pannek (IFAC ACA 2013)
            and of ASSET's ``OptimalDocking`` example, fair when the approach is short
            against the orbital period (the translation keeps its model either way).
    """

    semi_major_axis_m: float
    eccentricity: float
    mu: float
    chaser: RigidBodyParams
    target: RigidBodyParams | PrescribedTarget
    chaser_port: tuple[Arr, Arr, Arr]
    target_port: tuple[Arr, Arr, Arr]
    translation: RelativeMotionModel = RelativeMotionModel.NONLINEAR
    target_gravity_gradient: bool = False
    chaser_gravity_gradient: bool = False
    attitude_frame_rotation: bool = True

    # ------------------------------------------------------------------ layout
    @property
    def eccentric(self) -> bool:
        """Whether the state carries the target's true anomaly (``e > 0``)."""
        return self.eccentricity > 0.0

    @property
    def state_layout(self) -> tuple[tuple[str, int], ...]:
        """(name, size) of the state blocks."""
        return STATE_LAYOUT + ((("nu", 1),) if self.eccentric else ())

    @property
    def slices(self) -> dict[str, slice]:
        """Slice of each state block."""
        out, k = {}, 0
        for name, n in self.state_layout:
            out[name] = slice(k, k + n)
            k += n
        return out

    @property
    def nx(self) -> int:
        """State dimension (20, or 21 with the true anomaly)."""
        return sum(n for _, n in self.state_layout)

    @property
    def state_names(self) -> tuple[str, ...]:
        """One name per state component."""
        names: list[str] = []
        for name, n in self.state_layout:
            names += [name] if n == 1 else [f"{name}{i}" for i in range(n)]
        return tuple(names)

    @property
    def mean_motion(self) -> float:
        """Mean motion ``sqrt(mu / a^3)`` [rad/s]."""
        return math.sqrt(self.mu / self.semi_major_axis_m**3)

    @cached_property
    def docked_rotation(self) -> Arr:
        """``R* = R_t^T R_c`` at docking (3x3)."""
        _, a_c, e_c = self.chaser_port
        _, a_t, e_t = self.target_port
        return docked_relative_rotation(a_c, e_c, a_t, e_t)

    @cached_property
    def docked_quaternion(self) -> Arr:
        """``q*`` with ``R(q*) = R*`` (``w >= 0``)."""
        return np.asarray(rot_to_quat(self.docked_rotation), dtype=float).reshape(4)

    # ------------------------------------------------------------------ pieces
    def split(self, x: ca.SX) -> dict[str, ca.SX]:
        """The named state blocks of ``x``."""
        return {name: x[sl] for name, sl in self.slices.items()}

    def _orbit(self, s: dict[str, ca.SX]) -> tuple[ca.SX | float, ca.SX | float, ca.SX | float]:
        """``(r_t, theta', theta'')`` of the target orbit."""
        if self.eccentric:
            ell = EllipticRelativeMotion(self.semi_major_axis_m, self.eccentricity, self.mu)
            r_t, _, nu_dot, nu_ddot = ell.target_motion()(s["nu"])
            return r_t, nu_dot, nu_ddot
        return self.semi_major_axis_m, self.mean_motion, 0.0

    def ode(self) -> ca.Function:
        """``ode(x, u, p) -> xdot`` (module docstring); ``p`` is empty."""
        x = ca.SX.sym("x", self.nx)
        u = ca.SX.sym("u", 6)
        p = ca.SX.sym("p", 0)
        mass, Jc, Jc_inv, Jt, Jt_inv = self._body_matrices()
        xdot = self._xdot(x, u, float(mass), ca.DM(Jc), ca.DM(Jc_inv), ca.DM(Jt), ca.DM(Jt_inv))
        return ca.Function("docking_ode", [x, u, p], [xdot], ["x", "u", "p"], ["xdot"])

    def body_parameters(self) -> Arr:
        """The numbers of :meth:`parametric_ode`'s ``p``: the chaser's mass [kg], then the
        structural nonzeros of ``J_c``, ``J_c^-1``, ``J_t``, ``J_t^-1`` [kg m^2, 1/(kg m^2)]
        (column-major; a diagonal inertia has 3 each)."""
        parts = [np.array([self.chaser.mass_kg])]
        for M in self._body_matrices()[1:]:
            A = np.asarray(M, dtype=float)
            parts.append(A.T[_pattern(A).T])  # column-major, as parametric_ode reads them
        return np.concatenate(parts)

    def parametric_ode(self) -> ca.Function:
        """``ode(x, u, p) -> xdot`` with the rigid-body numbers in ``p``
        (:meth:`body_parameters`), not in the graph: an OCP that feeds them as a parameter
        keeps its (compiled) stage when the mass or an inertia value changes. The sparsity
        of each inertia (diagonal or full) is structure and stays in the graph."""
        x = ca.SX.sym("x", self.nx)
        u = ca.SX.sym("u", 6)
        mats = self._body_matrices()
        sizes = [int(np.count_nonzero(_pattern(M))) for M in mats[1:]]
        p = ca.SX.sym("p", 1 + sum(sizes))
        sym: list[ca.SX] = []
        off = 1
        for M, n in zip(mats[1:], sizes, strict=True):
            rows, cols = np.nonzero(_pattern(M).T)  # column-major order of the nonzeros
            S = ca.SX.zeros(3, 3)
            for k, (c, r) in enumerate(zip(rows, cols, strict=True)):
                S[int(r), int(c)] = p[off + k]
            sym.append(S)
            off += n
        xdot = self._xdot(x, u, p[0], *sym)
        return ca.Function("docking_ode_p", [x, u, p], [xdot], ["x", "u", "p"], ["xdot"])

    def _body_matrices(self) -> tuple[float, Arr, Arr, Arr, Arr]:
        return (self.chaser.mass_kg, self.chaser.inertia_kgm2, self.chaser.inertia_inv,
                self.target.inertia_kgm2, self.target.inertia_inv)  # fmt: skip

    def _xdot(self, x: ca.SX, u: ca.SX, mass: ca.SX | float, Jc: ca.SX | ca.DM,
              Jc_inv: ca.SX | ca.DM, Jt: ca.SX | ca.DM, Jt_inv: ca.SX | ca.DM) -> ca.SX:
        """The state derivative (module docstring) for the given body numbers."""
        s = self.split(x)
        r_t, th_dot, th_ddot = self._orbit(s)
        w_L = self._frame_rate(s)
        Rc = quat_to_rot(s["q_c"])
        Rt = quat_to_rot(s["q_t"])
        F, tau = u[0:3], u[3:6]
        if self.translation is RelativeMotionModel.CW:
            cw = ClohessyWiltshire(self.mean_motion)
            acc = ca.mtimes(ca.DM(cw.A[3:6, :]), ca.vertcat(s["rho"], s["v"]))
        else:
            acc = relative_acceleration(s["rho"], s["v"], r_t, th_dot, th_ddot, self.mu)
        acc = acc + ca.mtimes(Rc, F) / mass
        Om_c, Om_t = s["Om_c"], s["Om_t"]
        M_c = tau
        M_t = ca.SX.zeros(3)
        if self.chaser_gravity_gradient:
            b_c = ca.vertcat(r_t, 0, 0) + s["rho"]
            M_c = M_c + gravity_gradient_moment_closed_form(b_c, Rc, Jc, self.mu)
        if self.target_gravity_gradient:
            b_t = ca.vertcat(r_t, 0, 0)
            M_t = M_t + gravity_gradient_moment_closed_form(b_t, Rt, Jt, self.mu)
        dOm_c = ca.mtimes(Jc_inv, ca.cross(ca.mtimes(Jc, Om_c), Om_c) + M_c)
        dOm_t = ca.mtimes(Jt_inv, ca.cross(ca.mtimes(Jt, Om_t), Om_t) + M_t)
        dq_c = quat_kinematics(s["q_c"], Om_c - ca.mtimes(Rc.T, w_L))
        dq_t = quat_kinematics(s["q_t"], Om_t - ca.mtimes(Rt.T, w_L))
        parts = [s["v"], acc, dq_c, dOm_c, dq_t, dOm_t]
        if self.eccentric:
            parts.append(th_dot)
        return ca.vertcat(*parts)

    # ------------------------------------------------------------------ geometry
    def _frame_rate(self, s: dict[str, ca.SX]) -> ca.SX:
        """The LVLH rotation the attitude kinematics see (zero without frame rotation)."""
        if not self.attitude_frame_rotation:
            return ca.SX.zeros(3)
        _, th_dot, _ = self._orbit(s)
        return ca.vertcat(0, 0, th_dot)

    def lvlh_rate_rad_s(self, nu: float | None = None) -> float:
        """``theta'``: the LVLH frame's rate w.r.t. inertial space about its ``z`` [rad/s]
        (``n``; on an eccentric orbit the true-anomaly rate at ``nu`` [rad])."""
        if self.eccentric:
            ell = EllipticRelativeMotion(self.semi_major_axis_m, self.eccentricity, self.mu)
            return float(ell.target_motion()(0.0 if nu is None else nu)[2])
        return self.mean_motion

    def state_rate(self, q_wxyz: Arr, omega: Arr, frame: RatesFrame | str,
                   nu: float | None = None) -> Arr:  # fmt: skip
        """A body rate given relative to ``frame`` (body axes) as the state's ``Om``.

        The state's rates are inertial (``attitude_frame_rotation``) or relative to LVLH
        (without it); ``Om_inertial = Om_lvlh + R(q)^T w_L``, ``w_L = [0, 0, theta']``.
        """
        given = RatesFrame.parse(frame)
        want = RatesFrame.INERTIAL if self.attitude_frame_rotation else RatesFrame.LVLH
        w = np.asarray(omega, dtype=float).reshape(3)
        if given is want:
            return w
        R = np.asarray(quat_to_rot(np.asarray(q_wxyz, dtype=float)), dtype=float)
        shift = R.T @ np.array([0.0, 0.0, self.lvlh_rate_rad_s(nu)])
        return w + shift if given is RatesFrame.LVLH else w - shift

    def geometry(self, x: ca.SX) -> dict[str, ca.SX]:
        """Docking quantities as SX in the state ``x`` (all in LVLH unless noted).

        Keys: ``P_c``, ``P_t`` port positions [m]; ``d = P_c - P_t`` [m]; ``d_dot`` its
        rate seen in LVLH [m/s]; ``a_c``, ``a_t``, ``e_c``, ``e_t`` port axes and roll
        references; ``att_err`` (3) vector part of ``q*^-1 q_t^-1 q_c``; ``rate_err`` (3)
        ``R_c Om_c - R_t Om_t`` [rad/s]; ``rho_t`` chaser CM in target body axes [m];
        ``d_t`` = ``d`` in target body axes [m].
        """
        s = self.split(x)
        w_L = self._frame_rate(s)
        Rc, Rt = quat_to_rot(s["q_c"]), quat_to_rot(s["q_t"])
        r_c, a_c, e_c = (ca.DM(v) for v in self.chaser_port)
        r_t, a_t, e_t = (ca.DM(v) for v in self.target_port)
        w_c = s["Om_c"] - ca.mtimes(Rc.T, w_L)  # chaser rate w.r.t. LVLH, body axes
        w_t = s["Om_t"] - ca.mtimes(Rt.T, w_L)
        P_c = s["rho"] + ca.mtimes(Rc, r_c)
        P_t = ca.mtimes(Rt, r_t)
        Pd_c = s["v"] + ca.mtimes(Rc, ca.cross(w_c, r_c))
        Pd_t = ca.mtimes(Rt, ca.cross(w_t, r_t))
        q_err = quat_mul(quat_conj(ca.DM(self.docked_quaternion)),
                         quat_mul(quat_conj(s["q_t"]), s["q_c"]))  # fmt: skip
        d = P_c - P_t
        return {
            "P_c": P_c,
            "P_t": P_t,
            "d": d,
            "d_dot": Pd_c - Pd_t,
            "a_c": ca.mtimes(Rc, a_c),
            "a_t": ca.mtimes(Rt, a_t),
            "e_c": ca.mtimes(Rc, e_c),
            "e_t": ca.mtimes(Rt, e_t),
            "att_err": q_err[1:4],
            "q_err": q_err,
            "rate_err": ca.mtimes(Rc, s["Om_c"]) - ca.mtimes(Rt, s["Om_t"]),
            "rho_t": ca.mtimes(Rt.T, s["rho"]),
            "d_t": ca.mtimes(Rt.T, d),
        }

    @cached_property
    def geometry_function(self) -> ca.Function:
        """:meth:`geometry` as a Function ``x -> (name: value)`` for numeric evaluation."""
        x = ca.SX.sym("x", self.nx)
        g = self.geometry(x)
        names = list(g)
        return ca.Function("docking_geometry", [x], [g[k] for k in names], ["x"], names)

    # ------------------------------------------------------------------ terminal state
    def docked_chaser_state(self, q_t: Arr, Om_t: Arr, nu: float | None = None) -> Arr:
        """Chaser ``[rho, v, q_c, Om_c]`` (13) rigidly docked to a target in state ``(q_t, Om_t)``.

        ``q_c = q_t (x) q*``, ``Om_c = R*^T Om_t``; the chaser centre of mass sits at
        ``rho = R_t c``, ``c = r_t - R* r_c`` (fixed in the target), moving with
        ``rho' = R_t (w_t x c)``, ``w_t = Om_t - R_t^T w_L`` the target rate w.r.t. LVLH.
        """
        q_t = np.asarray(q_t, dtype=float).reshape(4)
        Om_t = np.asarray(Om_t, dtype=float).reshape(3)
        Rt = np.asarray(quat_to_rot(q_t), dtype=float)
        Rs = self.docked_rotation
        q_c = np.asarray(quat_mul(q_t, self.docked_quaternion), dtype=float).reshape(4)
        c = self.target_port[0] - Rs @ self.chaser_port[0]
        th_dot = self.lvlh_rate_rad_s(nu) if self.attitude_frame_rotation else 0.0
        w_t = Om_t - Rt.T @ np.array([0.0, 0.0, th_dot])
        return np.concatenate([Rt @ c, Rt @ np.cross(w_t, c), q_c, Rs.T @ Om_t])


__all__ = [
    "CONTROL_NAMES",
    "STATE_LAYOUT",
    "DockingModel",
    "PrescribedTarget",
    "RatesFrame",
    "RelativeMotionModel",
    "docked_relative_rotation",
]


def _pattern(M: Arr) -> NDArray[np.bool_]:
    """The structural nonzeros of a 3x3 body matrix (exact zeros are structure)."""
    return np.asarray(M, dtype=float) != 0.0
