"""Cheap necessary conditions of feasibility, checked before any NLP is built.

Every function here is a closed-form or quadrature bound that a feasible problem must
satisfy; a problem that violates one cannot have a solution, so the builders refuse it
with :class:`~ocp.errors.InfeasibleSpecError` in microseconds instead of letting the NLP
solver discover it in minutes.

Two kinds of bound:

- a *speed-limited* double integrator (attitude angle, a scalar distance): with
  ``|v(t)| <= v0 + a t`` from the start and ``|v(t)| <= vf + a (T - t)`` back from the end,
  the distance covered in ``T`` is at most
  ``d_max(T) = int_0^T min(v0 + a t, vf + a (T - t)) dt`` (rest to rest: ``a T^2 / 4``,
  the bang-bang time ``2 sqrt(d / a)``);
- Clohessy-Wiltshire reachability (Clohessy & Wiltshire 1960; Vallado 4th ed. eqs.
  6-15/6-16): with ``|u| <= a`` the state at ``T`` is ``Phi(T) x0 + int Phi(T - s) B u ds``,
  so for a unit vector ``e`` and a weight ``lam`` the functional
  ``e . (dr - lam dv)`` of the required change ``(dr, dv)`` relative to the free drift is
  at most ``a int_0^T |(Phi_rv(tau) - lam Phi_vv(tau))^T e| dtau`` (``lam = T/2`` is the
  rest-to-rest case; ``lam = 0`` the pure position reach).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dynamics.cw import _stm_blocks
from dynamics.hints import Arr
from ocp.problems._common import Horizon

__all__ = [
    "HORIZON_MARGIN",
    "ControlLimit",
    "CwReach",
    "binding_limits",
    "cw_reach_shortfall_m",
    "first_feasible_horizon_above",
    "horizon_window",
    "max_distance",
    "minimum_time",
    "shortest_feasible_horizon",
    "rate_capped_minimum_time_s",
    "slew_minimum_time_s",
]

#: Relative slack granted to every bound before a refusal (the CW model stands in for the
#: nonlinear or eccentric relative motion, the quadrature and the horizon grid are finite).
HORIZON_MARGIN = 0.1
_QUAD = 48  # quadrature points per horizon
_GRID = 96  # horizons tried in a free window


def horizon_window(horizon: Horizon) -> tuple[float, float]:
    """``(lower, upper)`` horizon length [s] (equal for a fixed horizon)."""
    if horizon.fixed_s is not None:
        return float(horizon.fixed_s), float(horizon.fixed_s)
    return float(horizon.lower_s or 0.0), float(horizon.upper_s or 0.0)


def max_distance(T: float, a: float, v0: float = 0.0, vf: float = math.inf) -> float:
    """``d_max(T) = int_0^T min(v0 + a t, vf + a (T - t)) dt`` [m or rad] (module docstring).

    ``a`` > 0 is the bound on the rate of change of the speed, ``v0``/``vf`` >= 0 bound the
    speed at the start and the end (``inf``: the end speed is free).
    """
    if not math.isfinite(vf):
        return v0 * T + 0.5 * a * T * T
    # the two lines cross at t* = (vf - v0 + a T) / (2 a), clipped to [0, T]
    ts = min(max((vf - v0 + a * T) / (2.0 * a), 0.0), T)
    rise = v0 * ts + 0.5 * a * ts * ts
    rest = T - ts
    fall = vf * rest + 0.5 * a * rest * rest
    return rise + fall


def minimum_time(d: float, a: float, v0: float = 0.0, vf: float = math.inf) -> float:
    """Smallest ``T`` with ``max_distance(T) >= d`` [s] (bisection; 0 for ``d <= 0``)."""
    if d <= 0.0:
        return 0.0
    hi = 1.0
    while max_distance(hi, a, v0, vf) < d:
        hi *= 2.0
    lo = 0.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if max_distance(mid, a, v0, vf) >= d:
            hi = mid
        else:
            lo = mid
    return hi


@dataclass(frozen=True)
class CwReach:
    """A rendezvous to be reached within ``radius_m`` of a goal, in LVLH (CW model).

    Attributes:
        n_rad_s: mean motion [rad/s].
        x0: initial LVLH state ``[r, v]`` [m, m/s].
        goal: goal LVLH state at the horizon ``[r, v]`` [m, m/s].
        accel_m_s2: bound on ``|u|`` (Euclidean) [m/s^2].
        radius_m: the goal position is known only within this distance [m] (docking: the
            port arms); 0 for a transfer.
        speed_m_s: the goal velocity is known only within this speed [m/s].
    """

    n_rad_s: float
    x0: Arr
    goal: Arr
    accel_m_s2: float
    radius_m: float = 0.0
    speed_m_s: float = 0.0


def _stm(n: float, t: Arr) -> Arr:
    """CW state-transition matrices at the times ``t``, shape ``(len(t), 6, 6)``."""
    t = np.asarray(t, dtype=float)
    rows = _stm_blocks(n, t, np.sin, np.cos)
    out = np.zeros((t.size, 6, 6))
    for i, row in enumerate(rows):
        for j, val in enumerate(row):
            out[:, i, j] = val
    return out


def cw_reach_shortfall_m(reach: CwReach, T: float) -> float:
    """How far [m] the goal lies beyond the CW reachable set at horizon ``T`` [s].

    ``max over lam in {0, T/2}`` of ``e . (dr - lam dv) - a int |(Phi_rv - lam Phi_vv)^T e|``
    (module docstring) with ``e`` along the required position change and the goal's
    uncertainty (``radius_m``, ``speed_m_s``) taken in the goal's favour; ``> 0`` means the
    goal cannot be reached at ``T``, whatever the control.
    """
    n = reach.n_rad_s
    x0 = np.asarray(reach.x0, dtype=float)
    goal = np.asarray(reach.goal, dtype=float)
    xT = _stm(n, np.array([T]))[0] @ x0
    dr = goal[:3] - xT[:3]
    dv = goal[3:] - xT[3:]
    dist = float(np.linalg.norm(dr))
    if dist <= reach.radius_m:
        return -math.inf
    e = dr / dist
    tau = np.linspace(0.0, T, _QUAD)
    Phi = _stm(n, tau)
    worst = -math.inf
    for lam in (0.0, 0.5 * T):
        M = Phi[:, :3, 3:] - lam * Phi[:, 3:, 3:]  # d(position - lam velocity) / du
        g = np.linalg.norm(np.einsum("kij,i->kj", M, e), axis=1)
        cap = reach.accel_m_s2 * float(np.trapezoid(g, tau))
        need = dist - reach.radius_m - lam * (float(e @ dv) + reach.speed_m_s)
        worst = max(worst, need - (1.0 + HORIZON_MARGIN) * cap)
    return worst


def shortest_feasible_horizon(reach: CwReach, lower_s: float, upper_s: float) -> float | None:
    """The shortest horizon in ``[lower_s, upper_s]`` on a grid that the CW bound does not
    refute [s], or ``None`` when it refutes every one."""
    grid = np.unique(np.concatenate([np.geomspace(max(lower_s, 1e-6), upper_s, _GRID),
                                     [lower_s, upper_s]]))  # fmt: skip
    for T in grid:
        if T > 0.0 and cw_reach_shortfall_m(reach, float(T)) <= 0.0:
            return float(T)
    return None


def first_feasible_horizon_above(reach: CwReach, upper_s: float) -> float:
    """A horizon above ``upper_s`` [s] that the CW bound does not refute (doubling, then a
    bisection to 1 %), or ``inf`` when none is found within ``1e4 x upper_s``."""
    lo, hi = upper_s, 2.0 * upper_s
    while cw_reach_shortfall_m(reach, hi) > 0.0:
        lo, hi = hi, 2.0 * hi
        if hi > 1e4 * upper_s:
            return math.inf
    while hi - lo > 0.01 * hi:
        mid = 0.5 * (lo + hi)
        if cw_reach_shortfall_m(reach, mid) > 0.0:
            lo = mid
        else:
            hi = mid
    return hi


def slew_minimum_time_s(
    angle_rad: float, inertia: Arr, torque_max: float, omega0: Arr, omegaf: Arr | None
) -> float:
    """A lower bound on the time of a slew through ``angle_rad`` [s].

    With ``s = sqrt(Om^T J Om)``, ``ds/dt = Om . tau / s <= |tau| / sqrt(l_min)`` (the
    kinetic energy changes only by the torque's power), so the rate obeys
    ``|Om(t)| <= (s_0 + |tau| t / sqrt(l_min)) / sqrt(l_min)``, and the same backwards
    from the end; the rotation angle grows no faster than ``|Om|``. The bound is the
    speed-limited double integrator of :func:`max_distance` with the angular acceleration
    ``alpha = |tau|_max / l_min`` (rest to rest: the eigenaxis bang-bang time
    ``2 sqrt(angle / alpha)`` about the softest principal axis with the largest torque).

    Args:
        angle_rad: rotation angle from the initial to the final attitude, in ``[0, pi]``.
        inertia: 3x3 inertia [kg m^2].
        torque_max: largest torque magnitude [N m].
        omega0, omegaf: initial and final body rates [rad/s] (``omegaf`` ``None``: free).
    """
    J = np.asarray(inertia, dtype=float)
    l_min = float(np.min(np.linalg.eigvalsh(J)))
    alpha = torque_max / l_min
    w0 = np.asarray(omega0, dtype=float)
    v0 = math.sqrt(float(w0 @ J @ w0) / l_min)
    vf = math.inf
    if omegaf is not None:
        wf = np.asarray(omegaf, dtype=float)
        vf = math.sqrt(float(wf @ J @ wf) / l_min)
    return minimum_time(angle_rad, alpha, v0, vf)


def rate_capped_minimum_time_s(angle_rad: float, alpha_rad_s2: float,
                               omega_max_rad_s: float) -> float:
    """Shortest rest-to-rest time [s] through ``angle_rad`` when ``|Om(t)| <= alpha t``,
    ``|Om(t)| <= alpha (T - t)`` and ``|Om(t)| <= omega_max``: the bang-coast-bang profile
    (Wie, *Space Vehicle Dynamics and Control*, 2nd ed., AIAA 2008, sec. 7.3),
    ``T = angle / omega_max + omega_max / alpha`` when the cap is reached
    (``angle > omega_max^2 / alpha``), else the bang-bang ``2 sqrt(angle / alpha)``."""
    if angle_rad <= 0.0:
        return 0.0
    if omega_max_rad_s <= 0.0 or alpha_rad_s2 <= 0.0:
        return math.inf
    if angle_rad <= omega_max_rad_s**2 / alpha_rad_s2:
        return 2.0 * math.sqrt(angle_rad / alpha_rad_s2)
    return angle_rad / omega_max_rad_s + omega_max_rad_s / alpha_rad_s2


@dataclass(frozen=True)
class ControlLimit:
    """A user-changeable control limit, for naming the one that binds at a failed solve.

    Attributes:
        key: the scenario key (``'[actuators] thrust_max_N'``).
        columns: the control columns it bounds (``OcpResult.U[:, columns]``).
        bound: per-column bound, SI; for a norm limit one value repeated.
        norm: ``True`` for a Euclidean-norm limit over the columns.
    """

    key: str
    columns: slice
    bound: Arr
    norm: bool = False


def binding_limits(
    U: Arr, T: float, limits: tuple[ControlLimit, ...], horizon: Horizon,
    tol: float = 1e-3, share: float = 0.5,
) -> list[str]:  # fmt: skip
    """The limits active at the last iterate of a solve, as ``'KEY binds (...)'`` texts.

    A control limit binds when the controls ``U`` (``(N, nu)``, SI) sit within ``tol`` of it
    (any column, or the norm) on at least ``share`` of the intervals: the iterate presses
    against it, as the bound multipliers of those variables would show; a free horizon
    binds when ``T`` is within ``tol`` of ``upper_s``. Ordered by how many intervals press.
    """
    U = np.asarray(U, dtype=float)
    n = max(U.shape[0], 1)
    found: list[tuple[float, str]] = []
    for lim in limits:
        u = U[:, lim.columns]
        b = np.asarray(lim.bound, dtype=float)
        if lim.norm:
            active = np.linalg.norm(u, axis=1) >= (1.0 - tol) * float(b.reshape(-1)[0])
        else:
            active = np.any(np.abs(u) >= (1.0 - tol) * b, axis=1)
        k = int(np.sum(active))
        if k >= share * n:
            found.append((k / n, f"{lim.key} binds (at its limit on {k} of {n} intervals)"))
    lower, upper = horizon_window(horizon)
    if horizon.is_free and abs(T - upper) <= tol * upper:  # a pinned homotopy T is not it
        found.append((1.0, f"[horizon] upper_s binds (T = {T:.4g} s = upper_s)"))
    return [text for _, text in sorted(found, key=lambda p: -p[0])]
