"""Lecture-form 6-DOF rigid body: inertial velocity, Euler 3-2-1 angles, n-body gravity.

Lecture eqs. 19-22 (equations.md §2), state ``x = [r(3), Theta(3), v(3), omega(3)]``:

    r'     = v
    v'     = sum_i G m_i (r_i - r) / |r_i - r|^3 + f_ext / m
    Theta' = Binv(Theta) omega                                    (lecture eq. 18, 21)
    omega' = I^-1 (-omega x (I omega) + tau_ext)

with ``r`` [m] and ``v`` [m/s] inertial, ``Theta = (phi, theta, psi)`` (roll, pitch, yaw)
[rad] with ``R = Rz(psi) Ry(theta) Rx(phi)`` body -> inertial (``dynamics.euler``), and
``omega`` [rad/s] the body-frame angular velocity. ``f_ext`` [N] is taken in the INERTIAL
frame (the lecture leaves it open; equations.md §2), ``tau_ext`` [N m] in the body frame.

The Euler kinematics is singular at gimbal lock (``cos theta = 0``). ``check_state`` and
``state_from`` refuse numeric states within ``gimbal_margin_rad`` of it; use
``dynamics.rigid_body.RigidBody6DOF`` (quaternion or rotation matrix) for general attitude
motion. ``to_6dof_state`` / ``from_6dof_state`` convert to and from that model's state.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from dynamics.errors import ModelParameterError, StateError
from dynamics.euler import (
    GIMBAL_LOCK_MARGIN_RAD,
    check_euler_margin,
    euler321_rates,
    euler321_to_rot,
    rot_to_euler321,
)
from dynamics.gravity import EARTH, n_body_acceleration, n_body_potential
from dynamics.hints import Arr
from dynamics.layout import Layout, LayoutMixin
from dynamics.rigid_body import RigidBody6DOF, RigidBodyParams, sym_class
from dynamics.validation import as_vector, check_positive


@dataclass(frozen=True)
class EulerRigidBody(LayoutMixin):
    """Lecture-form 6-DOF model (lecture eqs. 19-22; equations.md §2).

    Attributes:
        params: mass and inertia.
        gms: gravitational parameters ``G m_i`` [m^3/s^2] of the attracting point masses
            (empty tuple: no gravity). Default: the Earth.
        positions_m: inertial positions ``r_i`` [m] of the attractors, one 3-tuple per
            ``gms`` entry, fixed in time; ``None`` makes them parameters:
            ``p = [r_1(3), ..., r_n(3)]`` (e.g. ephemerides sampled per interval).
        gimbal_margin_rad: states with pitch within this margin [rad] of +-90 deg are
            refused by ``check_state``/``state_from``.
        controlled: if False, ``u`` has size 0.

    ``u = [f_ext(3) N, inertial frame; tau_ext(3) N m, body frame]``.
    """

    params: RigidBodyParams
    gms: tuple[float, ...] = (EARTH.mu,)
    positions_m: tuple[tuple[float, float, float], ...] | None = ((0.0, 0.0, 0.0),)
    gimbal_margin_rad: float = GIMBAL_LOCK_MARGIN_RAD
    controlled: bool = True

    def __post_init__(self) -> None:
        if not isinstance(self.params, RigidBodyParams):
            raise ModelParameterError(
                f"params must be a RigidBodyParams, got {type(self.params).__name__}"
            )
        gms = tuple(check_positive(g, f"gms[{i}]", "m^3/s^2") for i, g in enumerate(self.gms))
        object.__setattr__(self, "gms", gms)
        if self.positions_m is not None:
            try:
                P = np.asarray(self.positions_m, dtype=float).reshape(-1, 3)
            except (TypeError, ValueError):
                P = np.full((len(gms) + 1, 3), np.nan)
            if P.shape[0] != len(gms) or not np.all(np.isfinite(P)):
                raise ModelParameterError(
                    f"positions_m must hold one finite 3-vector per entry of gms "
                    f"({len(gms)}), got {self.positions_m!r}; or None to pass them in p"
                )
            object.__setattr__(self, "positions_m", tuple(tuple(map(float, r)) for r in P))
        margin = float(self.gimbal_margin_rad)
        if not 0.0 <= margin < np.pi / 2:
            raise ModelParameterError(
                f"gimbal_margin_rad = {self.gimbal_margin_rad!r} is invalid: it must be in "
                f"[0, pi/2) rad (default {GIMBAL_LOCK_MARGIN_RAD:.6g} rad = 1 deg)"
            )
        object.__setattr__(self, "gimbal_margin_rad", margin)

    # ------------------------------------------------------------------ layout
    @property
    def state_layout(self) -> Layout:
        """``(name, size)`` of the state blocks: r, Theta (phi, theta, psi), v, omega."""
        return (("r", 3), ("Theta", 3), ("v", 3), ("omega", 3))

    @property
    def control_layout(self) -> Layout:
        """``(name, size)``: f_ext [N] (inertial), tau_ext [N m] (body)."""
        return (("f_ext", 3), ("tau_ext", 3)) if self.controlled else ()

    @property
    def parameter_layout(self) -> Layout:
        """``(name, size)`` of ``p``: attractor positions ``r_i`` [m] when not fixed."""
        if self.positions_m is not None:
            return ()
        return tuple((f"r_{i + 1}", 3) for i in range(len(self.gms)))

    @property
    def nx(self) -> int:
        """Number of states (12)."""
        return 12

    @property
    def nu(self) -> int:
        """Number of controls (6, or 0 if uncontrolled)."""
        return 6 if self.controlled else 0

    @property
    def state_names(self) -> tuple[str, ...]:
        """One label per state entry."""
        xyz = ("x", "y", "z")
        return tuple(
            [f"r_{c}" for c in xyz]
            + ["phi", "theta", "psi"]
            + [f"v_{c}" for c in xyz]
            + [f"omega_{c}" for c in xyz]
        )

    # ------------------------------------------------------------------ symbolic
    def _attractors(self, p: Any) -> Any:
        if self.positions_m is not None:
            return ca.DM(np.asarray(self.positions_m, dtype=float).reshape(-1, 3).T)
        return ca.reshape(p, 3, len(self.gms))

    def _symbols(self, sym: str) -> tuple[Any, Any, Any]:
        S = sym_class(sym)
        return S.sym("x", self.nx), S.sym("u", self.nu), S.sym("p", self.np)

    def xdot(self, x: Any, u: Any, p: Any) -> Any:
        """Right-hand side (lecture eqs. 19-22) as an expression of ``x``, ``u``, ``p``."""
        sl = self.state_slices
        r, Theta, v, w = x[sl["r"]], x[sl["Theta"]], x[sl["v"]], x[sl["omega"]]
        I_ = ca.DM(self.params.inertia_kgm2)
        Iinv = ca.DM(self.params.inertia_inv)
        acc: Any = ca.DM.zeros(3, 1)
        if self.gms:
            acc = n_body_acceleration(r, self._attractors(p), self.gms)
        tau: Any = ca.DM.zeros(3, 1)
        if self.controlled:
            cs = self.control_slices
            acc = acc + u[cs["f_ext"]] / self.params.mass_kg
            tau = u[cs["tau_ext"]]
        w_dot = ca.mtimes(Iinv, -ca.cross(w, ca.mtimes(I_, w)) + tau)
        return ca.vertcat(v, euler321_rates(Theta, w), acc, w_dot)

    def ode(self, sym: str = "SX") -> ca.Function:
        """``ode(x, u, p) -> xdot`` (equations.md §0), built from ``sym = "SX" | "MX"``."""
        x, u, p = self._symbols(sym)
        return ca.Function("ode", [x, u, p], [self.xdot(x, u, p)], ["x", "u", "p"], ["xdot"])

    def energy(self, sym: str = "SX") -> ca.Function:
        """``energy(x, p) -> (E, T, V)`` [J]: ``T = 1/2 m |v|^2 + 1/2 omega^T I omega``,
        ``V = -sum_i G m_i m / |r_i - r|`` (conserved for fixed attractors, no input)."""
        x, _, p = self._symbols(sym)
        sl = self.state_slices
        v, w = x[sl["v"]], x[sl["omega"]]
        T = 0.5 * self.params.mass_kg * ca.dot(v, v) + 0.5 * ca.mtimes(
            [w.T, ca.DM(self.params.inertia_kgm2), w]
        )
        V: Any = ca.DM(0.0)
        if self.gms:
            V = n_body_potential(x[sl["r"]], self._attractors(p), self.gms, self.params.mass_kg)
        return ca.Function("energy", [x, p], [T + V, T, V], ["x", "p"], ["E", "T", "V"])

    def inertial_angular_momentum(self, sym: str = "SX") -> ca.Function:
        """``angular_momentum(x) -> H_inertial = r x m v + R I omega`` [N m s] about the
        inertial origin (conserved without inputs for one attractor at the origin)."""
        x, _, _ = self._symbols(sym)
        sl = self.state_slices
        R = euler321_to_rot(x[sl["Theta"]])
        H = self.params.mass_kg * ca.cross(x[sl["r"]], x[sl["v"]]) + ca.mtimes(
            [R, ca.DM(self.params.inertia_kgm2), x[sl["omega"]]]
        )
        return ca.Function("angular_momentum", [x], [H], ["x"], ["H_inertial"])

    # ------------------------------------------------------------------ numeric helpers
    def check_state(self, x: ArrayLike) -> Arr:
        """Validate a numeric state: finite, 12 entries, pitch not within
        ``gimbal_margin_rad`` of +-90 deg.

        Raises:
            StateError: near gimbal lock (use ``RigidBody6DOF`` with quaternions or
                rotation matrices instead) or non-finite entries.
        """
        xv = as_vector(x, self.nx, "x")
        try:
            check_euler_margin(xv[3:6], self.gimbal_margin_rad, "Theta")
        except StateError as exc:
            raise StateError(
                f"{exc} For this state use dynamics.rigid_body.RigidBody6DOF "
                "(attitude='quaternion' or 'rotation_matrix'); EulerRigidBody.to_6dof_state "
                "converts a valid state."
            ) from None
        return xv

    def state_from(
        self,
        r: ArrayLike,
        Theta: ArrayLike = (0.0, 0.0, 0.0),
        v: ArrayLike = (0.0, 0.0, 0.0),
        omega: ArrayLike = (0.0, 0.0, 0.0),
    ) -> Arr:
        """Stack and validate ``x = [r, Theta, v, omega]`` (see ``check_state``)."""
        x = np.concatenate(
            [
                as_vector(r, 3, "r"),
                as_vector(Theta, 3, "Theta"),
                as_vector(v, 3, "v"),
                as_vector(omega, 3, "omega"),
            ]
        )
        return self.check_state(x)

    def to_6dof_state(self, x: ArrayLike, model: RigidBody6DOF) -> Arr:
        """Convert to the state of a thesis-form ``model``: ``b = r``, ``R = R(Theta)``,
        ``nu = R^T v``, ``Om = omega`` (same physical motion)."""
        xv = self.check_state(x)
        R = np.array(ca.DM(euler321_to_rot(xv[3:6])), dtype=float)
        return model.state_from(b=xv[0:3], R=R, nu=R.T @ xv[6:9], Om=xv[9:12])

    def from_6dof_state(self, model: RigidBody6DOF, x6: ArrayLike) -> Arr:
        """Inverse of ``to_6dof_state``: ``Theta = euler321(R)``, ``v = R nu``. Raises
        ``StateError`` if the attitude is within the margin of gimbal lock."""
        st = model.unpack(x6)
        Theta = np.asarray(rot_to_euler321(st.R), dtype=float).reshape(-1)
        return self.state_from(st.b, Theta, st.R @ st.nu, st.Om)
