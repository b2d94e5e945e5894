"""The docking envelope: which tumbles this chaser can dock to at all, and how fast.

Docked and synchronised, the chaser's centre of mass sits at the point ``c`` fixed in the
tumbling target's body (``c = r_t - R* r_c``, :mod:`ocp.problems.docking.model`) with the
chaser at the docked attitude ``R*``. For a torque-free target (Euler's equations,
e.g. Wie, *Space Vehicle Dynamics and Control*, 2nd ed., AIAA 2008, sec. 6.2) the
acceleration of that point relative to LVLH, in target body axes, is the centripetal plus
Euler (tangential) term of rigid-body kinematics

    a = w x (w x c) + dOm x c,      dOm = J_t^-1 (J_t Om_t x Om_t),

with ``w = Om_t - R_t^T n e_z`` the target's rate relative to LVLH, and the torque that
keeps the chaser rotating with the target is Euler's equation at the docked attitude,
``tau = J_c R*^T dOm + Om_c x J_c Om_c`` with ``Om_c = R*^T Om_t``. The docked chaser is
rigidly oriented, so its body-fixed thrusters and torquers must supply these vectors in
*its* body axes: with a per-axis limit the demand ratio is ``max_i |a_i| / (F_i / m)``
(the norm, against ``F / m``, for a norm limit), likewise for the torque. A ratio above 1
means no control within the limits can hold the docked state: the mission is impossible
however the approach is flown.

Both vectors are quadratic in the tumble rate (``n`` ~ 1e-3 rad/s aside), so for a tumble
``Om_t = omega u`` about the unit body direction ``u`` the ratio is ``omega^2 k(u)`` and the
largest tumble this chaser can dock about ``u`` is ``omega_max(u) = 1 / sqrt(k(u))``
(the actual axis: solved with ``n`` kept, by bisection); the worst body direction is the
maximum of ``k`` over the unit sphere (a Fibonacci lattice refined by local search, ``n``
neglected: below 2 % of the rate in LEO). The approach-time bound is the rest-to-rest
bang-bang time ``2 sqrt(d / a)`` over the distance ``d`` from the start to the docked
point with the per-axis acceleration ``a``: no run shorter than it can dock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dynamics.hints import Arr
from dynamics.quaternion import quat_to_rot
from ocp.problems.docking.model import DockingModel
from ocp.problems.docking.spec import ActuatorLimits, LimitKind

__all__ = [
    "DockingEnvelope",
    "docked_point",
    "docked_point_acceleration",
    "docked_point_demand",
    "docking_envelope",
    "rest_to_rest_time",
]

#: Fibonacci-lattice points of the worst-axis search (then refined locally).
_SPHERE_POINTS = 4000


def docked_point_acceleration(
    model: DockingModel, q_t: Arr, Om_t: Arr, c: Arr
) -> tuple[Arr, Arr]:
    """``(a (3,) [m/s^2], tau (3,) [N m])``: the acceleration of the point ``c`` fixed in the
    target body [m] relative to LVLH (target body axes) and the torque that keeps the
    chaser at the docked attitude (chaser body axes), for the target attitude ``q_t`` (body
    -> LVLH) and inertial rate ``Om_t`` (body axes) [rad/s] (module docstring)."""
    Om = np.asarray(Om_t, dtype=float).reshape(3)
    cv = np.asarray(c, dtype=float).reshape(3)
    Jt = np.asarray(model.target.inertia_kgm2, dtype=float)
    dOm_t = np.linalg.solve(Jt, np.cross(Jt @ Om, Om))
    Rt = np.asarray(quat_to_rot(q_t), dtype=float)
    w = Om - Rt.T @ np.array([0.0, 0.0, model.mean_motion])
    acc = np.cross(w, np.cross(w, cv)) + np.cross(dOm_t, cv)
    Rs = model.docked_rotation
    Jc = np.asarray(model.chaser.inertia_kgm2, dtype=float)
    Om_c = Rs.T @ Om
    torque = Jc @ (Rs.T @ dOm_t) + np.cross(Om_c, Jc @ Om_c)
    return acc, torque


def docked_point_demand(
    model: DockingModel, q_t: Arr, Om_t: Arr, c: Arr
) -> tuple[float, float]:
    """``(|a| [m/s^2], |tau| [N m])`` of :func:`docked_point_acceleration`: the norms of the
    acceleration and torque to stay rigidly at the point ``c`` of the target body [m]."""
    acc, torque = docked_point_acceleration(model, q_t, Om_t, c)
    return float(np.linalg.norm(acc)), float(np.linalg.norm(torque))


def rest_to_rest_time(distance_m: float, acceleration_m_s2: float) -> float:
    """Bang-bang rest-to-rest time ``2 sqrt(d / a)`` [s] over ``distance_m`` [m]."""
    return 2.0 * math.sqrt(max(float(distance_m), 0.0) / float(acceleration_m_s2))


def _limit_ratio(v: Arr, limit: Arr, kind: LimitKind | str) -> Arr:
    """Demand over limit of body vectors ``v (..., 3)``: per axis ``max |v_i| / L_i``, or
    ``|v| / L`` for a norm limit."""
    lim = np.asarray(limit, dtype=float).reshape(-1)
    if LimitKind(kind) is LimitKind.NORM:
        return np.asarray(np.linalg.norm(v, axis=-1) / lim[0])
    return np.asarray(np.max(np.abs(v) / lim, axis=-1))


@dataclass(frozen=True)
class DockingEnvelope:
    """How far this chaser is from the limit of the synchronised docked state.

    Attributes:
        rate_rad_s: the target's tumble rate ``|Om_t|`` [rad/s].
        acceleration_m_s2: ``|a|`` of the docked point [m/s^2] (module docstring).
        torque_Nm: ``|tau|`` at the docked attitude [N m].
        acceleration_ratio: per-axis demand / limit of the thrust in chaser body axes (> 1:
            impossible).
        torque_ratio: the same for the torque.
        max_rate_rad_s: the largest tumble about the actual body axis that can be docked
            [rad/s].
        max_rate_worst_rad_s: the largest tumble that can be docked about any body axis
            [rad/s] (the worst axis's).
        worst_axis: that worst unit body direction of the target.
        binding: ``"thrust"`` or ``"torque"``: which limit sets ``max_rate_rad_s``.
    """

    rate_rad_s: float
    acceleration_m_s2: float
    torque_Nm: float
    acceleration_ratio: float
    torque_ratio: float
    max_rate_rad_s: float
    max_rate_worst_rad_s: float
    worst_axis: Arr
    binding: str

    @property
    def ratio(self) -> float:
        """The larger of the two demand ratios (> 1: the docked state cannot be held)."""
        return max(self.acceleration_ratio, self.torque_ratio)

    @property
    def feasible(self) -> bool:
        """True when thrust and torque can hold the synchronised docked state."""
        return self.ratio <= 1.0


def docked_point(model: DockingModel) -> Arr:
    """The docked chaser CM ``c = r_t - R* r_c`` in target body axes [m] (module docstring)."""
    r_t = model.target_port[0]
    r_c = model.chaser_port[0]
    return np.asarray(r_t - model.docked_rotation @ r_c, dtype=float)


class _Demand:
    """Demand ratios of the docked state for tumbles about body directions."""

    def __init__(self, model: DockingModel, actuators: ActuatorLimits, mass_kg: float) -> None:
        self.model, self.act = model, actuators
        self.c = docked_point(model)
        self.a_lim = np.asarray(actuators.thrust_max_N, dtype=float).reshape(-1) / mass_kg
        self.t_lim = np.asarray(actuators.torque_max_Nm, dtype=float).reshape(-1)
        Jt = np.asarray(model.target.inertia_kgm2, dtype=float)
        self.Jt, self.Jt_inv = Jt, np.linalg.inv(Jt)
        self.Jc = np.asarray(model.chaser.inertia_kgm2, dtype=float)
        self.Rs = model.docked_rotation

    def ratios(self, Om: Arr, n_body: Arr) -> tuple[Arr, Arr]:
        """``(thrust ratio, torque ratio)`` for inertial rates ``Om (n, 3)`` [rad/s] with the
        LVLH rate ``n_body`` (3,) in target body axes (module docstring)."""
        dOm = np.cross(Om @ self.Jt.T, Om) @ self.Jt_inv.T
        w = Om - n_body
        acc = np.cross(w, np.cross(w, self.c)) + np.cross(dOm, self.c)
        Om_c = Om @ self.Rs
        tau = dOm @ self.Rs @ self.Jc.T + np.cross(Om_c, Om_c @ self.Jc.T)
        return (_limit_ratio(acc @ self.Rs, self.a_lim, self.act.thrust_limit),
                _limit_ratio(tau, self.t_lim, self.act.torque_limit))  # fmt: skip


def _fibonacci_sphere(n: int) -> Arr:
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    r = np.sqrt(1.0 - z * z)
    phi = math.pi * (3.0 - math.sqrt(5.0)) * i
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


def _worst_axis(d: _Demand) -> tuple[float, Arr]:
    """``(max k, its unit axis)`` over the unit sphere (lattice, then local search)."""
    U = _fibonacci_sphere(_SPHERE_POINTS)
    zero = np.zeros(3)
    k = np.maximum(*d.ratios(U, zero))
    best_u, best_k = U[int(np.argmax(k))], float(np.max(k))
    step = 2.0 * math.sqrt(4.0 * math.pi / _SPHERE_POINTS)
    rng = np.random.default_rng(0)  # a fixed local search: the result is reproducible
    while step > 1e-5:
        cand = best_u + step * rng.standard_normal((64, 3))
        cand /= np.linalg.norm(cand, axis=1, keepdims=True)
        kc = np.maximum(*d.ratios(cand, zero))
        j = int(np.argmax(kc))
        if kc[j] > best_k:
            best_k, best_u = float(kc[j]), cand[j]
        else:
            step *= 0.5
    return best_k, best_u


def docking_envelope(
    model: DockingModel, actuators: ActuatorLimits, q_t: Arr, Om_t: Arr,
    mass_kg: float | None = None,
) -> DockingEnvelope:
    """The :class:`DockingEnvelope` for the target at attitude ``q_t`` (body -> LVLH) and
    inertial rate ``Om_t`` (body axes) [rad/s], with the limits ``actuators`` and the
    chaser mass ``mass_kg`` [kg] (default the model's) (module docstring). Pure numpy,
    about a millisecond; nothing is built."""
    m = float(mass_kg) if mass_kg is not None else float(model.chaser.mass_kg)
    d = _Demand(model, actuators, m)
    Om = np.asarray(Om_t, dtype=float).reshape(3)
    rate = float(np.linalg.norm(Om))
    acc, tau = docked_point_acceleration(model, q_t, Om, d.c)
    Rt = np.asarray(quat_to_rot(q_t), dtype=float)
    n_body = Rt.T @ np.array([0.0, 0.0, model.mean_motion])
    ra, rt = (float(v[0]) for v in d.ratios(Om[None, :], n_body))
    u = Om / rate if rate > 0.0 else np.array([0.0, 0.0, 1.0])

    def ratio_at(omega: float) -> float:
        return float(np.max(d.ratios(omega * u[None, :], n_body)))

    ka, kt = (float(v[0]) for v in d.ratios(u[None, :], np.zeros(3)))
    w_max = 1.0 / math.sqrt(max(ka, kt, 1e-300))
    lo, hi = 0.5 * w_max, 2.0 * w_max  # bracket; the mean motion moves it by a few %
    while ratio_at(lo) > 1.0 and lo > 1e-9:
        lo *= 0.5
    while ratio_at(hi) <= 1.0 and hi < 1e3:
        hi *= 2.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ratio_at(mid) <= 1.0 else (lo, mid)
    k_worst, u_worst = _worst_axis(d)
    return DockingEnvelope(
        rate_rad_s=rate, acceleration_m_s2=float(np.linalg.norm(acc)),
        torque_Nm=float(np.linalg.norm(tau)), acceleration_ratio=ra, torque_ratio=rt,
        max_rate_rad_s=lo, max_rate_worst_rad_s=1.0 / math.sqrt(k_worst),
        worst_axis=u_worst, binding="thrust" if ka >= kt else "torque",
    )  # fmt: skip
