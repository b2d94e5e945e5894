"""The navigation filter's models as CasADi SX Functions, built once per filter.

Nominal state ``x`` (20) and error state ``dx`` (18), frames of equations.md §0 (target
LVLH ``L``, quaternions scalar first, body -> frame):

    x  = [rho (3) m, v (3) m/s, q_t (4), Om_t (3) rad/s, q_c (4), b_g (3) rad/s]
    dx = [drho (3), dv (3), dth_t (3), dOm_t (3), dth_c (3), db_g (3)]

``rho``/``v`` the chaser's CM relative to the target's in the rotating LVLH frame,
``q_t``/``q_c`` target / chaser body -> LVLH, ``Om_t`` the target's body rate w.r.t.
inertial space (target axes), ``b_g`` the chaser gyro bias (chaser axes). The attitude
errors are multiplicative and expressed in the body frame (``q = q_hat ⊗ exp(dth)``), the
error-state ("multiplicative") EKF of Lefferts, Markley & Shuster (1982) and Markley (2003);
everything else is additive.

Input ``u`` (9) over one step: ``[g (3) rad/s, phi_c (3) N, tau_c (3) N m]``: the gyro
sample at the start of the step (chaser axes) and the force and moment the flight software
commanded (after its own limiting), chaser body frame.

Dynamics ``x' = f(x, u)`` over the step:

* translation: Clohessy-Wiltshire (:class:`dynamics.cw.ClohessyWiltshire`, equations.md §4)
  driven by ``R(q_c) phi_c / m_c``;
* target: torque-free Euler equations (thesis eq. 6) with its nominal inertia, or with
  the principal moments scaled by ``s`` (``step_scaled``: ``J = D J_0 D``,
  ``D = diag(sqrt(s))``, the inertia of an estimator of the ratios), and the quaternion
  kinematics relative to the rotating LVLH frame,
  ``q_t' = 1/2 q_t ⊗ (0, Om_t) - 1/2 (0, w_L) ⊗ q_t``, ``w_L = (0, 0, n)``
  (the ``Om'`` row of :class:`dynamics.rigid_body.TumblingTarget` with gravity off, the
  inertia an input; tested equal to it);
* chaser: the same kinematics for ``q_c`` with the rate ``Om_c`` integrated along from
  ``g - b_g`` by the chaser's Euler equations under ``tau_c``
  (:class:`dynamics.rigid_body.RigidBody6DOF`, gravity off); the bias is constant.

One step is ``n_substeps`` RK4 steps. The error-state transition matrix is the exact
derivative of the discrete step, by automatic differentiation:
``Phi = d/d(dx) [F(x ⊞ dx, u) ⊟ F(x, u)]`` at ``dx = 0``, so it is never approximated by
finite differences; the same construction gives the measurement Jacobians.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from dynamics.batched import quat_exp as np_quat_exp
from dynamics.batched import quat_log as np_quat_log
from dynamics.batched import quat_mul as np_quat_mul
from dynamics.cw import ClohessyWiltshire
from dynamics.errors import ModelParameterError
from dynamics.hints import Arr
from dynamics.quaternion import quat_conj, quat_exp, quat_log, quat_mul, quat_to_rot
from dynamics.rigid_body import RigidBody6DOF, RigidBodyParams

__all__ = [
    "ERROR_SIZE",
    "INPUT_SIZE",
    "STATE_SIZE",
    "X",
    "DX",
    "NavigationModel",
    "boxminus",
    "boxplus",
]

STATE_SIZE = 20
ERROR_SIZE = 18
INPUT_SIZE = 9

#: Slices of the nominal state.
X = {"rho": slice(0, 3), "v": slice(3, 6), "q_t": slice(6, 10), "Om_t": slice(10, 13),
     "q_c": slice(13, 17), "b_g": slice(17, 20)}  # fmt: skip
#: Slices of the error state.
DX = {"rho": slice(0, 3), "v": slice(3, 6), "th_t": slice(6, 9), "Om_t": slice(9, 12),
      "th_c": slice(12, 15), "b_g": slice(15, 18)}  # fmt: skip

_ADD = ((X["rho"], DX["rho"]), (X["v"], DX["v"]), (X["Om_t"], DX["Om_t"]),
        (X["b_g"], DX["b_g"]))  # fmt: skip
_ROT = ((X["q_t"], DX["th_t"]), (X["q_c"], DX["th_c"]))


def _sx_boxplus(x: ca.SX, dx: ca.SX) -> ca.SX:
    parts = []
    for name in ("rho", "v", "q_t", "Om_t", "q_c", "b_g"):
        xs = x[X[name]]
        if name in ("q_t", "q_c"):
            parts.append(quat_mul(xs, quat_exp(dx[DX["th_" + name[-1]]])))
        else:
            parts.append(xs + dx[DX[name]])
    return ca.vertcat(*parts)


def _sx_boxminus(a: ca.SX, b: ca.SX) -> ca.SX:
    parts = []
    for name in ("rho", "v", "q_t", "Om_t", "q_c", "b_g"):
        if name in ("q_t", "q_c"):
            parts.append(quat_log(quat_mul(quat_conj(b[X[name]]), a[X[name]])))
        else:
            parts.append(a[X[name]] - b[X[name]])
    return ca.vertcat(*parts)


def boxplus(x: Arr, dx: Arr) -> Arr:
    """``x ⊞ dx`` (numpy): additive blocks added, ``q <- q ⊗ exp(dth)`` (renormalised,
    ``w >= 0``)."""
    out = np.array(x, dtype=float)
    for xs, ds in _ADD:
        out[xs] = out[xs] + dx[ds]
    for xs, ds in _ROT:
        q = np_quat_mul(out[xs], np_quat_exp(np.asarray(dx[ds], dtype=float)))
        q = q / np.linalg.norm(q)
        out[xs] = -q if q[0] < 0.0 else q
    return out


def boxminus(a: Arr, b: Arr) -> Arr:
    """``a ⊟ b`` (numpy, 18): differences, rotation vectors ``log(q_b^-1 ⊗ q_a)`` [rad]
    (body frame of ``b``)."""
    out = np.empty(ERROR_SIZE)
    for xs, ds in _ADD:
        out[ds] = a[xs] - b[xs]
    for xs, ds in _ROT:
        qb = b[xs] * np.array([1.0, -1.0, -1.0, -1.0])
        out[ds] = np_quat_log(np_quat_mul(qb, a[xs]))
    return out


@dataclass(frozen=True, eq=False)
class NavigationModel:
    """The filter's process and measurement models (module docstring), SX Functions.

    Attributes:
        mean_motion_rad_s: mean motion ``n`` of the target's orbit [rad/s] (CW, LVLH rate).
        chaser: the chaser's NOMINAL mass and inertia (the controller's model).
        target: the target's NOMINAL inertia (its mass is unused).
        n_substeps: RK4 steps per filter step.

    Functions (built once on construction):
        ``step(x, u, dt) -> (x_next, Phi)``: the discrete step and its error-state
        transition matrix (18x18);
        ``step_scaled(x, u, dt, s) -> (x_next, Phi)``: the same with the target's inertia
        ``D J_0 D``, ``D = diag(sqrt(s))`` (``s = 1``: ``step``);
        ``pose(x) -> (r_c, q_tc, H)``: the target's CM seen from the chaser CM in chaser
        axes ``r_c = -R(q_c)^T rho`` [m], the target attitude in chaser axes
        ``q_tc = q_c^* ⊗ q_t`` and the Jacobian (6x18) of ``[r_c, th]`` w.r.t. ``dx``
        (``th`` the rotation vector of ``q_tc`` in target axes);
        ``range_bearing(x) -> (z, H)``: ``z = [range m, azimuth rad, elevation rad]`` of
        ``r_c`` (``azimuth = atan2(y, x)``, ``elevation = asin(z / range)``) and its
        Jacobian (3x18);
        ``star(x) -> H``: Jacobian (3x18) of the chaser attitude rotation vector.
    """

    mean_motion_rad_s: float
    chaser: RigidBodyParams
    target: RigidBodyParams
    n_substeps: int = 4
    step: ca.Function = field(init=False, repr=False)
    step_scaled: ca.Function = field(init=False, repr=False)
    pose: ca.Function = field(init=False, repr=False)
    range_bearing: ca.Function = field(init=False, repr=False)
    star: ca.Function = field(init=False, repr=False)

    def __post_init__(self) -> None:
        n = self.mean_motion_rad_s
        if not (isinstance(n, int | float) and np.isfinite(n) and n > 0.0):
            raise ModelParameterError(
                f"mean_motion_rad_s = {n!r} must be a finite number > 0 rad/s (the target "
                "orbit's mean motion sqrt(mu / a^3))"
            )
        for name in ("chaser", "target"):
            if not isinstance(getattr(self, name), RigidBodyParams):
                raise ModelParameterError(f"{name} must be a RigidBodyParams")
        k = self.n_substeps
        if isinstance(k, bool) or not isinstance(k, int) or not 1 <= k <= 100:
            raise ModelParameterError(f"n_substeps = {k!r} must be an integer in [1, 100]")
        s = object.__setattr__
        s(self, "step_scaled", self._step_function())
        s(self, "step", self._nominal_step())
        s(self, "pose", self._pose_function())
        s(self, "range_bearing", self._range_bearing_function())
        s(self, "star", self._star_function())

    # ------------------------------------------------------------------ process
    def _ode(self, z: ca.SX, u: ca.SX, scale: ca.SX) -> ca.SX:
        """``z = [x (20), Om_c (3)]``: the state with the chaser rate carried along;
        ``scale`` the target inertia's scaling ``s`` (module docstring)."""
        n = float(self.mean_motion_rad_s)
        cw = ClohessyWiltshire(n).ode()
        chs = RigidBody6DOF(self.chaser, disturbance=False).ode()
        q_t, Om_t, q_c, Om_c = z[X["q_t"]], z[X["Om_t"]], z[X["q_c"]], z[20:23]
        phi, tau = u[3:6], u[6:9]
        a_lvlh = ca.mtimes(quat_to_rot(q_c), phi) / self.chaser.mass_kg
        trans = cw(ca.vertcat(z[X["rho"]], z[X["v"]]), a_lvlh, ca.SX(0, 1))
        w_l = ca.vertcat(0, 0, n)

        def kin(q: ca.SX, Om: ca.SX) -> ca.SX:
            return 0.5 * quat_mul(q, ca.vertcat(0, Om)) - 0.5 * quat_mul(ca.vertcat(0, w_l), q)

        zero3 = ca.SX.zeros(3, 1)
        d = ca.diag(ca.sqrt(scale))
        J = ca.mtimes([d, ca.DM(np.asarray(self.target.inertia_kgm2, dtype=float)), d])
        Om_t_dot = ca.solve(J, ca.cross(ca.mtimes(J, Om_t), Om_t))  # thesis eq. 6, no moment
        Om_c_dot = chs(ca.vertcat(zero3, q_c, zero3, Om_c), ca.vertcat(zero3, tau),
                       ca.SX(0, 1))[10:13]
        return ca.vertcat(trans, kin(q_t, Om_t), Om_t_dot, kin(q_c, Om_c), zero3, Om_c_dot)

    def _propagate(self, x: ca.SX, u: ca.SX, dt: ca.SX, scale: ca.SX) -> ca.SX:
        z = ca.vertcat(x, u[0:3] - x[X["b_g"]])
        h = dt / self.n_substeps
        for _ in range(self.n_substeps):
            k1 = self._ode(z, u, scale)
            k2 = self._ode(z + 0.5 * h * k1, u, scale)
            k3 = self._ode(z + 0.5 * h * k2, u, scale)
            k4 = self._ode(z + h * k3, u, scale)
            z = z + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        out = z[0:20]
        parts = [out[0:6], out[X["q_t"]] / ca.norm_2(out[X["q_t"]]), out[X["Om_t"]],
                 out[X["q_c"]] / ca.norm_2(out[X["q_c"]]), out[X["b_g"]]]
        return ca.vertcat(*parts)

    def _step_function(self) -> ca.Function:
        x = ca.SX.sym("x", STATE_SIZE)
        u = ca.SX.sym("u", INPUT_SIZE)
        dt = ca.SX.sym("dt")
        dx = ca.SX.sym("dx", ERROR_SIZE)
        scale = ca.SX.sym("s", 3)
        x_next = self._propagate(x, u, dt, scale)
        pert = _sx_boxminus(self._propagate(_sx_boxplus(x, dx), u, dt, scale), x_next)
        phi = ca.substitute(ca.jacobian(pert, dx), dx, ca.DM.zeros(ERROR_SIZE))
        return ca.Function("nav_step_scaled", [x, u, dt, scale], [x_next, phi],
                           ["x", "u", "dt", "s"], ["x_next", "Phi"])

    def _nominal_step(self) -> ca.Function:
        x = ca.SX.sym("x", STATE_SIZE)
        u = ca.SX.sym("u", INPUT_SIZE)
        dt = ca.SX.sym("dt")
        x_next, phi = self.step_scaled(x, u, dt, ca.DM.ones(3))
        return ca.Function("nav_step", [x, u, dt], [x_next, phi], ["x", "u", "dt"],
                           ["x_next", "Phi"])

    # ------------------------------------------------------------------ measurements
    @staticmethod
    def _r_c(x: ca.SX) -> ca.SX:
        return -ca.mtimes(quat_to_rot(x[X["q_c"]]).T, x[X["rho"]])

    def _pose_function(self) -> ca.Function:
        x = ca.SX.sym("x", STATE_SIZE)
        dx = ca.SX.sym("dx", ERROR_SIZE)
        xp = _sx_boxplus(x, dx)
        q_tc = quat_mul(quat_conj(x[X["q_c"]]), x[X["q_t"]])
        q_tc_p = quat_mul(quat_conj(xp[X["q_c"]]), xp[X["q_t"]])
        h = ca.vertcat(self._r_c(xp), quat_log(quat_mul(quat_conj(q_tc), q_tc_p)))
        H = ca.substitute(ca.jacobian(h, dx), dx, ca.DM.zeros(ERROR_SIZE))
        return ca.Function("nav_pose", [x], [self._r_c(x), q_tc, H], ["x"],
                           ["r_c", "q_tc", "H"])

    @staticmethod
    def _rb(r: ca.SX) -> ca.SX:
        rng = ca.norm_2(r)
        return ca.vertcat(rng, ca.atan2(r[1], r[0]), ca.asin(r[2] / rng))

    def _range_bearing_function(self) -> ca.Function:
        x = ca.SX.sym("x", STATE_SIZE)
        dx = ca.SX.sym("dx", ERROR_SIZE)
        h = self._rb(self._r_c(_sx_boxplus(x, dx)))
        H = ca.substitute(ca.jacobian(h, dx), dx, ca.DM.zeros(ERROR_SIZE))
        return ca.Function("nav_range_bearing", [x], [self._rb(self._r_c(x)), H], ["x"],
                           ["z", "H"])

    def _star_function(self) -> ca.Function:
        x = ca.SX.sym("x", STATE_SIZE)
        dx = ca.SX.sym("dx", ERROR_SIZE)
        xp = _sx_boxplus(x, dx)
        h = quat_log(quat_mul(quat_conj(x[X["q_c"]]), xp[X["q_c"]]))
        H = ca.substitute(ca.jacobian(h, dx), dx, ca.DM.zeros(ERROR_SIZE))
        return ca.Function("nav_star", [x], [H], ["x"], ["H"])
