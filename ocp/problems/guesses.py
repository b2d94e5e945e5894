"""Initial guesses for the problem families (rotations on the group, CW-based transfers).

Every builder returns an :class:`ocp.InitialGuess` (a trajectory on a time grid, which the
transcription interpolates to its nodes), so one guess serves any ``N`` and scheme:

- :func:`slerp` / :func:`attitude_slerp_guess`: attitude interpolated on the unit
  quaternions (shortest arc) with a smooth time law, rates consistent with it.
- :func:`eigenaxis_slew`: the rest-to-rest eigenaxis bang-bang manoeuvre of a rigid body
  under per-axis torque bounds (a FEASIBLE point of the minimum-time slew; its time is the
  classical benchmark of Bilimoria & Wie 1993).
- :func:`cw_min_energy_guess`: the analytic Clohessy-Wiltshire minimum-energy transfer
  (``dynamics.cw``), sampled.
- :func:`docking_guess`: from the target tumble propagated by CVODES, an arc in LVLH around
  the keep-out sphere (radius and direction interpolated) to where a staging point on the
  target's port axis will be at the phase switch, then a straight final approach along the
  rotating port axis (in the target's body frame, so inside the cone); the chaser attitude
  SLERPed in LVLH to the docking attitude predicted at the switch, then held docked
  relative to the tumbling target; rates from the quaternion path and controls from
  inverse dynamics (clipped to the limits). Building phase 1 in LVLH rather than in the
  target frame avoids a guess that swirls with the tumble (with the keep-out sphere written
  in LVLH as well, that took the tests' energy case from 406 IPOPT iterations to 32).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from dynamics.cw import ClohessyWiltshire
from dynamics.hints import Arr
from dynamics.integrators import propagate
from dynamics.quaternion import quat_conj, quat_exp, quat_log, quat_mul, quat_to_rot
from dynamics.validation import as_vector, check_inertia, check_unit_quaternion
from ocp.errors import OcpDefinitionError
from ocp.initial_guess import InitialGuess

if TYPE_CHECKING:
    from ocp.problems.docking.model import DockingModel



def smoothstep(s: Arr) -> Arr:
    """``3 s^2 - 2 s^3`` on ``[0, 1]``: 0 -> 1 with zero slope at both ends."""
    s = np.clip(np.asarray(s, dtype=float), 0.0, 1.0)
    return s * s * (3.0 - 2.0 * s)


def slerp(q0: Any, q1: Any, s: Arr) -> Arr:
    """Shortest-arc SLERP ``q0 (x) exp(s log(q0^-1 q1))``; returns ``(len(s), 4)``."""
    a = check_unit_quaternion(q0, "slerp: q0")
    b = check_unit_quaternion(q1, "slerp: q1")
    delta = np.asarray(quat_log(quat_mul(quat_conj(a), b)), dtype=float).reshape(3)
    ss = np.atleast_1d(np.asarray(s, dtype=float))
    out = np.array([np.asarray(quat_mul(a, quat_exp(si * delta)), dtype=float).reshape(4)
                    for si in ss])  # fmt: skip
    # keep the sign continuous (w of the path may cross zero on long arcs)
    for k in range(1, len(out)):
        if out[k] @ out[k - 1] < 0.0:
            out[k] = -out[k]
    return out


def body_rates_from_quaternions(t: Arr, Q: Arr) -> Arr:
    """Body rates ``Om = 2 vec(q^-1 (x) q')`` [rad/s] of a sampled path ``Q (len(t), 4)``."""
    dQ = np.gradient(Q, t, axis=0)
    return np.array([2.0 * np.asarray(quat_mul(quat_conj(q), dq), dtype=float).reshape(4)[1:]
                     for q, dq in zip(Q, dQ, strict=True)])  # fmt: skip


def attitude_slerp_guess(q0: Any, q1: Any, T: float, n_samples: int = 101) -> InitialGuess:
    """Rest-to-rest attitude guess: SLERP with a smoothstep time law; state ``[q, Om]``."""
    T = _positive(T, "attitude_slerp_guess: T")
    t = np.linspace(0.0, T, n_samples)
    Q = slerp(q0, q1, smoothstep(t / T))
    Om = body_rates_from_quaternions(t, Q)
    return InitialGuess(t, np.hstack([Q, Om]))


def _positive(value: float, label: str) -> float:
    v = float(value)
    if not math.isfinite(v) or v <= 0.0:
        raise OcpDefinitionError(f"{label} = {value!r} must be finite and > 0")
    return v


@dataclass(frozen=True)
class EigenaxisSlew:
    """Rest-to-rest eigenaxis bang-bang manoeuvre (accelerate half-way, then brake).

    Attributes:
        axis: unit rotation axis (body frame, = inertial frame: the axis is fixed).
        angle_rad: rotation angle in ``[0, pi]`` [rad].
        alpha: angular acceleration magnitude along the axis [rad/s^2].
        T: manoeuvre time ``2 sqrt(angle / alpha)`` [s].
        guess: the trajectory ``[q, Om]`` with its torque (controls) as an InitialGuess.
    """

    axis: Arr
    angle_rad: float
    alpha: float
    T: float
    guess: InitialGuess


def eigenaxis_slew(
    q0: Any, qf: Any, inertia: Any, torque_max: Any, n_samples: int = 201
) -> EigenaxisSlew:
    """Eigenaxis rest-to-rest slew ``q0 -> qf`` of a rigid body with ``|tau_i| <= tau_max_i``.

    Rotation about the fixed axis ``e`` (``q(t) = q0 (x) exp(phi(t) e)``), bang-bang in
    ``phi''``. For an inertially symmetric body (``J = j I``) the torque is ``j phi'' e`` and
    the largest feasible acceleration is ``alpha = min_i tau_max_i / (j |e_i|)``, so
    ``T = 2 sqrt(theta j max_i |e_i| / tau_max)`` for equal bounds: about a body axis
    ``2 sqrt(theta J / tau)`` (Bilimoria & Wie 1993, the benchmark the time-optimal
    manoeuvre beats). For a general ``J`` the gyroscopic torque ``-w^2 (J e) x e`` is
    included in the bound check (``alpha`` reduced until the whole profile is feasible).
    """
    J = check_inertia(inertia, "eigenaxis_slew: inertia")
    tmax = np.broadcast_to(np.asarray(torque_max, dtype=float), (3,)).copy()
    if np.any(~np.isfinite(tmax)) or np.any(tmax <= 0.0):
        raise OcpDefinitionError(f"eigenaxis_slew: torque_max = {torque_max!r} must be > 0")
    a = check_unit_quaternion(q0, "eigenaxis_slew: q0")
    b = check_unit_quaternion(qf, "eigenaxis_slew: qf")
    rv = np.asarray(quat_log(quat_mul(quat_conj(a), b)), dtype=float).reshape(3)
    theta = float(np.linalg.norm(rv))
    if theta < 1e-12:
        raise OcpDefinitionError("eigenaxis_slew: q0 and qf are the same attitude")
    e = rv / theta
    Je = J @ e
    gyro = np.cross(Je, e)
    alpha = float(np.min(tmax / np.maximum(np.abs(Je), 1e-300)))
    for _ in range(60):  # peak rate w^2 = alpha theta; check |alpha Je -+ w^2 gyro| <= tmax
        w2 = alpha * theta
        worst = np.max((np.abs(alpha * Je) + w2 * np.abs(gyro)) / tmax)
        if worst <= 1.0 + 1e-12:
            break
        alpha /= worst
    T = 2.0 * math.sqrt(theta / alpha)
    t = np.linspace(0.0, T, n_samples)
    half = T / 2.0
    phi = np.where(t <= half, 0.5 * alpha * t**2, theta - 0.5 * alpha * (T - t) ** 2)
    w = np.where(t <= half, alpha * t, alpha * (T - t))
    acc = np.where(t < half, alpha, -alpha)
    Q = np.array([np.asarray(quat_mul(a, quat_exp(p * e)), dtype=float).reshape(4) for p in phi])
    Om = np.outer(w, e)
    tau = np.outer(acc, Je) - (w**2)[:, None] * gyro[None, :]
    tau = np.clip(tau, -tmax, tmax)
    guess = InitialGuess(t, np.hstack([Q, Om]), tau)
    return EigenaxisSlew(axis=e, angle_rad=theta, alpha=alpha, T=T, guess=guess)


def cw_min_energy_guess(
    cw: ClohessyWiltshire, x0: Any, xf: Any, T: float, n_samples: int = 201
) -> InitialGuess:
    """The analytic CW minimum-energy transfer ``x0 -> xf`` in ``T`` [s], sampled.

    States come from the closed-form response to the optimal control held piecewise
    constant on the sample grid (``X_{k+1} = Phi(h) X_k + Gamma(h) u_k``).
    """
    T = _positive(T, "cw_min_energy_guess: T")
    tr = cw.min_energy_transfer(x0, xf, T)
    t = np.linspace(0.0, T, n_samples)
    h = t[1] - t[0]
    U = tr.control(t)
    Phi, G = cw.stm(h), cw.input_response(h)
    X = np.zeros((n_samples, 6))
    X[0] = as_vector(x0, 6, "x0")
    for k in range(n_samples - 1):
        X[k + 1] = Phi @ X[k] + G @ (0.5 * (U[k] + U[k + 1]))
    return InitialGuess(t, X, U)


def _unit(v: Arr) -> Arr:
    return v / max(float(np.linalg.norm(v)), 1e-300)


def _direction_slerp(u0: Arr, u1: Arr, s: Arr) -> Arr:
    """Great-circle interpolation of unit vectors (a perpendicular is chosen when opposite)."""
    c = float(np.clip(u0 @ u1, -1.0, 1.0))
    ang = math.acos(c)
    if ang < 1e-9:
        return np.repeat(u0[None, :], len(s), axis=0)
    if ang > math.pi - 1e-6:
        perp = np.cross(u0, [1.0, 0.0, 0.0])
        if np.linalg.norm(perp) < 1e-3:
            perp = np.cross(u0, [0.0, 1.0, 0.0])
        w = _unit(perp)
    else:
        w = _unit(u1 - c * u0)
    return np.array([math.cos(si * ang) * u0 + math.sin(si * ang) * w for si in s])


def _interp_quat(t: Arr, Q: Arr, ts: float) -> Arr:
    """Quaternion of the sampled path ``Q`` at time ``ts`` (SLERP between samples)."""
    k = int(np.clip(np.searchsorted(t, ts) - 1, 0, len(t) - 2))
    s = (ts - t[k]) / (t[k + 1] - t[k])
    q1 = Q[k + 1] if Q[k] @ Q[k + 1] >= 0.0 else -Q[k + 1]
    return slerp(Q[k] / np.linalg.norm(Q[k]), q1 / np.linalg.norm(q1), np.array([s]))[0]


def docking_guess(
    model: DockingModel,
    x0: Any,
    T: float,
    *,
    keep_out_radius: float | None = None,
    final_phase_fraction: float = 0.3,
    thrust_max: Any = None,
    torque_max: Any = None,
    n_samples: int = 301,
    roll_rad: float = 0.0,
) -> InitialGuess:
    """Docking approach guess (module docstring) for the state layout of ``model``.

    Velocities and rates are finite differences of the sampled path; the state at
    ``t = 0`` is ``x0`` exactly.

    Args:
        model: the docking model.
        x0: initial state (target tumble included).
        T: guessed horizon [s].
        keep_out_radius: radius of a sphere the phase-1 arc stays outside [m] (``None``:
            no keep-out; the staging point is then 30 % of the way in).
        final_phase_fraction: fraction of ``T`` spent on the straight final approach.
        thrust_max, torque_max: per-axis limits used to clip the inverse-dynamics controls.
        roll_rad: the guessed docked attitude turned by this angle [rad] about the target
            port's axis (a terminal set without roll leaves it free: distinct rolls start
            the solver in distinct basins).
    """
    T = _positive(T, "docking_guess: T")
    sl = model.slices
    x0 = as_vector(x0, model.nx, "docking_guess: x0")
    t = np.linspace(0.0, T, n_samples)
    _, Xc = propagate(model.ode(), x0, t, abstol=1e-9, reltol=1e-9)  # coast: target tumble
    Qt = Xc[:, sl["q_t"]]
    Qt = Qt / np.linalg.norm(Qt, axis=1, keepdims=True)
    Rt = np.array([np.asarray(quat_to_rot(q), dtype=float) for q in Qt])
    r_tp, a_tp = model.target_port[0], model.target_port[1]
    q_docked, Rs = model.docked_quaternion, model.docked_rotation
    if roll_rad != 0.0:
        half = 0.5 * float(roll_rad)
        q_roll = np.concatenate([[math.cos(half)], math.sin(half) * np.asarray(a_tp, float)])
        q_docked = np.asarray(quat_mul(q_roll, q_docked), dtype=float).reshape(4)
        Rs = np.asarray(quat_to_rot(q_docked), dtype=float)
    c_f = r_tp - Rs @ model.chaser_port[0]  # docked chaser CM, target body axes
    c0 = Rt[0].T @ x0[sl["rho"]]  # chaser CM at t = 0, target body axes
    if keep_out_radius is not None and keep_out_radius > 0.0:
        L = 1.25 * keep_out_radius + float(np.linalg.norm(c_f)) + 0.5
    else:
        L = 0.3 * float(np.linalg.norm(c0 - c_f))
    c_s = c_f + L * a_tp  # staging point on the port axis, target body axes
    f = float(np.clip(final_phase_fraction, 0.05, 0.95))
    t_s = (1.0 - f) * T
    s1 = smoothstep(t / t_s)
    s2 = smoothstep((t - t_s) / (T - t_s))
    # phase 1, in LVLH: radius/direction interpolation to where the staging point is at t_s
    Rt_s = np.asarray(quat_to_rot(_interp_quat(t, Qt, t_s)), dtype=float)
    p0, ps = x0[sl["rho"]], Rt_s @ c_s
    r0, rs = float(np.linalg.norm(p0)), float(np.linalg.norm(ps))
    dirs = _direction_slerp(_unit(p0), _unit(ps), s1)
    arc = ((1 - s1) * r0 + s1 * rs)[:, None] * dirs
    # phase 2, in the target body frame: straight along the port axis (inside the cone)
    line_t = (1 - s2)[:, None] * c_s[None, :] + s2[:, None] * c_f[None, :]
    line = np.einsum("kij,kj->ki", Rt, line_t)
    rho = np.where((t <= t_s)[:, None], arc, line)
    v = np.gradient(rho, t, axis=0)
    # attitude: SLERP in LVLH to the docking attitude at t_s, then docked relative to the
    # target (q_c = q_t (x) q*), which tracks the predicted tumble
    q_dock = np.array([np.asarray(quat_mul(qt, q_docked), dtype=float).reshape(4)
                       for qt in Qt])  # fmt: skip
    q_dock_s = _interp_quat(t, q_dock, t_s)
    Q1 = slerp(x0[sl["q_c"]], q_dock_s, s1)
    Qc = np.where((t <= t_s)[:, None], Q1, q_dock)
    for k in range(1, n_samples):
        if Qc[k] @ Qc[k - 1] < 0.0:
            Qc[k] = -Qc[k]
    w_rel = body_rates_from_quaternions(t, Qc)  # rate w.r.t. LVLH, chaser body axes
    X = Xc.copy()
    X[:, sl["rho"]] = rho
    X[:, sl["v"]] = v
    X[:, sl["q_c"]] = Qc
    Rc = np.array([np.asarray(quat_to_rot(q), dtype=float) for q in Qc])
    if model.eccentric:
        th_dot = np.gradient(Xc[:, sl["nu"].start], t)
    else:
        th_dot = np.full(n_samples, model.mean_motion)
    w_L = np.column_stack([np.zeros(n_samples), np.zeros(n_samples), th_dot])
    X[:, sl["Om_c"]] = w_rel + np.einsum("kji,kj->ki", Rc, w_L)
    X[0] = x0
    U = _docking_inverse_dynamics(model, t, X, thrust_max, torque_max)
    return InitialGuess(t, X, U)


def _docking_inverse_dynamics(
    model: DockingModel, t: Arr, X: Arr, thrust_max: Any, torque_max: Any
) -> Arr:
    """Body thrust and torque that make the guessed path satisfy the ODE (clipped)."""
    sl = model.slices
    f = model.ode()
    Xd = np.gradient(X, t, axis=0)
    U = np.zeros((len(t), 6))
    Jc = model.chaser.inertia_kgm2
    for k in range(len(t)):
        free = np.asarray(f(X[k], np.zeros(6), np.zeros(0)), dtype=float).reshape(-1)
        Rc = np.asarray(quat_to_rot(X[k, sl["q_c"]]), dtype=float)
        dv = Xd[k, sl["v"]] - free[sl["v"]]
        dOm = Xd[k, sl["Om_c"]] - free[sl["Om_c"]]
        U[k, 0:3] = model.chaser.mass_kg * Rc.T @ dv
        U[k, 3:6] = Jc @ dOm
    if thrust_max is not None:
        fm = np.broadcast_to(np.asarray(thrust_max, dtype=float), (3,))
        U[:, 0:3] = np.clip(U[:, 0:3], -fm, fm)
    if torque_max is not None:
        tm = np.broadcast_to(np.asarray(torque_max, dtype=float), (3,))
        U[:, 3:6] = np.clip(U[:, 3:6], -tm, tm)
    return U


__all__ = [
    "EigenaxisSlew",
    "attitude_slerp_guess",
    "body_rates_from_quaternions",
    "cw_min_energy_guess",
    "docking_guess",
    "eigenaxis_slew",
    "slerp",
    "smoothstep",
]
